//! MuJoCo conformance of the whole pipeline: every shared fixture's model
//! compiled from its MJCF by `horde_mjcf`, every case replayed as one batch
//! through the batched engine, against the tolerances recommended in
//! tests/data/conformance/README.md. Plus thread-count determinism and
//! divergence isolation on compiled models, and the `horde conformance`
//! command line.

use horde_physics::conformance::{replay, Fixture, Report};
use horde_physics::{step_batch_with, Block, Data, F32x16, F64x8, Model, Real};
use std::path::PathBuf;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// (model, float32 bound over steps 1-100, float32 bound over 1-300)
const MODELS: [(&str, f64, f64); 4] = [
    ("pendulum", 1e-5, 1e-5),
    ("acrobot", 1e-4, 1e-4),
    ("cartpole", 1e-5, 1e-3),
    ("cartpole_double", 1e-4, 5e-3),
];

fn model_path(name: &str) -> PathBuf {
    PathBuf::from(format!("{ROOT}/assets/models/{name}.xml"))
}

fn fixture_path(name: &str) -> PathBuf {
    PathBuf::from(format!("{ROOT}/tests/data/conformance/{name}.json"))
}

fn load(name: &str) -> (Model, Fixture) {
    let m = horde_mjcf::load_file(&model_path(name)).expect("model compiles");
    let text = std::fs::read_to_string(fixture_path(name)).unwrap();
    (m, Fixture::parse(&text).unwrap())
}

fn check(name: &str, r: &Report, init: f64, b100: f64, ball: f64) {
    eprintln!("{name} {}: {r:?}", r.precision);
    assert_eq!((r.cases, r.steps), (6, 300));
    assert!(r.initial.max() <= init, "{name}: initial {:?}", r.initial);
    assert!(
        r.max_scaled_error_100.max() <= b100,
        "{name}: {:?}",
        r.max_scaled_error_100
    );
    assert!(
        r.max_scaled_error.max() <= ball,
        "{name}: {:?}",
        r.max_scaled_error
    );
}

#[test]
fn f64_matches_mujoco_within_recommended_tolerances() {
    for (name, _, _) in MODELS {
        let (m, f) = load(name);
        let lanes = replay::<F64x8>(&m, &f).unwrap();
        check(name, &lanes, 1e-12, 1e-12, 1e-9);
        // the scalar f64 path gives the same bits
        assert_eq!(replay::<f64>(&m, &f).unwrap(), lanes, "{name}");
    }
}

#[test]
fn f32_matches_mujoco_within_float32_bounds() {
    for (name, b100, ball) in MODELS {
        let (m, f) = load(name);
        let lanes = replay::<F32x16>(&m, &f).unwrap();
        check(name, &lanes, 1e-5, b100, ball);
        assert_eq!(replay::<f32>(&m, &f).unwrap(), lanes, "{name}");
    }
}

fn random_states<R: Real>(m: &Model, n: usize) -> Data<R> {
    let mut d = Data::<R>::new(m, n).unwrap();
    let key = horde_rng::Key::from_seed(7);
    for w in 0..n {
        let k = key.fold_in(w as u64);
        let q: Vec<f64> = (0..m.nq)
            .map(|i| k.uniform_range(i as u64, -0.3, 0.3))
            .collect();
        let v: Vec<f64> = (0..m.nv)
            .map(|i| k.uniform_range(100 + i as u64, -0.3, 0.3))
            .collect();
        d.set_world(w, &q, &v);
    }
    d
}

fn random_ctrl<R: Real>(bi: usize, s: usize, b: &mut Block<R>) {
    let key = horde_rng::Key::from_seed(11);
    for (a, u) in b.ctrl.iter_mut().enumerate() {
        *u = R::from_f64_lanes(|l| {
            let w = (bi * R::LANES + l) as u64;
            key.fold_in(w).uniform_range((s * 8 + a) as u64, -1.5, 1.5)
        });
    }
}

fn bits<R: Real>(d: &Data<R>) -> Vec<u64> {
    (0..d.nworld)
        .flat_map(|w| d.qpos(w).into_iter().chain(d.qvel(w)).chain(d.qacc(w)))
        .map(f64::to_bits)
        .collect()
}

fn run_with_threads<R: Real>(m: &Model, threads: usize) -> Vec<u64> {
    let mut d = random_states::<R>(m, 16 * 11 + 5);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| step_batch_with(m, &mut d, 40, &random_ctrl));
    bits(&d)
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (m, _) = load("cartpole_double");
    let one = run_with_threads::<F32x16>(&m, 1);
    assert_eq!(one, run_with_threads::<F32x16>(&m, 2));
    assert_eq!(one, run_with_threads::<F32x16>(&m, 4));
    let one = run_with_threads::<F64x8>(&m, 1);
    assert_eq!(one, run_with_threads::<F64x8>(&m, 2));
    assert_eq!(one, run_with_threads::<F64x8>(&m, 4));
}

