//! The Gymnasium MuJoCo v5 tasks against what Gymnasium 1.2.2 itself
//! returns (`tests/data/tasks_gymnasium/`, see its README): every recorded
//! step is replayed from its recorded state (`qpos`, `qvel`,
//! `qacc_warmstart`) with its action for one control step, in `f64`, and
//! the observation, reward, each reward term and `terminated`/`truncated`
//! are compared scaled, `|x - ref| <= tol max(1, |ref|)`. The reset
//! distributions are checked by their ranges and moments, and the reset
//! observations against `resets[]`.

use horde_env::episode::classify;
use horde_env::tasks::ant::Ant;
use horde_env::tasks::half_cheetah::HalfCheetah;
use horde_env::tasks::hopper::Hopper;
use horde_env::tasks::inverted_double_pendulum::InvertedDoublePendulum;
use horde_env::tasks::inverted_pendulum::InvertedPendulum;
use horde_env::tasks::reacher::Reacher;
use horde_env::tasks::walker2d::Walker2d;
use horde_env::{Key, Task};
use horde_physics::testing::{data_fixture, f64s};
use horde_physics::{Data, Model};
use serde_json::Value;

fn fixture(name: &str) -> Value {
    data_fixture("tasks_gymnasium", name)
}

fn model<T: Task>() -> Model {
    horde_mjcf::load_str(T::MJCF, T::MJCF_FILE).unwrap()
}

/// Largest scaled errors of a replay.
#[derive(Debug, Default)]
struct Errors {
    obs: f64,
    reward: f64,
    /// per reward term, in `T::REWARD_TERMS` order
    terms: Vec<f64>,
    reset_obs: f64,
    steps: usize,
    terminated: usize,
    truncated: usize,
}

fn scaled(x: f64, r: f64) -> f64 {
    (x - r).abs() / r.abs().max(1.0)
}

