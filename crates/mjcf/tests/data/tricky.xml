<mujoco model="tricky">
  <compiler angle="degree" settotalmass="7.5" boundmass="0.01" boundinertia="0.001" balanceinertia="true"/>
  <option integrator="RK4" cone="elliptic" iterations="17" tolerance="1e-9" ls_iterations="9" ls_tolerance="0.02" impratio="3" o_margin="0.004" magnetic="0 0 1">
    <flag gravity="disable" warmstart="disable" eulerdamp="disable" island="disable" contact="enable"/>
  </option>
  <default>
    <joint damping="3" armature="0.2" frictionloss="0.4" solimplimit="0.8 0.9" solreffriction="0.05"/>
    <geom density="700" friction="0.5" solimp="0.7"/>
    <default class="inner">
      <joint solimplimit="0.1" solimpfriction="0.3 0.4 0.01 0.6"/>
      <geom friction="0.6 0.01" solref="0.03" margin="0.002" gap="0.001" priority="2" condim="6" solmix="0.5"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.5"/>
    <body name="free" pos="0.1 0.2 0.9" euler="30 20 10">
      <freejoint name="f"/>
      <geom name="ball" type="sphere" size="0.1"/>
      <body name="arm" pos="0.2 0 0" childclass="inner">
        <joint name="ball" type="ball" range="0 45" pos="0.01 0 0" ref="10" springref="5" axis="1 0 0"/>
        <geom name="cyl" type="cylinder" size="0.03 0.1"/>
        <body name="tip" pos="0 0 0.2">
          <joint name="h" type="hinge" axis="0 1 1" range="-30 60" ref="15" springref="-5" margin="0.01" solreflimit="0.03"/>
          <joint name="s" type="slide" axis="1 0 0" range="-0.1 0.2" ref="0.05" springref="0.02" limited="auto"/>
          <geom name="ell" type="ellipsoid" size="0.05 0.04 0.03"/>
          <geom name="box" type="box" size="0.02 0.03 0.04" pos="0.05 0 0"/>
        </body>
      </body>
    </body>
    <body name="thing" pos="1 0 0.5">
      <joint name="fj" type="free" damping="1"/>
      <inertial pos="0 0 0" mass="0.001" diaginertia="0.0001 0.0001 0.0005"/>
      <geom name="cap" type="capsule" size="0.05 0.1" contype="2" conaffinity="5"/>
    </body>
    <body name="rev" pos="-1 0 0.5">
      <joint name="r" range="1 -1"/>
      <geom type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