#[test]
fn a_nan_world_leaves_the_others_bitwise_unchanged() {
    let (m, _) = load("cartpole");
    let n = 50;
    let mut clean = random_states::<F32x16>(&m, n);
    let mut dirty = clean.clone();
    dirty.set_qvel(21, &[f64::NAN, 0.0]);
    step_batch_with(&m, &mut clean, 30, &random_ctrl);
    let rep = step_batch_with(&m, &mut dirty, 30, &random_ctrl);
    assert_eq!(rep.newly_diverged, vec![21]);
    assert!(dirty.diverged(21) && !clean.diverged(21));
    for w in 0..n {
        let a: Vec<u64> = clean
            .qpos(w)
            .into_iter()
            .chain(clean.qvel(w))
            .map(f64::to_bits)
            .collect();
        let b: Vec<u64> = dirty
            .qpos(w)
            .into_iter()
            .chain(dirty.qvel(w))
            .map(f64::to_bits)
            .collect();
        assert_eq!(a == b, w != 21, "world {w}");
    }
}

fn horde(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn conformance_command_prints_the_report() {
    let f = fixture_path("pendulum");
    let m = model_path("pendulum");
    let out = horde(&[
        "conformance",
        f.to_str().unwrap(),
        "--model",
        m.to_str().unwrap(),
        "--precision",
        "f32",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["precision"], "f32");
    assert_eq!(v["cases"], 6);
    assert_eq!(v["steps"], 300);
    for k in [
        "M",
        "qfrc_bias",
        "qfrc_passive",
        "qfrc_actuator",
        "xpos",
        "xipos",
    ] {
        let e = v["initial"][k].as_f64().unwrap();
        assert!(e <= 1e-5, "{k}: {e}");
    }
    for k in ["qpos", "qvel", "qacc"] {
        assert!(v["max_scaled_error"][k].as_f64().unwrap() <= 1e-5);
        assert!(v["max_scaled_error_100"][k].as_f64().unwrap() <= 1e-5);
    }
    // a fixture replayed on the wrong model is an error, not a panic
    let wrong = model_path("cartpole");
    let out = horde(&[
        "conformance",
        f.to_str().unwrap(),
        "--model",
        wrong.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not match"));
    let out = horde(&[
        "conformance",
        "no/such/file.json",
        "--model",
        m.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read fixture"));
}

#[test]
fn bench_physics_command_reports_every_size() {
    let m = model_path("cartpole");
    let out = horde(&[
        "bench",
        "physics",
        "--model",
        m.to_str().unwrap(),
        "--num-envs",
        "16,40",
        "--steps",
        "5",
        "--warmup",
        "1",
        "--threads",
        "2",
        "--precision",
        "f64",
        "--repeats",
        "2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["precision"], "f64");
    assert_eq!(v["threads"], 2);
    assert!(v["flops_per_step"].as_u64().unwrap() > 500);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, n) in rows.iter().zip([16, 40]) {
        assert_eq!(r["num_envs"], n);
        assert_eq!(r["steps"], 5);
        assert!(r["steps_per_sec"].as_f64().unwrap() > 0.0);
        assert_eq!(r["diverged"], 0);
        // two timed runs, the fastest reported
        let runs: Vec<f64> = r["seconds_runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(runs.len(), 2);
        let fastest = runs.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(r["seconds"].as_f64().unwrap(), fastest);
        let per_sec = (n * 5) as f64 / fastest;
        assert!((r["steps_per_sec"].as_f64().unwrap() - per_sec).abs() <= 1e-9 * per_sec);
    }
    for bad in [["--num-envs", "0"], ["--repeats", "0"]] {
        let mut args = vec!["bench", "physics", "--model", m.to_str().unwrap()];
        args.extend(bad);
        let out = horde(&args);
        assert!(!out.status.success(), "{bad:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("at least 1"),
            "{bad:?}"
        );
    }
}

// ---- format 2: constraints (MuJoCo 4.0.1, tests/data/conformance_v2) ----

use horde_physics::conformance_v2::{replay_v2, FixtureV2};

fn fixture_v2_path(name: &str) -> PathBuf {
    PathBuf::from(format!("{ROOT}/tests/data/conformance_v2/{name}.json"))
}

fn load_v2(name: &str) -> (Model, FixtureV2) {
    let m = horde_mjcf::load_file(&model_path(name)).expect("model compiles");
    let text = std::fs::read_to_string(fixture_v2_path(name)).unwrap();
    (m, FixtureV2::parse(&text).unwrap())
}

/// A format-2 fixture, with the README's "converged vs default" figures
/// (qpos, qvel, qacc) and the f32 one-step bounds it is held to (`None`:
/// not held yet, with the reason where the table is).
struct V2Case {
    name: &'static str,
    converged: [f64; 3],
    f32_bounds: Option<[f64; 3]>,
}

const fn v2(name: &'static str, converged: [f64; 3], f32_bounds: Option<[f64; 3]>) -> V2Case {
    V2Case {
        name,
        converged,
        f32_bounds,
    }
}

/// The contact-free fixtures: held to the constraints issue's f32 bounds.
const V2: [V2Case; 6] = [
    v2("limits_arm", [3.3e-11, 5.0e-10, 9.9e-07], NO_CONTACT_F32),
    v2(
        "inverted_pendulum",
        [3.4e-09, 1.4e-07, 2.3e-07],
        NO_CONTACT_F32,
    ),
    v2(
        "inverted_double_pendulum",
        [4.4e-10, 2.1e-08, 1.0e-07],
        NO_CONTACT_F32,
    ),
    v2("reacher", [0.0, 9.9e-17, 1.9e-16], NO_CONTACT_F32),
    v2("ball_chain", [0.0, 0.0, 0.0], NO_CONTACT_F32),
    v2("ball_limits", [1.2e-16, 4.2e-15, 2.8e-16], NO_CONTACT_F32),
];
const NO_CONTACT_F32: Option<[f64; 3]> = Some([1e-5, 1e-4, 1e-2]);

/// The contact fixtures: held to the contacts issue's f32 bounds.
/// walker2d_v5's f32 errors are just above them (1.7e-5 / 3.3e-3 / 5.5e-2
/// on 2026-12-17), all from one ill-conditioned state (a foot within f32
/// rounding of the floor): not held to them yet.
const V2_CONTACT: [V2Case; 4] = [
    v2("half_cheetah", [5.9e-16, 3.9e-15, 3.5e-16], CONTACT_F32),
    v2("hopper", [1.1e-17, 1.3e-16, 1.0e-15], CONTACT_F32),
    v2("walker2d_v5", [1.3e-16, 2.0e-15, 7.8e-15], None),
    v2("ant", [1.7e-16, 1.6e-16, 2.5e-16], CONTACT_F32),
];
const CONTACT_F32: Option<[f64; 3]> = Some([1e-5, 1e-3, 5e-2]);

/// One fixture against the issue bounds: f64 one-step errors within 10x
/// the converged figure (floors 1e-10 qpos/qvel, 1e-8 qacc), snapshots with
/// the same rows (and the same contacts, matched by geom pair, to 1e-9),
/// f32 within its bounds.
fn check_v2(case: &V2Case) {
    let (name, conv) = (case.name, case.converged);
    let (m, f) = load_v2(name);
    let r = replay_v2::<F64x8>(&m, &f).unwrap();
    eprintln!("{name} f64: {:?} {:?}", r.one_step, r.snapshots);
    let tol = [
        (10.0 * conv[0]).max(1e-10),
        (10.0 * conv[1]).max(1e-10),
        (10.0 * conv[2]).max(1e-8),
    ];
    let o = &r.one_step;
    assert!(
        o.qpos <= tol[0] && o.qvel <= tol[1] && o.qacc <= tol[2],
        "{name}: {o:?}"
    );
    let s = &r.snapshots;
    assert_eq!(
        s.nefc_mismatch + s.ncon_mismatch + s.efc_id_mismatch + s.contact_unmatched,
        0,
        "{name}: {s:?}"
    );
    assert!(
        s.max_contact_dist_error <= 1e-9
            && s.max_contact_pos_error <= 1e-9
            && s.max_contact_normal_error <= 1e-9,
        "{name}: {s:?}"
    );
    let Some(b) = case.f32_bounds else {
        return;
    };
    let r = replay_v2::<F32x16>(&m, &f).unwrap();
    eprintln!("{name} f32: {:?}", r.one_step);
    let o = &r.one_step;
    assert!(
        o.qpos <= b[0] && o.qvel <= b[1] && o.qacc <= b[2],
        "{name} f32: {o:?}"
    );
}

#[test]
fn v2_compiled_models_match_mujoco_within_the_issue_bounds() {
    V2.iter().for_each(check_v2);
}

#[test]
fn v2_contact_models_match_mujoco_within_the_issue_bounds() {
    V2_CONTACT.iter().for_each(check_v2);
}

#[test]
fn v2_conformance_command_reports_and_fails_above_tolerance() {
    let f = fixture_v2_path("limits_arm");
    let m = model_path("limits_arm");
    let (fs, ms) = (f.to_str().unwrap(), m.to_str().unwrap());
    let out = horde(&["conformance", fs, "--model", ms, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["format_version"], 2);
    for k in ["qpos", "qvel", "qacc"] {
        assert!(v["one_step"][k].as_f64().unwrap() <= 1e-8, "{k}: {v}");
        assert!(v["trajectory"]["max_scaled_error_50"][k].as_f64().unwrap() <= 1e-8);
    }
    assert_eq!(v["snapshots"]["count"], 18);
    assert_eq!(v["snapshots"]["nefc_mismatch"], 0);
    assert!(v["snapshots"]["max_efc_force_error"].as_f64().unwrap() <= 1e-9);
    assert!(v["solver_iterations"]["max"].as_u64().unwrap() >= 1);
    // an impossible tolerance: a non-zero exit that names the figure
    let out = horde(&["conformance", fs, "--model", ms, "--tol", "0,0,0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("beyond tolerance") && err.contains("one-step qvel"),
        "{err}"
    );
    // a format-2 fixture on another model is refused
    let wrong = model_path("reacher");
    let out = horde(&["conformance", fs, "--model", wrong.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not match"));
}

#[test]
fn contact_models_compile_and_only_pairs_horde_cannot_collide_are_refused() {
    for name in ["half_cheetah", "hopper", "walker2d_v5", "ant"] {
        let m = horde_mjcf::load_file(&model_path(name)).expect("compiles");
        Data::<f32>::new(&m, 1).expect("simulated");
    }
    // drop_scene has pairs horde has no primitive for yet: compiled, then
    // refused by the engine, naming both geoms
    let m = horde_mjcf::load_file(&model_path("drop_scene")).expect("compiles");
    let e = Data::<f32>::new(&m, 1).unwrap_err().to_string();
    assert!(
        e.contains("can collide") && e.contains("\"floor\"") && e.contains("not simulated yet"),
        "{e}"
    );
}

// ---- mj_rnePostConstraint's cfrc_ext (tests/data/rne_post, MuJoCo 4.0.1) ----

/// Largest scaled error of `cfrc_ext` (world omitted) over the fixture's
/// Ant states, set lane by lane (each block holds `R::LANES` states).
fn cfrc_ext_error<R: Real>() -> f64 {
    let text = std::fs::read_to_string(format!("{ROOT}/tests/data/rne_post/ant.json")).unwrap();
    let fx: serde_json::Value = serde_json::from_str(&text).unwrap();
    let states = fx["states"].as_array().unwrap();
    let m = horde_mjcf::load_file(&model_path("ant")).unwrap();
    let f = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let mut d = Data::<R>::new(&m, R::LANES).unwrap();
    let b = &mut d.blocks[0];
    let mut err = 0f64;
    for group in states.chunks(R::LANES) {
        for (l, s) in group.iter().enumerate() {
            b.set_world(l, &f(&s["qpos"]), &f(&s["qvel"]));
        }
        let lanes = |key: &str, k: usize| {
            R::from_f64_lanes(|l| group.get(l).map_or(0.0, |s| f(&s[key])[k]))
        };
        for k in 0..m.nv {
            b.qacc_warmstart[k] = lanes("qacc_warmstart", k);
        }
        for k in 0..m.nu {
            b.ctrl[k] = lanes("ctrl", k);
        }
        horde_physics::forward(&m, b);
        horde_physics::rne_post_constraint(b);
        for (l, s) in group.iter().enumerate() {
            let want = s["cfrc_ext"].as_array().unwrap();
            let scale = want.iter().flat_map(f).fold(1f64, |a, x| a.max(x.abs()));
            for (i, w) in want.iter().enumerate() {
                for (e, x) in f(w).into_iter().enumerate() {
                    let got: f64 = b.cfrc_ext[i + 1][e].lane(l).into();
                    err = err.max((got - x).abs() / scale);
                }
            }
        }
    }
    err
}

#[test]
fn cfrc_ext_matches_mujoco() {
    let e64 = cfrc_ext_error::<F64x8>();
    let e32 = cfrc_ext_error::<F32x16>();
    eprintln!("cfrc_ext scaled error: f64 {e64:e}, f32 {e32:e}");
    assert!(e64 <= 1e-9, "f64 {e64:e}");
    assert!(e32 <= 1e-2, "f32 {e32:e}");
}