/// Replays every step of the fixture `name` with `task` (default
/// parameters: the fixtures use Gymnasium's defaults).
fn replay<T: Task>(task: &T, name: &str) -> Errors {
    let fx = fixture(name);
    assert_eq!(fx["kwargs"], serde_json::json!({}), "default kwargs");
    assert_eq!(fx["frame_skip"].as_u64().unwrap() as usize, T::FRAME_SKIP);
    assert_eq!(
        fx["max_episode_steps"].as_u64().unwrap() as u32,
        T::MAX_EPISODE_STEPS
    );
    assert_eq!(fx["obs_dim"].as_u64().unwrap() as usize, task.obs_dim());
    let m = model::<T>();
    task.check_model(&m).unwrap();
    let nt = T::REWARD_TERMS.len();
    let mut err = Errors {
        terms: vec![0.0; nt],
        ..Errors::default()
    };
    let mut d = Data::<f64>::new(&m, 1).unwrap();
    let b = &mut d.blocks[0];
    let (mut obs, mut pre, mut terms) = (
        vec![0.0; task.obs_dim()],
        vec![0.0; T::PRE_DIM],
        vec![0.0; nt],
    );
    let mut act = vec![0.0; T::ACT_DIM];

    // Reset observations: the state after Gymnasium's reset noise, observed
    // after a forward pass (Gymnasium's `set_state` runs `mj_forward`).
    let resets = fx["resets"].as_array().unwrap();
    for r in resets {
        b.set_world(0, &f64s(&r["qpos"]), &f64s(&r["qvel"]));
        horde_physics::forward(&m, b);
        task.observe(b, &mut obs);
        for (x, r) in obs.iter().zip(f64s(&r["obs"])) {
            err.reset_obs = err.reset_obs.max(scaled(*x, r));
        }
    }
    let starts: Vec<usize> = resets
        .iter()
        .map(|r| r["step"].as_u64().unwrap() as usize)
        .collect();

    for (i, s) in fx["steps"].as_array().unwrap().iter().enumerate() {
        b.set_world(0, &f64s(&s["qpos"]), &f64s(&s["qvel"]));
        b.qacc_warmstart
            .copy_from_slice(&f64s(&s["qacc_warmstart"]));
        if starts.contains(&i) {
            // an episode's first step: what the reset kept (after the
            // reset's forward pass; `set_world` zeroes `cfrc_ext`, as
            // mj_resetData does); otherwise `pre` is what the replay of
            // the previous step kept (the next state's, up to round-off)
            horde_physics::forward(&m, b);
            task.keep(b, &mut pre);
        }
        act.copy_from_slice(&f64s(&s["action"]));
        task.apply_action(&act, &mut b.ctrl);
        for _ in 0..T::FRAME_SKIP {
            horde_physics::step(&m, b);
        }
        if T::NEEDS_FORWARD {
            horde_physics::forward(&m, b);
        }
        if T::NEEDS_CFRC_EXT {
            horde_physics::rne_post_constraint(b);
        }
        task.observe(b, &mut obs);
        let term = task.terminated(&pre, b, &obs);
        let rew = task.reward(&pre, b, &act, term, &mut terms);
        task.keep(b, &mut pre);
        for (x, r) in obs.iter().zip(f64s(&s["obs"])) {
            err.obs = err.obs.max(scaled(*x, r));
        }
        err.reward = err.reward.max(scaled(rew, s["reward"].as_f64().unwrap()));
        for (k, name) in T::REWARD_TERMS.iter().enumerate() {
            let r = s["info"][*name]
                .as_f64()
                .unwrap_or_else(|| panic!("step {i}: info has no {name}"));
            err.terms[k] = err.terms[k].max(scaled(terms[k], r));
        }
        // terminated, and truncated as the env classifies the step (the
        // episode's step count from the fixture's episode starts).
        let start = starts.iter().rev().find(|&&st| st <= i).copied().unwrap();
        let end = classify(term > 0.0, (i - start + 1) as u32, T::MAX_EPISODE_STEPS);
        assert_eq!(
            end.terminated,
            s["terminated"].as_bool().unwrap(),
            "step {i}"
        );
        assert_eq!(end.truncated, s["truncated"].as_bool().unwrap(), "step {i}");
        if end.done() {
            assert!(
                starts.contains(&(i + 1)) || i + 1 == starts.len(),
                "step {i}"
            );
        }
        err.terminated += end.terminated as usize;
        err.truncated += end.truncated as usize;
        err.steps += 1;
    }
    eprintln!("{name}: {err:?}");
    err
}

/// Checks the errors against `tol`, and the reward and reward terms
/// `f32_terms` against [`f32_tol`] where Gymnasium computes them in `float32`.
fn check<T: Task>(err: &Errors, tol: f64, f32_terms: &[&str]) {
    let f32_tol = f32_tol::<T>();
    assert!(err.steps >= 300);
    assert!(err.obs <= tol, "obs {:e} > {tol:e}", err.obs);
    let rtol = if f32_terms.is_empty() { tol } else { f32_tol };
    assert!(err.reward <= rtol, "reward {:e} > {rtol:e}", err.reward);
    for (k, e) in err.terms.iter().enumerate() {
        let name = T::REWARD_TERMS[k];
        let tol = if f32_terms.contains(&name) {
            f32_tol
        } else {
            tol
        };
        assert!(*e <= tol, "{name}: {e:e} > {tol:e}");
    }
    assert!(err.reset_obs <= 1e-12, "reset obs {:e}", err.reset_obs);
}

/// Where Gymnasium computes a reward term from the `float32` action
/// (`reward_ctrl = -weight * np.square(action).sum()`: `float32`
/// arithmetic), its value has `float32` rounding: `ACT_DIM` squares, the
/// additions and the weight, each rounded once, bound it by `(ACT_DIM + 1)
/// eps / 2` relative (1.5 eps for Reacher's 2 actions, 4.5 eps for Ant's 8).
fn f32_tol<T: Task>() -> f64 {
    (T::ACT_DIM + 1) as f64 * f32::EPSILON as f64 / 2.0
}

