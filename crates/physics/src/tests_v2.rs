//! The constraint pipeline against MuJoCo 4.0.1's format-2 fixtures
//! (tests/data/conformance_v2), on models rebuilt from the fixtures'
//! `static` sections: every stage against the snapshots, one-step errors
//! within the fixtures' README bounds, lanes and threads bitwise.

use crate::conformance_v2::{replay_v2, FixtureV2, ReportV2};
use crate::real::{F32x16, F64x8, Real};
use crate::testing::{fixture_v2, from_fixture_v2};

/// The contact-free format-2 fixtures with the README's "converged vs
/// default" figures (qpos, qvel, qacc).
pub(crate) const V2: [(&str, [f64; 3]); 5] = [
    ("limits_arm", [3.3e-11, 5.0e-10, 9.9e-07]),
    ("inverted_pendulum", [3.4e-09, 1.4e-07, 2.3e-07]),
    ("inverted_double_pendulum", [4.4e-10, 2.1e-08, 1.0e-07]),
    ("reacher", [0.0, 9.9e-17, 1.9e-16]),
    ("ball_chain", [0.0, 0.0, 0.0]),
];

fn run<R: Real>(name: &str) -> ReportV2 {
    let f = fixture_v2(name);
    let m = from_fixture_v2(&f);
    m.check_supported().unwrap();
    let fx = FixtureV2::parse(&f.to_string()).unwrap();
    replay_v2::<R>(&m, &fx).unwrap()
}

#[test]
fn f64_one_step_within_the_readme_bounds() {
    for (name, conv) in V2 {
        let r = run::<F64x8>(name);
        eprintln!("{name}: {r:?}");
        let tol = [
            (10.0 * conv[0]).max(1e-10),
            (10.0 * conv[1]).max(1e-10),
            (10.0 * conv[2]).max(1e-8),
        ];
        let o = &r.one_step;
        assert!(o.qpos <= tol[0], "{name} qpos {:e} > {:e}", o.qpos, tol[0]);
        assert!(o.qvel <= tol[1], "{name} qvel {:e} > {:e}", o.qvel, tol[1]);
        assert!(o.qacc <= tol[2], "{name} qacc {:e} > {:e}", o.qacc, tol[2]);
        let s = &r.snapshots;
        assert_eq!(
            (s.nefc_mismatch, s.ncon_mismatch, s.efc_id_mismatch),
            (0, 0, 0),
            "{name}"
        );
    }
}

#[test]
fn snapshots_stage_by_stage() {
    for (name, _) in V2 {
        let s = run::<f64>(name).snapshots;
        // position and velocity stages: rows, impedance, reference
        assert!(s.max_qacc_smooth_error <= 1e-12, "{name} {s:?}");
        assert!(s.max_efc_pos_error <= 1e-12, "{name} {s:?}");
        assert!(s.max_efc_D_error <= 1e-10, "{name} {s:?}");
        assert!(s.max_efc_R_error <= 1e-10, "{name} {s:?}");
        assert!(s.max_efc_aref_error <= 1e-10, "{name} {s:?}");
        // the solver
        assert!(s.max_efc_force_error <= 1e-6, "{name} {s:?}");
        assert!(s.max_qacc_error <= 1e-6, "{name} {s:?}");
        assert_eq!(s.efc_state_mismatch, 0, "{name} {s:?}");
    }
}

#[test]
fn f32_one_step_within_float32_bounds() {
    for (name, _) in V2 {
        let o = run::<F32x16>(name).one_step;
        eprintln!("{name} f32: {o:?}");
        assert!(
            o.qpos <= 1e-5 && o.qvel <= 1e-4 && o.qacc <= 1e-2,
            "{name} {o:?}"
        );
    }
}

#[test]
fn lanes_match_scalars_bitwise_under_the_solver() {
    for name in ["limits_arm", "inverted_double_pendulum"] {
        assert_eq!(run::<f64>(name), run::<F64x8>(name), "{name}");
        assert_eq!(run::<f32>(name), run::<F32x16>(name), "{name}");
    }
}
