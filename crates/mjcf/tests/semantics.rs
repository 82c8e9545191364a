//! MuJoCo compiler semantics beyond the four shipped models: default classes,
//! orientation specifiers, angle units, limits, inertia options, multi-geom
//! bodies, actuator defaults.

use horde_mjcf::{inertia_tensor, load_str, Model};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

fn load(xml: &str) -> Model {
    load_str(xml, "t.xml").unwrap_or_else(|e| panic!("{e}\n{xml}"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

fn assert_vec(got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(close(*g, *w, tol), "got {got:?}, want {want:?}");
    }
}

const NOCONTACT: &str = r#"<geom contype="0" conaffinity="0" size="0.1"/>"#;

#[test]
fn classes_childclass_and_tree_indices() {
    let xml = format!(
        r#"<mujoco>
  <default>
    <joint damping="1"/>
    {NOCONTACT}
    <default class="a">
      <joint damping="2" armature="0.5"/>
      <default class="b">
        <joint armature="0.7"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="p" childclass="a">
      <joint name="j1"/>
      <geom/>
      <body name="q">
        <joint name="j2" class="b"/>
        <joint name="j3" class="main" damping="3"/>
        <geom/>
        <body name="r" childclass="b"><joint name="j4"/><geom/></body>
      </body>
    </body>
    <body name="s"><joint name="j5"/><geom/></body>
  </worldbody>
</mujoco>"#
    );
    let m = load(&xml);
    assert_eq!(m.body_name, ["world", "p", "q", "r", "s"]);
    assert_eq!(m.jnt_name, ["j1", "j2", "j3", "j4", "j5"]);
    assert_eq!(m.dof_damping, [2.0, 2.0, 3.0, 2.0, 1.0]);
    assert_eq!(m.dof_armature, [0.5, 0.7, 0.0, 0.7, 0.0]);
    assert_eq!(m.body_parentid, [0, 0, 1, 2, 0]);
    assert_eq!(m.body_rootid, [0, 1, 1, 1, 4]);
    assert_eq!(m.body_weldid, [0, 1, 2, 3, 4]);
    assert_eq!(m.body_jntnum, [0, 1, 2, 1, 1]);
    assert_eq!(m.body_jntadr[1..], [0, 1, 3, 4]);
    assert_eq!(m.body_dofadr[1..], [0, 1, 3, 4]);
    assert_eq!(m.jnt_bodyid, [1, 2, 2, 3, 4]);
    assert_eq!(m.dof_parentid, [None, Some(0), Some(1), Some(2), None]);
    assert_eq!(m.jnt_qposadr, [0, 1, 2, 3, 4]);
    assert_eq!(m.geom_bodyid, [1, 2, 3, 4]);
}

#[test]
fn welded_bodies_and_massless_static_parents() {
    let xml = format!(
        r#"<mujoco>
  <default>{NOCONTACT}</default>
  <worldbody>
    <body name="a" pos="1 2 3">
      <body name="b">
        <joint name="j"/>
        <body name="c"><geom/></body>
      </body>
    </body>
  </worldbody>
</mujoco>"#
    );
    let m = load(&xml);
    // a: no joints -> welded to the world; b has a joint; c is welded to b
    assert_eq!(m.body_weldid, [0, 0, 2, 2]);
    // a body without geoms or inertial keeps MuJoCo's rule: ipos = body pos
    assert_eq!(m.body_mass[1], 0.0);
    assert_eq!(m.body_ipos[1], [1.0, 2.0, 3.0]);
    // b is massless but moves: valid because its joint-free child c has mass
    assert_eq!(m.body_mass[2], 0.0);
    assert!(m.body_mass[3] > 0.0);
}

#[test]
fn partial_size_overlays_the_class_value() {
    let xml = r#"<mujoco>
  <default>
    <geom contype="0" conaffinity="0" type="capsule" size="0.1 0.2"/>
  </default>
  <worldbody>
    <body><joint/><geom size="0.3"/></body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    assert_eq!(m.geom_size[0], [0.3, 0.2, 0.0]);
}

#[test]
fn angles_follow_the_compiler_unit() {
    let xml = format!(
        r#"<mujoco>
  <default>{NOCONTACT}</default>
  <worldbody>
    <body name="a" euler="90 0 0">
      <joint name="h" range="-90 90" ref="90" springref="45" stiffness="3"/>
      <joint name="hu" limited="false" range="-90 90"/>
      <joint name="s" type="slide" range="-90 90" ref="0.5"/>
      <geom/>
    </body>
    <body name="b" axisangle="0 0 1 90"><joint/><geom/></body>
    <body name="c" zaxis="1 0 0"><joint/><geom/></body>
    <body name="d" xyaxes="0 1 0 -1 0 0"><joint/><geom/></body>
  </worldbody>
</mujoco>"#
    );
    let m = load(&xml);
    let (c, s) = (FRAC_PI_4.cos(), FRAC_PI_4.sin());
    assert_vec(&m.body_quat[1], &[c, s, 0.0, 0.0], 1e-15);
    assert_vec(&m.body_quat[2], &[c, 0.0, 0.0, s], 1e-15);
    assert_vec(&m.body_quat[3], &[c, 0.0, s, 0.0], 1e-15);
    assert_vec(&m.body_quat[4], &[c, 0.0, 0.0, s], 1e-15);
    // limited hinge: range converted to radians; slide: not converted
    assert_eq!(m.jnt_limited, [true, false, true, false, false, false]);
    assert_vec(&m.jnt_range[0], &[-FRAC_PI_2, FRAC_PI_2], 1e-15);
    // MuJoCo converts the range only when the joint is limited
    assert_eq!(m.jnt_range[1], [-90.0, 90.0]);
    assert_eq!(m.jnt_range[2], [-90.0, 90.0]);
    assert_vec(&m.qpos0[..3], &[FRAC_PI_2, 0.0, 0.5], 1e-15);
    assert_vec(&m.qpos_spring[..1], &[FRAC_PI_4], 1e-15);
    assert_eq!(m.jnt_stiffness[0], 3.0);

    // radians, and a custom euler sequence
    let xml = format!(
        r#"<mujoco>
  <compiler angle="radian" eulerseq="zyx"/>
  <default>{NOCONTACT}</default>
  <worldbody>
    <body euler="0 0 {PI}"><joint range="-1 1"/><geom/></body>
  </worldbody>
</mujoco>"#
    );
    let m = load(&xml);
    assert_vec(&m.body_quat[1], &[0.0, 1.0, 0.0, 0.0], 1e-15);
    assert_eq!(m.jnt_range[0], [-1.0, 1.0]);
}

#[test]
fn quaternions_and_axes_are_normalised() {
    let xml = format!(
        r#"<mujoco>
  <default>{NOCONTACT}</default>
  <worldbody>
    <body quat="2 0 0 0"><joint axis="0 0 5"/><geom quat="0 0 0 3"/></body>
  </worldbody>
</mujoco>"#
    );
    let m = load(&xml);
    assert_eq!(m.body_quat[1], [1.0, 0.0, 0.0, 0.0]);
    assert_eq!(m.jnt_axis[0], [0.0, 0.0, 1.0]);
    assert_eq!(m.geom_quat[0], [0.0, 0.0, 0.0, 1.0]);
}

#[test]
fn element_orientation_replaces_the_inherited_one() {
    // checked against MuJoCo 4.0.1: any orientation specifier on the element
    // (quat included) replaces the class's, and the class's applies otherwise
    let xml = r#"<mujoco>
  <default><geom contype="0" conaffinity="0" size="0.1" euler="0 0 90"/></default>
  <worldbody>
    <body><joint/><geom quat="0 1 0 0"/><geom euler="90 0 0"/><geom/></body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    let (c, s) = (FRAC_PI_4.cos(), FRAC_PI_4.sin());
    assert_eq!(m.geom_quat[0], [0.0, 1.0, 0.0, 0.0]);
    assert_vec(&m.geom_quat[1], &[c, s, 0.0, 0.0], 1e-15);
    assert_vec(&m.geom_quat[2], &[c, 0.0, 0.0, s], 1e-15);
}

#[test]
fn fromto_frames_for_box_and_cylinder() {
    let xml = r#"<mujoco>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body>
      <joint/>
      <geom type="box" size="0.1" fromto="0 0 0 1 0 0"/>
      <geom type="cylinder" size="0.05" fromto="0 0 0 0 0 -2"/>
    </body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    assert_eq!(m.geom_size[0], [0.1, 0.1, 0.5]);
    assert_eq!(m.geom_pos[0], [0.5, 0.0, 0.0]);
    // z axis along from - to = -x
    let r = inertia_tensor(&m.geom_quat[0], &[0.0, 0.0, 1.0]);
    assert!(close(r[0][0], 1.0, 1e-15) && r[1][1].abs() < 1e-15 && r[2][2].abs() < 1e-15);
    assert_eq!(m.geom_size[1], [0.05, 1.0, 0.0]);
    assert_eq!(m.geom_pos[1], [0.0, 0.0, -1.0]);
    assert_eq!(m.geom_quat[1], [1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn two_geoms_are_combined_and_diagonalised() {
    let xml = r#"<mujoco>
  <default><geom contype="0" conaffinity="0" type="sphere" size="0.1"/></default>
  <worldbody>
    <body><joint/><geom pos="0.5 0 0"/><geom pos="-0.5 0 0"/></body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    let mass = 1000.0 * 4.0 / 3.0 * PI * 0.001;
    let own = 0.4 * mass * 0.01;
    let (ixx, iyy) = (2.0 * own, 2.0 * (own + mass * 0.25));
    assert!(close(m.body_mass[1], 2.0 * mass, 1e-15));
    assert_vec(&m.body_ipos[1], &[0.0, 0.0, 0.0], 1e-15);
    // descending principal moments, frame rotated accordingly
    assert_vec(&m.body_inertia[1], &[iyy, iyy, ixx], 1e-14);
    // MuJoCo's eigenvalue sort rotates by its 15-digit cos(pi/4) and leaves
    // the product unnormalised when |q| is within 1e-14 of 1, so the tensor
    // is reproduced to about 1e-14 relative, not to the last bit
    let t = inertia_tensor(&m.body_iquat[1], &m.body_inertia[1]);
    let want = [[ixx, 0.0, 0.0], [0.0, iyy, 0.0], [0.0, 0.0, iyy]];
    for i in 0..3 {
        for j in 0..3 {
            let d = t[i][j] - want[i][j];
            assert!(d.abs() < 1e-13 * iyy, "[{i}][{j}] off by {d:e}: {t:?}");
        }
    }
}

#[test]
fn geom_groups_mass_and_density_select_the_inertia() {
    let xml = r#"<mujoco>
  <default><geom contype="0" conaffinity="0" type="box" size="0.5 0.5 0.5"/></default>
  <worldbody>
    <geom name="floor" type="box" size="5 5 0.1"/>
    <body>
      <joint/>
      <geom density="2"/>
      <geom group="6" pos="3 0 0"/>
      <geom mass="0" pos="-3 0 0"/>
      <geom density="0" pos="0 3 0"/>
    </body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    assert_eq!(m.ngeom, 5);
    assert_eq!(m.geom_bodyid, [0, 1, 1, 1, 1]);
    assert_eq!(m.body_mass[0], 0.0);
    // only the density-2 unit cube counts (group 6 is outside 0..5)
    assert_eq!(m.body_mass[1], 2.0);
    assert_eq!(m.body_ipos[1], [0.0; 3]);
    assert_vec(&m.body_inertia[1], &[2.0 / 6.0; 3], 1e-15);
}

#[test]
fn inertiafromgeom_and_explicit_inertial() {
    let body = r#"<body>
      <joint/>
      <inertial pos="0 0 1" mass="2" diaginertia="1 2 3"/>
      <geom type="sphere" size="0.1" mass="5"/>
    </body>"#;
    let mk = |ifg: &str| {
        format!(
            r#"<mujoco><compiler {ifg}/><default><geom contype="0" conaffinity="0"/></default>
<worldbody>{body}</worldbody></mujoco>"#
        )
    };
    for ifg in [
        "",
        r#"inertiafromgeom="auto""#,
        r#"inertiafromgeom="false""#,
    ] {
        let m = load(&mk(ifg));
        assert_eq!(m.body_mass[1], 2.0, "{ifg}");
        assert_eq!(m.body_ipos[1], [0.0, 0.0, 1.0]);
        assert_eq!(m.body_inertia[1], [1.0, 2.0, 3.0]);
    }
    let m = load(&mk(r#"inertiafromgeom="true""#));
    assert_eq!(m.body_mass[1], 5.0);
    assert_eq!(m.body_ipos[1], [0.0; 3]);

    // fullinertia is diagonalised (descending)
    let xml = r#"<mujoco><worldbody><body><joint/>
      <inertial pos="0 0 0" mass="1" fullinertia="1 3 2 0 0 0"/>
    </body></worldbody></mujoco>"#;
    let m = load(xml);
    assert_eq!(m.body_inertia[1], [3.0, 2.0, 1.0]);
    let t = inertia_tensor(&m.body_iquat[1], &m.body_inertia[1]);
    assert_vec(&[t[0][0], t[1][1], t[2][2]], &[1.0, 3.0, 2.0], 1e-14);

    // inertiafromgeom="false" without <inertial>: a moving body has no mass
    let xml = r#"<mujoco><compiler inertiafromgeom="false"/>
      <worldbody><body><joint/><geom contype="0" conaffinity="0" size="1"/></body></worldbody>
    </mujoco>"#;
    let e = load_str(xml, "t.xml").unwrap_err();
    assert!(
        e.to_string().contains("mass and inertia of moving bodies"),
        "{e}"
    );
}

#[test]
fn options_and_motors() {
    let xml = format!(
        r#"<mujoco model="m">
  <option timestep="0.005" gravity="0 0 -1"><flag eulerdamp="disable"/></option>
  <default>
    {NOCONTACT}
    <motor gear="3 1"/>
    <default class="strong"><motor gear="7" ctrlrange="-2 2"/></default>
  </default>
  <worldbody><body><joint name="a"/><joint name="b" type="slide"/><geom/></body></worldbody>
  <actuator>
    <motor name="m0" joint="b"/>
    <motor name="m1" joint="a" class="strong"/>
    <motor name="m2" joint="a" ctrlrange="-1 1" ctrllimited="false"/>
  </actuator>
</mujoco>"#
    );
    let m = load(&xml);
    assert_eq!(m.name, "m");
    assert_eq!(m.opt.timestep, 0.005);
    assert_eq!(m.opt.gravity, [0.0, 0.0, -1.0]);
    assert!(!m.opt.eulerdamp);
    assert_eq!(m.nu, 3);
    assert_eq!(m.actuator_trnid, [1, 0, 0]);
    assert_eq!(m.actuator_gear, [3.0, 7.0, 3.0]);
    assert_eq!(m.actuator_ctrllimited, [false, true, false]);
    assert_eq!(m.actuator_ctrlrange, [[0.0, 0.0], [-2.0, 2.0], [-1.0, 1.0]]);
    assert_eq!(m.actuator_name, ["m0", "m1", "m2"]);

    // defaults when everything is omitted
    let m = load(&format!(
        "<mujoco><default>{NOCONTACT}</default><worldbody><body><joint/><geom/></body></worldbody></mujoco>"
    ));
    assert_eq!(m.opt.timestep, 0.002);
    assert_eq!(m.opt.gravity, [0.0, 0.0, -9.81]);
    assert!(m.opt.eulerdamp);
    assert_eq!(m.jnt_axis[0], [0.0, 0.0, 1.0]);
    assert_eq!(m.jnt_type[0].as_str(), "hinge");
    // default density 1000, sphere of radius 0.1
    assert!(close(
        m.body_mass[1],
        1000.0 * 4.0 / 3.0 * PI * 0.001,
        1e-15
    ));
}

#[test]
fn deeper_than_the_cap_is_refused_quickly() {
    let depth = horde_mjcf::MAX_NESTING_DEPTH + 10;
    let mut xml = String::from("<mujoco>\n<worldbody>\n");
    xml.push_str(&"<body>".repeat(depth));
    xml.push_str(&"</body>".repeat(depth));
    xml.push_str("</worldbody></mujoco>");
    let t = std::time::Instant::now();
    let e = load_str(&xml, "deep.xml").unwrap_err();
    assert!(t.elapsed() < std::time::Duration::from_millis(500));
    let msg = e.to_string();
    assert!(msg.starts_with("deep.xml:3: <body>: "), "{msg}");
    assert!(msg.contains("nested more than"), "{msg}");
}

/// Reference values printed by MuJoCo 4.0.1 (`mujoco` Python bindings,
/// `MjModel.from_xml_string` on this XML; the tensor via `mju_quat2Mat`): a
/// body of four rotated geoms of every solid type, combined and
/// diagonalised, and a `fullinertia` body.
#[test]
fn mixed_geoms_match_mujoco_4_0_1() {
    let xml = r#"<mujoco model="mixed">
  <compiler angle="degree"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body name="a" pos="0.1 0.2 0.3" euler="10 20 30">
      <joint name="j0" axis="1 1 0"/>
      <geom type="capsule" size="0.05" fromto="0 0 0 0.3 0.2 0.1"/>
      <geom type="box" size="0.1 0.05 0.02" pos="0.1 -0.1 0" euler="0 45 10" density="700"/>
      <geom type="sphere" size="0.04" pos="-0.1 0 0.2" mass="0.3"/>
      <geom type="ellipsoid" size="0.03 0.05 0.07" pos="0 0.1 -0.1" axisangle="1 2 3 40"/>
      <body name="b" pos="0 0 -0.5">
        <joint name="j1" type="slide" axis="0 0 1"/>
        <inertial pos="0.01 0.02 0.03" mass="1.5" fullinertia="0.3 0.2 0.25 0.01 -0.02 0.03"/>
      </body>
    </body>
  </worldbody>
</mujoco>"#;
    let m = load(xml);
    let check = |got: &[f64], want: &[f64], scale: f64| {
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-12 * g.abs().max(w.abs()).max(scale),
                "got {got:?}, want {want:?}"
            );
        }
    };
    check(&[m.body_mass[1]], &[4.76211258673562], 0.0);
    check(
        &m.body_ipos[1],
        &[0.11451712498439369, 0.07018130138385924, 0.0397160252233859],
        0.1,
    );
    check(
        &m.body_quat[1],
        &[
            0.943714364147489,
            0.12767944069578063,
            0.14487812541736914,
            0.2685358227515692,
        ],
        1.0,
    );
    check(
        &m.body_inertia[1],
        &[
            0.10951182770092782,
            0.10411062492769291,
            0.04023232373428764,
        ],
        0.1,
    );
    let t: Vec<f64> = inertia_tensor(&m.body_iquat[1], &m.body_inertia[1])
        .iter()
        .flatten()
        .copied()
        .collect();
    check(
        &t,
        &[
            0.06456471411502294,
            -0.03149890318538974,
            -0.009209201804686826,
            -0.03149890318538974,
            0.08732328786090379,
            -0.00725740698495108,
            -0.009209201804686828,
            -0.007257406984951078,
            0.10196677438698291,
        ],
        0.1,
    );
    check(
        &m.body_inertia[2],
        &[0.3070182901982248, 0.2597228563807117, 0.18325885342106363],
        0.3,
    );
    let t: Vec<f64> = inertia_tensor(&m.body_iquat[2], &m.body_inertia[2])
        .iter()
        .flatten()
        .copied()
        .collect();
    check(
        &t,
        &[0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25],
        0.3,
    );
}
