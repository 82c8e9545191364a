<mujoco model="ball_limits">
  <!-- Ball joint limits and springs on ball and free joints, no contacts: a chain of two
       limited ball joints (margin, custom solreflimit/solimplimit with power 3, a spring on
       the second) and a limited hinge with a motor, and a free body held in space by a
       spring on its position and orientation (qpos_spring = its compiled pose). -->
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.005" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.05" armature="0.01"/>
    <geom type="capsule" size="0.04" contype="0" conaffinity="0" density="800"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 2">
      <joint name="b1" type="ball" limited="true" range="0 40" margin="0.05"
             solreflimit="0.015 0.9" solimplimit="0.85 0.95 0.003 0.4 3"/>
      <geom fromto="0 0 0 0.35 0.05 -0.1"/>
      <body name="l2" pos="0.35 0.05 -0.1">
        <joint name="b2" type="ball" limited="true" range="0 30" margin="0.02" stiffness="2"
               damping="0.1"/>
        <geom fromto="0 0 0 0 0.3 0"/>
        <body name="l3" pos="0 0.3 0">
          <joint name="h3" type="hinge" axis="1 0 0" limited="true" range="-45 45"/>
          <geom fromto="0 0 0 0.2 0 -0.25" size="0.03"/>
        </body>
      </body>
    </body>
    <body name="float" pos="1 0 1.5" euler="10 20 30">
      <joint name="free" type="free" stiffness="10" damping="0.1"/>
      <geom type="box" size="0.1 0.06 0.04"/>
      <geom type="sphere" size="0.05" pos="0.15 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="h3" gear="2" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