/// Mean and population standard deviation.
fn moments(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// `n` reset states of `task` from independent keys: `[n][nq]`, `[n][nv]`.
fn resets<T: Task>(task: &T, m: &Model, n: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let root = Key::from_seed(11);
    (0..n)
        .map(|i| {
            let (mut q, mut v) = (vec![0.0; m.nq], vec![0.0; m.nv]);
            task.reset(m, root.fold_in(i as u64), &mut q, &mut v);
            (q, v)
        })
        .unzip()
}

fn column(rows: &[Vec<f64>], j: usize) -> Vec<f64> {
    rows.iter().map(|r| r[j]).collect()
}

/// A coordinate uniform in `[c - s, c + s]`: range, mean and std
/// (`s / sqrt 3`) within 5 standard errors.
fn assert_uniform(x: &[f64], c: f64, s: f64, what: &str) {
    let n = x.len() as f64;
    assert!(x.iter().all(|v| (v - c).abs() <= s), "{what}: out of range");
    let (mean, std) = moments(x);
    let sd = s / 3f64.sqrt();
    assert!(
        (mean - c).abs() < 5.0 * sd / n.sqrt(),
        "{what}: mean {mean}"
    );
    // std of the sample std of a uniform: sd * sqrt(0.8 / n) / 2 roughly
    assert!(
        (std - sd).abs() < 5.0 * sd * (0.2 / n).sqrt(),
        "{what}: std {std}"
    );
}

/// A coordinate normal with mean `c` and std `s`.
fn assert_normal(x: &[f64], c: f64, s: f64, what: &str) {
    let n = x.len() as f64;
    let (mean, std) = moments(x);
    assert!((mean - c).abs() < 5.0 * s / n.sqrt(), "{what}: mean {mean}");
    assert!(
        (std - s).abs() < 5.0 * s / (2.0 * n).sqrt(),
        "{what}: std {std}"
    );
    let kurt = x.iter().map(|v| ((v - c) / s).powi(4)).sum::<f64>() / n;
    assert!((kurt - 3.0).abs() < 0.3, "{what}: kurtosis {kurt}");
}

/// Every fixture reset lies in the task's reset distribution's support.
fn fixture_resets(name: &str) -> Vec<(Vec<f64>, Vec<f64>)> {
    fixture(name)["resets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (f64s(&r["qpos"]), f64s(&r["qvel"])))
        .collect()
}

#[test]
fn inverted_pendulum_matches_gymnasium() {
    let err = replay(&InvertedPendulum::default(), "invertedpendulum");
    // MuJoCo's solver stops early on this model (the README allows up to
    // 10x its "converged vs default" qvel figure, 1.4e-6); horde's solver
    // stops where MuJoCo's does: measured 4e-16, held to 1e-8.
    check::<InvertedPendulum>(&err, 1e-8, &[]);
    assert!(err.terminated > 10, "{err:?}");
}

#[test]
fn inverted_double_pendulum_matches_gymnasium() {
    let err = replay(&InvertedDoublePendulum::default(), "inverteddoublependulum");
    // The solver stops early here too (allowed: 10x qvel 2.1e-8); measured
    // 9e-16, held to 1e-8.
    check::<InvertedDoublePendulum>(&err, 1e-8, &[]);
    assert!(err.terminated > 10, "{err:?}");
}

#[test]
fn reacher_matches_gymnasium() {
    let err = replay(&Reacher::default(), "reacher");
    // MuJoCo's solver converges fully on this model; `reward_ctrl` is
    // Gymnasium's float32 arithmetic.
    check::<Reacher>(&err, 1e-8, &["reward_ctrl"]);
    // The distance term alone (float64 in Gymnasium) to 1e-8.
    assert!(err.terms[0] <= 1e-8, "{err:?}");
    assert_eq!((err.terminated, err.truncated), (0, 6), "{err:?}");
}

#[test]
fn half_cheetah_matches_gymnasium() {
    let err = replay(&HalfCheetah::default(), "halfcheetah");
    // Contacts (capsules on the plane) through the Newton solver, which
    // converges fully; `reward_ctrl` is Gymnasium's float32 arithmetic.
    check::<HalfCheetah>(&err, 1e-8, &["reward_ctrl"]);
    assert!(err.terms[0] <= 1e-8, "{err:?}");
    assert_eq!((err.terminated, err.truncated), (0, 0), "{err:?}");
}

#[test]
fn hopper_matches_gymnasium() {
    let err = replay(&Hopper::default(), "hopper");
    check::<Hopper>(&err, 1e-8, &["reward_ctrl"]);
    assert!(err.terms[0] <= 1e-8 && err.terms[2] == 0.0, "{err:?}");
    // 16 falls in 300 steps: the healthy rule is exercised
    assert_eq!((err.terminated, err.truncated), (16, 0), "{err:?}");
}

#[test]
fn walker2d_matches_gymnasium() {
    let err = replay(&Walker2d::default(), "walker2d");
    check::<Walker2d>(&err, 1e-8, &["reward_ctrl"]);
    assert!(err.terms[0] <= 1e-8 && err.terms[2] == 0.0, "{err:?}");
    assert_eq!((err.terminated, err.truncated), (15, 0), "{err:?}");
}

#[test]
fn ant_matches_gymnasium() {
    let err = replay(&Ant::default(), "ant");
    // a free joint under RK4 (MuJoCo 4.0.1's stage transport), contacts
    // through the Newton solver, cfrc_ext from mj_rnePostConstraint in the
    // observation and the contact cost
    check::<Ant>(&err, 1e-8, &["reward_ctrl"]);
    assert!(
        err.terms[0] <= 1e-8 && err.terms[2] <= 1e-8 && err.terms[3] == 0.0,
        "{err:?}"
    );
    assert_eq!((err.terminated, err.truncated), (3, 0), "{err:?}");
}

/// Ant's healthy rule is a closed interval on the torso height, and its
/// observation drops the contact forces on request.
#[test]
fn ant_healthy_rule_and_observation_layout() {
    let m = model::<Ant>();
    let mut d = Data::<f64>::new(&m, 1).unwrap();
    let b = &mut d.blocks[0];
    let t = Ant::default();
    assert_eq!(t.obs_dim(), 105);
    let mut q = m.qpos0.clone();
    let v = vec![0.0; m.nv];
    for (z, healthy) in [(0.2, true), (1.0, true), (0.19, false), (1.01, false)] {
        q[2] = z;
        b.set_world(0, &q, &v);
        assert_eq!(
            t.terminated(&[0.0], b, &[]),
            (!healthy) as u8 as f64,
            "z {z}"
        );
    }
    let no_cfrc = Ant::from_params(&horde_env::TaskParams::from_iter([(
        "include_cfrc_ext_in_observation".to_string(),
        serde_json::json!(false),
    )]))
    .unwrap();
    assert_eq!(no_cfrc.obs_dim(), 27);
    let mut o = vec![0.0; 27];
    no_cfrc.observe(b, &mut o);
    assert_eq!(&o[..13], &q[2..]);
}

/// With the x position in the observation, the observation is `qpos` then
/// `qvel` whole: one longer, the rest unchanged.
#[test]
fn locomotion_observations_can_include_the_x_position() {
    let params = |v: bool| {
        horde_env::TaskParams::from_iter([(
            "exclude_current_positions_from_observation".to_string(),
            serde_json::json!(v),
        )])
    };
    fn check_one<T: Task>(with_x: &T, default: &T, name: &str) {
        assert_eq!(with_x.obs_dim(), default.obs_dim() + 1, "{name}");
        let m = model::<T>();
        let mut d = Data::<f64>::new(&m, 1).unwrap();
        let b = &mut d.blocks[0];
        let (q, v): (Vec<f64>, Vec<f64>) = (
            (0..m.nq).map(|j| 0.1 * j as f64 + 0.3).collect(),
            (0..m.nv).map(|j| 20.0 - 3.0 * j as f64).collect(),
        );
        b.set_world(0, &q, &v);
        let (mut o1, mut o0) = (vec![0.0; with_x.obs_dim()], vec![0.0; default.obs_dim()]);
        with_x.observe(b, &mut o1);
        default.observe(b, &mut o0);
        assert_eq!(o1[0], q[0], "{name}");
        assert_eq!(&o1[1..], &o0[..], "{name}");
        assert_eq!(&o1[..m.nq], &q[..], "{name}");
    }
    check_one(
        &HalfCheetah::from_params(&params(false)).unwrap(),
        &HalfCheetah::default(),
        "half_cheetah",
    );
    check_one(
        &Hopper::from_params(&params(false)).unwrap(),
        &Hopper::default(),
        "hopper",
    );
    check_one(
        &Walker2d::from_params(&params(false)).unwrap(),
        &Walker2d::default(),
        "walker2d",
    );
}

#[test]
fn locomotion_reset_distributions() {
    let m = model::<HalfCheetah>();
    let (q, v) = resets(&HalfCheetah::default(), &m, 20000);
    for j in 0..m.nq {
        assert_uniform(&column(&q, j), m.qpos0[j], 0.1, "half_cheetah qpos");
        assert_normal(&column(&v, j), 0.0, 0.1, "half_cheetah qvel");
    }
    let m = model::<Hopper>();
    let (q, v) = resets(&Hopper::default(), &m, 20000);
    for j in 0..m.nq {
        assert_uniform(&column(&q, j), m.qpos0[j], 5e-3, "hopper qpos");
        assert_uniform(&column(&v, j), 0.0, 5e-3, "hopper qvel");
    }
    for (q, v) in fixture_resets("hopper") {
        assert!(q.iter().zip(&m.qpos0).all(|(x, c)| (x - c).abs() <= 5e-3));
        assert!(v.iter().all(|x| x.abs() <= 5e-3));
    }
    let m = model::<Walker2d>();
    let (q, v) = resets(&Walker2d::default(), &m, 20000);
    for j in 0..m.nq {
        assert_uniform(&column(&q, j), m.qpos0[j], 5e-3, "walker2d qpos");
        assert_uniform(&column(&v, j), 0.0, 5e-3, "walker2d qvel");
    }
    for (q, v) in fixture_resets("walker2d") {
        assert!(q.iter().zip(&m.qpos0).all(|(x, c)| (x - c).abs() <= 5e-3));
        assert!(v.iter().all(|x| x.abs() <= 5e-3));
    }
    let m = model::<Ant>();
    let (q, v) = resets(&Ant::default(), &m, 20000);
    for j in 0..m.nq {
        assert_uniform(&column(&q, j), m.qpos0[j], 0.1, "ant qpos");
    }
    for j in 0..m.nv {
        assert_normal(&column(&v, j), 0.0, 0.1, "ant qvel");
    }
    for (q, _) in fixture_resets("ant") {
        assert!(q.iter().zip(&m.qpos0).all(|(x, c)| (x - c).abs() <= 0.1));
    }
}

/// The healthy rule: open intervals, every state coordinate for Hopper,
/// `terminate_when_unhealthy = false` keeps episodes going but still
/// withholds the survive reward.
#[test]
fn healthy_rules_follow_gymnasium() {
    let m = model::<Hopper>();
    let mut d = Data::<f64>::new(&m, 1).unwrap();
    let b = &mut d.blocks[0];
    let h = Hopper::default();
    let mut q = m.qpos0.clone();
    let v = vec![0.0; m.nv];
    let mut state = |q: &[f64], v: &[f64], t: &Hopper| {
        b.set_world(0, q, v);
        let pre = [b.qpos[0]];
        let mut terms = [0.0; 3];
        let term = t.terminated(&pre, b, &[]);
        t.reward(&pre, b, &[0.0; 3], term, &mut terms);
        (term, terms[2])
    };
    assert_eq!(state(&q, &v, &h), (0.0, 1.0));
    q[1] = 0.7; // z on the bound: unhealthy
    assert_eq!(state(&q, &v, &h), (1.0, 0.0));
    q[1] = 1.25;
    q[2] = 0.2; // angle on the bound
    assert_eq!(state(&q, &v, &h), (1.0, 0.0));
    q[2] = 0.0;
    let mut v2 = v.clone();
    v2[0] = 100.0; // qvel[0] is part of state_vector()[2:]
    assert_eq!(state(&q, &v2, &h), (1.0, 0.0));
    v2[0] = f64::NAN;
    assert_eq!(state(&q, &v2, &h), (1.0, 0.0));
    let keep_going = Hopper {
        terminate_when_unhealthy: false,
        ..h
    };
    assert_eq!(state(&q, &v2, &keep_going), (0.0, 0.0));
    // healthy_z_range's default upper bound is infinite and survives the
    // round trip through the parameters (JSON has no infinity)
    let p = h.params();
    assert_eq!(p["healthy_z_range"], serde_json::json!([0.7, "inf"]));
    assert_eq!(Hopper::from_params(&p).unwrap(), h);
    let bad = horde_env::TaskParams::from_iter([(
        "healthy_z_range".to_string(),
        serde_json::json!([1.0, 0.5]),
    )]);
    let e = Hopper::from_params(&bad).unwrap_err();
    assert!(
        e.contains("healthy_z_range") && e.contains("low < high"),
        "{e}"
    );
}

#[test]
fn inverted_pendulum_reset_distribution() {
    let t = InvertedPendulum::default();
    let m = model::<InvertedPendulum>();
    let (q, v) = resets(&t, &m, 20000);
    for j in 0..2 {
        assert_uniform(&column(&q, j), m.qpos0[j], 0.01, "qpos");
        assert_uniform(&column(&v, j), 0.0, 0.01, "qvel");
    }
    for (q, v) in fixture_resets("invertedpendulum") {
        assert!(q.iter().chain(&v).all(|x| x.abs() <= 0.01));
    }
    // The parameter scales the noise.
    let t = InvertedPendulum {
        reset_noise_scale: 0.2,
    };
    let (q, _) = resets(&t, &m, 20000);
    assert_uniform(&column(&q, 1), 0.0, 0.2, "qpos scaled");
}

#[test]
fn inverted_double_pendulum_reset_distribution() {
    let t = InvertedDoublePendulum::default();
    let m = model::<InvertedDoublePendulum>();
    let (q, v) = resets(&t, &m, 20000);
    for j in 0..3 {
        assert_uniform(&column(&q, j), m.qpos0[j], 0.1, "qpos");
        assert_normal(&column(&v, j), 0.0, 0.1, "qvel");
    }
    let fx = fixture_resets("inverteddoublependulum");
    for (q, _) in &fx {
        assert!(q.iter().all(|x| x.abs() <= 0.1));
    }
    // Gymnasium's qvel noise is normal with std 0.1: its resets' sample
    // moments agree with that (132 values).
    let all: Vec<f64> = fx.iter().flat_map(|(_, v)| v.clone()).collect();
    let (mean, std) = moments(&all);
    assert!(
        mean.abs() < 0.05 && (std - 0.1).abs() < 0.03,
        "{mean} {std}"
    );
}

#[test]
fn reacher_reset_distribution() {
    let t = Reacher::default();
    let m = model::<Reacher>();
    let (q, v) = resets(&t, &m, 20000);
    for j in 0..2 {
        assert_uniform(&column(&q, j), m.qpos0[j], 0.1, "qpos");
        assert_uniform(&column(&v, j), 0.0, 0.005, "qvel");
    }
    // The goal: uniform in the disc of radius 0.2, so |goal|^2 / 0.04 is
    // uniform in [0, 1) and the angle uniform.
    let r2: Vec<f64> = q
        .iter()
        .map(|q| (q[2] * q[2] + q[3] * q[3]) / 0.04)
        .collect();
    assert_uniform(&r2, 0.5, 0.5, "|goal|^2");
    let ang: Vec<f64> = q.iter().map(|q| q[3].atan2(q[2])).collect();
    assert_uniform(&ang, 0.0, std::f64::consts::PI, "goal angle");
    assert!(v.iter().all(|v| v[2] == 0.0 && v[3] == 0.0));
    for (q, v) in fixture_resets("reacher") {
        assert!(q[..2].iter().all(|x| x.abs() <= 0.1));
        assert!(q[2].hypot(q[3]) < 0.2);
        assert!(v[..2].iter().all(|x| x.abs() <= 0.005));
        assert_eq!(&v[2..], &[0.0, 0.0]);
    }
}
