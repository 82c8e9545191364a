//! The task interface on the registered Gymnasium tasks and on a task that
//! uses the state before the step: lanes equal scalar code bit for bit,
//! reward terms add up to the reward, episode limits, parameters.

use horde_env::random::uniform_actions;
use horde_env::task::{no_params, Task, TaskParams};
use horde_env::tasks::inverted_double_pendulum::InvertedDoublePendulum;
use horde_env::tasks::inverted_pendulum::InvertedPendulum;
use horde_env::tasks::reacher::Reacher;
use horde_env::{make, make_with_params, BatchEnv, EnvConfig, Key, VecEnv};
use horde_physics::{Block, F32x16, Model, Real};

/// Actions uniform in the env's action space.
fn actions(env: &dyn BatchEnv, step: u64, out: &mut [f32]) {
    uniform_actions(Key::from_seed(4), step, out);
    let ad = env.act_dim();
    for (i, a) in out.iter_mut().enumerate() {
        let (lo, hi) = (env.action_low()[i % ad], env.action_high()[i % ad]);
        *a = 0.5 * (lo + hi) + 0.5 * (hi - lo) * *a;
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// 16 envs on one `F32x16` block give the bits of 16 envs stepped one world
/// at a time in plain `f32`, autoresets included.
fn lanes_equal_scalar<T: Task>() {
    let n = 16;
    let mut lanes = VecEnv::<T, F32x16>::new(n).unwrap();
    let mut scalar = VecEnv::<T, f32>::new(n).unwrap();
    lanes.reset(Key::from_seed(3));
    scalar.reset(Key::from_seed(3));
    assert_eq!(bits(lanes.obs()), bits(scalar.obs()));
    let mut act = vec![0.0f32; n * T::ACT_DIM];
    let mut ended = 0;
    for step in 0..300u64 {
        actions(&lanes, step, &mut act);
        let a = lanes.step(&act);
        let (obs, rew, terms, fin) = (
            bits(a.obs),
            bits(a.reward),
            bits(a.reward_terms),
            bits(a.final_obs),
        );
        let (term, trunc) = (a.terminated.to_vec(), a.truncated.to_vec());
        let b = scalar.step(&act);
        assert_eq!(obs, bits(b.obs), "{} step {step}", T::NAME);
        assert_eq!(fin, bits(b.final_obs), "{} step {step}", T::NAME);
        assert_eq!(rew, bits(b.reward), "{} step {step}", T::NAME);
        assert_eq!(terms, bits(b.reward_terms), "{} step {step}", T::NAME);
        assert_eq!(term, b.terminated, "{} step {step}", T::NAME);
        assert_eq!(trunc, b.truncated, "{} step {step}", T::NAME);
        ended += term.iter().chain(&trunc).filter(|&&d| d).count();
    }
    assert!(ended > 16, "{}: {ended} episodes ended", T::NAME);
    assert_eq!(lanes.diverged_count(), 0);
}

#[test]
fn inverted_pendulum_lanes_equal_scalar_f32() {
    lanes_equal_scalar::<InvertedPendulum>();
}

#[test]
fn inverted_double_pendulum_lanes_equal_scalar_f32() {
    lanes_equal_scalar::<InvertedDoublePendulum>();
}

#[test]
fn reacher_lanes_equal_scalar_f32() {
    lanes_equal_scalar::<Reacher>();
}

/// Every registered task: the reward is the sum of its terms, episodes end
/// at the time limit at the latest, returns are sums of rewards.
#[test]
fn rewards_terms_and_limits_of_every_task() {
    for &name in horde_env::task_names() {
        let n = 20;
        let mut env = make(name, &EnvConfig::new(n)).unwrap();
        env.reset(Key::from_seed(1));
        let nt = env.reward_terms().len();
        let limit = env.max_episode_steps();
        let mut act = vec![0.0f32; n * env.act_dim()];
        let mut ret = vec![0.0f64; n];
        let mut len = vec![0u32; n];
        for step in 0..(limit as u64 + 10).min(1100) {
            actions(&*env, step, &mut act);
            let v = env.step(&act);
            assert_eq!(v.reward_terms.len(), n * nt);
            for i in 0..n {
                if nt > 0 {
                    let sum: f32 = v.reward_terms[i * nt..(i + 1) * nt].iter().sum();
                    let tol = 1e-5 * v.reward[i].abs().max(1.0);
                    assert!(
                        (sum - v.reward[i]).abs() <= tol,
                        "{name}: {sum} vs {}",
                        v.reward[i]
                    );
                }
                ret[i] += v.reward[i] as f64;
                len[i] += 1;
                assert!(len[i] <= limit, "{name}");
                if v.terminated[i] || v.truncated[i] {
                    assert_eq!(v.episode_length[i], len[i], "{name}");
                    let tol = 1e-4 * ret[i].abs().max(1.0);
                    assert!((v.episode_return[i] as f64 - ret[i]).abs() <= tol, "{name}");
                    assert_eq!(v.truncated[i], len[i] == limit && !v.terminated[i]);
                    ret[i] = 0.0;
                    len[i] = 0;
                }
            }
        }
    }
}

#[test]
fn parameters_change_the_task() {
    let mut p = TaskParams::new();
    horde_env::task::parse_param("healthy_reward=3", &mut p).unwrap();
    let cfg = EnvConfig::new(4);
    let mut env = make_with_params("inverted_double_pendulum", &p, &cfg).unwrap();
    assert_eq!(env.task_params()["healthy_reward"], serde_json::json!(3.0));
    assert_eq!(
        env.task_params()["reset_noise_scale"],
        serde_json::json!(0.1)
    );
    let v = env.step(&[0.0; 4]);
    for i in 0..4 {
        let survive = v.reward_terms[i * 3];
        assert!(survive == 3.0 || survive == 0.0, "{survive}");
    }
    horde_env::task::parse_param("reward_control_weight=0", &mut p).unwrap();
    let e = make_with_params("reacher", &p, &cfg)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("healthy_reward"), "{e}");
    let mut p = TaskParams::new();
    horde_env::task::parse_param("reward_control_weight=0", &mut p).unwrap();
    let mut env = make_with_params("reacher", &p, &cfg).unwrap();
    let v = env.step(&[1.0; 8]);
    assert!(v.reward_terms.iter().skip(1).step_by(2).all(|&c| c == 0.0));
    let defaults = horde_env::task_params("reacher", &TaskParams::new()).unwrap();
    assert_eq!(defaults["reward_control_weight"], serde_json::json!(1.0));
}

/// A task whose reward is forward progress `(x_after - x_before) / dt`
/// (the state before the step kept by `keep`), on the cartpole model.
#[derive(Clone, Copy, Default)]
struct Progress;

impl Task for Progress {
    const NAME: &'static str = "progress";
    const MJCF: &'static str = include_str!("../../../assets/models/cartpole.xml");
    const MJCF_FILE: &'static str = "assets/models/cartpole.xml";
    const ACT_DIM: usize = 1;
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: u32 = 30;
    const REWARD_TERMS: &'static [&'static str] = &["reward_forward"];
    const PRE_DIM: usize = 1;

    fn obs_dim(&self) -> usize {
        1
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        no_params(Self::NAME, params)
    }
    fn check_model(&self, _m: &Model) -> Result<(), String> {
        Ok(())
    }
    fn reset(&self, _m: &Model, _key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        qpos.fill(0.0);
        qvel.fill(0.0);
    }
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        ctrl[0] = action[0];
    }
    fn keep<R: Real>(&self, b: &Block<R>, pre: &mut [R]) {
        pre[0] = b.qpos[0];
    }
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        obs[0] = b.qpos[0];
    }
    fn terminated<R: Real>(&self, _pre: &[R], _b: &Block<R>, _obs: &[R]) -> R {
        R::splat(0.0)
    }
    fn reward<R: Real>(&self, pre: &[R], b: &Block<R>, _: &[R], _: R, terms: &mut [R]) -> R {
        let r = (b.qpos[0] - pre[0]) * R::splat(1.0 / 0.02);
        terms[0] = r;
        r
    }
}

#[test]
fn reward_sees_the_state_before_the_step() {
    let n = 3;
    let mut env = VecEnv::<Progress, f64>::new(n).unwrap();
    let mut before = [0.0f32; 3];
    for t in 0..20 {
        let act = [1.0f32, -1.0, 0.5];
        let v = env.step(&act);
        for (i, before) in before.iter_mut().enumerate() {
            let after = v.obs[i];
            let want = (after - *before) / 0.02;
            assert!(
                (v.reward[i] - want).abs() < 1e-3 * want.abs().max(1.0),
                "{t}"
            );
            assert_eq!(v.reward[i], v.reward_terms[i]);
            *before = after;
        }
    }
    assert!(before[0] > 0.0 && before[1] < 0.0);
}
