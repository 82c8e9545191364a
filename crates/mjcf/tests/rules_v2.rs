//! The compiler rules of free and ball joints, limits, friction loss,
//! solver parameters, contact geoms, options and `settotalmass`, against
//! what MuJoCo 4.0.1 compiles from the same XML (values printed by its
//! Python bindings, `mujoco.MjModel.from_xml_path`, and pasted here).

use horde_mjcf::{load_str, load_str_report, Model};
use horde_physics::{disable, Cone, Integrator, JointType};

fn load(xml: &str) -> Model {
    load_str(xml, "t.xml").unwrap_or_else(|e| panic!("{e}\n{xml}"))
}

/// `|a - b| <= 1e-12 max(|a|, |b|)` entry by entry (exact where MuJoCo's
/// value is exact).
fn close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-12 * g.abs().max(w.abs()),
            "{what}[{k}]: got {g:e}, want {w:e}\n got  {got:?}\n want {want:?}"
        );
    }
}

fn flat<const N: usize>(v: &[[f64; N]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

const TRICKY: &str = include_str!("data/tricky.xml");

/// One model with every new rule at once: `tests/data/tricky.xml`.
#[test]
fn tricky_model_matches_mujoco() {
    let m = load(TRICKY);
    use JointType::*;
    assert_eq!((m.nq, m.nv, m.njnt), (21, 18, 6));
    assert_eq!(m.jnt_type, [Free, Ball, Hinge, Slide, Free, Hinge]);
    assert_eq!(m.jnt_qposadr, [0, 7, 11, 12, 13, 20]);
    assert_eq!(m.jnt_dofadr, [0, 6, 9, 10, 11, 17]);
    assert_eq!(m.body_dofnum, [0, 6, 3, 2, 6, 1]);
    assert_eq!(m.body_jntnum, [0, 1, 1, 2, 1, 1]);
    let parents: Vec<i64> = m
        .dof_parentid
        .iter()
        .map(|p| p.map_or(-1, |p| p as i64))
        .collect();
    assert_eq!(
        parents,
        [-1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, -1, 11, 12, 13, 14, 15, -1]
    );
    let dof_jnt: Vec<usize> = m.dof_jntid.clone();
    assert_eq!(
        dof_jnt,
        [0, 0, 0, 0, 0, 0, 1, 1, 1, 2, 3, 4, 4, 4, 4, 4, 4, 5]
    );

    // limits: free never limited; auto = range[0] < range[1]; a ball range
    // and hinge ranges are converted from degrees, a slide range is not; an
    // inverted range under limited="auto" is kept, not limited
    assert_eq!(m.jnt_limited, [false, true, true, true, false, false]);
    close(
        "jnt_range",
        &flat(&m.jnt_range),
        &flat(&[
            [0.0, 0.0],
            [0.0, std::f64::consts::FRAC_PI_4],
            [-0.5235987755982988, 1.0471975511965976],
            [-0.1, 0.2],
            [0.0, 0.0],
            [1.0, -1.0],
        ]),
    );
    close(
        "jnt_margin",
        &m.jnt_margin,
        &[0.0, 0.0, 0.01, 0.0, 0.0, 0.0],
    );
    close(
        "jnt_solref",
        &flat(&m.jnt_solref),
        &flat(&[
            [0.02, 1.0],
            [0.02, 1.0],
            [0.03, 1.0],
            [0.02, 1.0],
            [0.02, 1.0],
            [0.02, 1.0],
        ]),
    );
    // solimplimit overlays: main "0.8 0.9", class inner "0.1" over it; the
    // <freejoint> takes no defaults, <joint type="free"> does
    close(
        "jnt_solimp",
        &flat(&m.jnt_solimp),
        &flat(&[
            [0.9, 0.95, 0.001, 0.5, 2.0],
            [0.1, 0.9, 0.001, 0.5, 2.0],
            [0.1, 0.9, 0.001, 0.5, 2.0],
            [0.1, 0.9, 0.001, 0.5, 2.0],
            [0.8, 0.9, 0.001, 0.5, 2.0],
            [0.8, 0.9, 0.001, 0.5, 2.0],
        ]),
    );
    // free joints: pos 0; free and ball joints: axis (0, 0, 1)
    close(
        "jnt_pos",
        &flat(&m.jnt_pos),
        &flat(&[
            [0.0; 3],
            [0.01, 0.0, 0.0],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
        ]),
    );
    close(
        "jnt_axis",
        &flat(&m.jnt_axis),
        &flat(&[
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.7071067811865475, 0.7071067811865475],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
        ]),
    );
    // qpos0: free = body pos + body quat (euler resolved), ball = identity
    // (its ref ignored), hinge ref in degrees converted, slide ref as is
    let free_quat = [
        0.943714364147489,
        0.2685358227515692,
        0.14487812541736916,
        0.12767944069578063,
    ];
    let mut want_q0 = vec![0.1, 0.2, 0.9];
    want_q0.extend(free_quat);
    want_q0.extend([1.0, 0.0, 0.0, 0.0, 0.2617993877991494, 0.05]);
    want_q0.extend([1.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0]);
    close("qpos0", &m.qpos0, &want_q0);
    let mut want_qs = want_q0.clone();
    want_qs[11] = -0.08726646259971647;
    want_qs[12] = 0.02;
    close("qpos_spring", &m.qpos_spring, &want_qs);

    // dof fields: every dof of a joint gets the joint's values
    let mut damping = vec![0.0; 6];
    damping.extend([3.0; 5]);
    damping.extend([1.0; 6]);
    damping.push(3.0);
    close("dof_damping", &m.dof_damping, &damping);
    let mut armature = vec![0.0; 6];
    armature.extend([0.2; 12]);
    close("dof_armature", &m.dof_armature, &armature);
    let mut fl = vec![0.0; 6];
    fl.extend([0.4; 12]);
    close("dof_frictionloss", &m.dof_frictionloss, &fl);
    for d in 0..18 {
        let want = if d < 6 { [0.02, 1.0] } else { [0.05, 1.0] };
        assert_eq!(m.dof_solref[d], want, "dof_solref[{d}]");
        let want = if (6..11).contains(&d) {
            [0.3, 0.4, 0.01, 0.6, 2.0]
        } else {
            [0.9, 0.95, 0.001, 0.5, 2.0]
        };
        assert_eq!(m.dof_solimp[d], want, "dof_solimp[{d}]");
    }

    // settotalmass after boundmass/boundinertia/balanceinertia
    close(
        "body_mass",
        &m.body_mass,
        &[
            0.0,
            5.477462813671665,
            0.7394574798456746,
            0.5797161701508912,
            0.018680684622811857,
            0.6846828517089582,
        ],
    );
    let total: f64 = m.body_mass.iter().sum();
    assert!((total - 7.5).abs() < 1e-12, "{total}");
    close(
        "body_inertia",
        &flat(&m.body_inertia),
        &flat(&[
            [0.0, 0.0, 0.0],
            [0.02190985125468666; 3],
            [
                0.0026312361991175258,
                0.0026312361991175258,
                0.0018680684622811856,
            ],
            [0.0018680684622811856; 3],
            [0.0018680684622811856; 3],
            [0.0018680684622811856; 3],
        ]),
    );

    // geoms: friction/solref/solimp overlays through two classes
    close(
        "geom_friction",
        &flat(&m.geom_friction),
        &flat(&[
            [0.5, 0.005, 0.0001],
            [0.5, 0.005, 0.0001],
            [0.6, 0.01, 0.0001],
            [0.6, 0.01, 0.0001],
            [0.6, 0.01, 0.0001],
            [0.5, 0.005, 0.0001],
            [0.5, 0.005, 0.0001],
        ]),
    );
    let inner = [false, false, true, true, true, false, false];
    for (g, &inn) in inner.iter().enumerate() {
        let sr = if inn { [0.03, 1.0] } else { [0.02, 1.0] };
        assert_eq!(m.geom_solref[g], sr, "geom_solref[{g}]");
        assert_eq!(m.geom_solimp[g], [0.7, 0.95, 0.001, 0.5, 2.0]);
        assert_eq!(m.geom_margin[g], if inn { 0.002 } else { 0.0 });
        assert_eq!(m.geom_gap[g], if inn { 0.001 } else { 0.0 });
        assert_eq!(m.geom_priority[g], if inn { 2 } else { 0 });
        assert_eq!(m.geom_condim[g], if inn { 6 } else { 3 });
        assert_eq!(m.geom_solmix[g], if inn { 0.5 } else { 1.0 });
    }
    assert_eq!(m.geom_contype, [1, 1, 1, 1, 1, 2, 1]);
    assert_eq!(m.geom_conaffinity, [1, 1, 1, 1, 1, 5, 1]);
    close(
        "geom_rbound",
        &m.geom_rbound,
        &[
            0.0,
            0.1,
            0.1044030650891055,
            0.05,
            0.053851648071345036,
            0.15000000000000002,
            0.05,
        ],
    );

    // options (MuJoCo: integrator 1, cone 1, disableflags 295552 =
    // gravity | warmstart | eulerdamp | island)
    let o = &m.opt;
    assert_eq!(o.integrator, Integrator::Rk4);
    assert_eq!(o.cone, Cone::Elliptic);
    assert_eq!((o.iterations, o.ls_iterations), (17, 9));
    assert_eq!(
        (o.tolerance, o.ls_tolerance, o.impratio, o.o_margin),
        (1e-9, 0.02, 3.0, 0.004)
    );
    assert!(!o.eulerdamp);
    assert_eq!(
        o.disableflags,
        disable::GRAVITY | disable::WARMSTART | disable::ISLAND
    );
    assert_eq!(u64::from(o.disableflags) | (1 << 15), 295552);
}

/// `settotalmass` scales every body's mass and principal moments by one
/// factor (MuJoCo's `mj_setTotalmass`, after the whole model is compiled),
/// so centres of mass and principal frames are unchanged.
#[test]
fn settotalmass_scales_masses_and_inertias() {
    let body = |extra: &str| {
        format!(
            r#"<mujoco><compiler {extra}/><worldbody>
  <body><joint/><geom type="box" size="0.1 0.2 0.3" pos="0.1 0 0"/>
    <geom type="sphere" size="0.1"/>
    <body pos="0 0 1"><joint/><inertial pos="0 0 0" mass="2" diaginertia="1 2 2.5"/></body>
  </body></worldbody></mujoco>"#
        )
    };
    let plain = load(&body(""));
    let scaled = load(&body(r#"settotalmass="3""#));
    let before: f64 = plain.body_mass.iter().sum();
    let k = 3.0 / before;
    for b in 1..plain.nbody {
        close("mass", &[scaled.body_mass[b]], &[plain.body_mass[b] * k]);
        let want: Vec<f64> = plain.body_inertia[b].iter().map(|x| x * k).collect();
        close("inertia", &scaled.body_inertia[b], &want);
        assert_eq!(scaled.body_ipos[b], plain.body_ipos[b]);
        assert_eq!(scaled.body_iquat[b], plain.body_iquat[b]);
    }
    // zero or negative: no scaling (MuJoCo's default is -1)
    assert_eq!(
        load(&body(r#"settotalmass="0""#)).body_mass,
        plain.body_mass
    );
    assert_eq!(
        load(&body(r#"settotalmass="-1""#)).body_mass,
        plain.body_mass
    );
}

/// autolimits (on by default): `limited="auto"` means limited iff
/// `range[0] < range[1]`; with autolimits off, a range needs `limited`.
#[test]
fn autolimits_rules() {
    let m = load(
        r#"<mujoco><compiler angle="radian"/><worldbody><body>
  <joint name="a" range="-1 1"/><joint name="b" range="1 -1"/><joint name="c"/>
  <joint name="d" type="slide" limited="false" range="-1 1"/>
  <geom size="0.1"/></body></worldbody></mujoco>"#,
    );
    assert_eq!(m.jnt_limited, [true, false, false, false]);
    assert_eq!(m.jnt_range[1], [1.0, -1.0]);
    let m = load(
        r#"<mujoco><compiler autolimits="false"/><worldbody><body>
  <joint limited="true" range="-90 90"/><joint range="0 0"/>
  <geom size="0.1"/></body></worldbody></mujoco>"#,
    );
    assert_eq!(m.jnt_limited, [true, false]);
    close(
        "range",
        &m.jnt_range[0],
        &[-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2],
    );
    // a free joint is never limited, whatever its class says
    let m = load(
        r#"<mujoco><default><joint limited="true" range="-1 1"/></default><worldbody>
  <body><joint type="free"/><geom size="0.1"/></body></worldbody></mujoco>"#,
    );
    assert_eq!(m.jnt_limited, [false]);
    assert_eq!(m.jnt_range, [[-1.0, 1.0]]);
}

/// Free-joint `qpos0` is the body's compiled frame: the quaternion
/// normalised, or resolved from `euler` in the compiler's unit and sequence.
#[test]
fn free_joint_qpos0_is_the_body_frame() {
    let m = load(
        r#"<mujoco><worldbody>
  <body pos="1 2 3" quat="2 0 0 2"><freejoint/><geom size="0.1"/></body>
  <body pos="0 0 1" euler="90 0 0"><freejoint/><geom size="0.1"/></body>
</worldbody></mujoco>"#,
    );
    let h = std::f64::consts::FRAC_1_SQRT_2;
    close(
        "qpos0",
        &m.qpos0,
        &[1.0, 2.0, 3.0, h, 0.0, 0.0, h, 0.0, 0.0, 1.0, h, h, 0.0, 0.0],
    );
    assert_eq!(m.qpos_spring, m.qpos0);
    assert_eq!(m.body_dofadr, [0, 0, 6]);
    assert_eq!(m.dof_parentid[6], None);
}

/// The report lists every accepted-and-ignored element with its line.
#[test]
fn ignored_elements_are_reported() {
    let xml = r#"<mujoco>
  <size nstack="1000"/>
  <visual><map znear="0.01"/></visual>
  <statistic extent="2"/>
  <custom><numeric name="n" data="1 2"/><text name="t" data="x"/></custom>
  <asset>
    <texture name="tx" builtin="checker" width="8" height="8"/>
    <material name="mat" texture="tx"/>
  </asset>
  <default><site size="0.1"/><camera fovy="40"/><tendon/></default>
  <worldbody>
    <light pos="0 0 3"/>
    <camera name="c" pos="0 -1 0"/>
    <geom type="plane" size="1 1 1" material="mat" rgba="1 0 0 1"/>
    <body><joint/><geom size="0.1"/><site name="s"/></body>
  </worldbody>
  <tendon/>
  <keyframe><key qpos="0"/></keyframe>
</mujoco>"#;
    let (m, report) = load_str_report(xml, "t.xml").unwrap();
    assert_eq!(m.ngeom, 2);
    // rgba is compiled for the replay page; MuJoCo's default where unset
    assert_eq!(m.geom_rgba, [[1.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.5, 1.0]]);
    let got: Vec<(&str, u32)> = report
        .ignored
        .iter()
        .map(|i| (i.element.as_str(), i.line))
        .collect();
    assert_eq!(
        got,
        [
            ("size", 2),
            ("visual", 3),
            ("statistic", 4),
            ("custom", 5),
            ("asset", 6),
            ("site", 10),
            ("camera", 10),
            ("tendon", 10),
            ("light", 12),
            ("camera", 13),
            ("site", 15),
            ("tendon", 17),
            ("keyframe", 18),
        ]
    );
    let asset = &report.ignored[4];
    assert!(asset.what.ends_with(": 1 texture, 1 material"), "{asset:?}");
    let custom = &report.ignored[3];
    assert!(custom.what.ends_with(": 1 numeric, 1 text"), "{custom:?}");
    // load_str compiles the same model
    assert_eq!(load(xml), m);
}

/// Planes: no mass, rbound 0, allowed in the world and in joint-free
/// bodies welded to it.
#[test]
fn planes_in_static_bodies() {
    let m = load(
        r#"<mujoco><worldbody>
  <geom type="plane" size="0 0 1"/>
  <body pos="0 0 1"><geom type="plane" size="2 2 0.1"/></body>
</worldbody></mujoco>"#,
    );
    assert_eq!(m.geom_rbound, [0.0, 0.0]);
    assert_eq!(m.body_mass, [0.0, 0.0]);
    assert_eq!(m.geom_size[1], [2.0, 2.0, 0.1]);
}
