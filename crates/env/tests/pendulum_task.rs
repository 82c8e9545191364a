//! A second task, written the way a new task is written, but kept outside
//! the registry: pendulum swing-up on `assets/models/pendulum.xml`. The
//! guide's chapter 6 ("Adding a task", docs/guide/06-adding-a-task.md) shows
//! it by region, so what the guide teaches compiles and runs here.
//!
//! The task differs from cartpole where it matters to a learner: it never
//! terminates (every episode ends by truncation, so every episode end
//! bootstraps), its reward depends on the state and the action, and its reset
//! spans the whole circle.

use horde_env::task::no_params;
use horde_env::{BatchEnv, Key, Task, TaskParams, VecEnv};
use horde_physics::{Block, Model, Real};

// region: pendulum-task
/// Pendulum swing-up: a damped pendulum on a hinge (`qpos[0]`, 0 = hanging
/// down, +-pi = upright) driven by a clamped motor.
///
/// - reset: `qpos[0]` uniform in `[-pi, pi)`, `qvel[0]` uniform in `[-1, 1)`;
/// - action (1): clipped to `[-1, 1]` into `ctrl[0]` (motor, gear 2);
/// - 1 physics step (dt 0.02) per control step: 50 Hz control;
/// - obs (3): `(cos qpos[0], sin qpos[0], qvel[0])`;
/// - reward: `-cos qpos[0] - 0.01 qvel[0]^2 - 0.001 u^2` (the tip's height,
///   less a little for speed and effort): 1 upright at rest, -1 hanging;
/// - terminated: never;
/// - truncated: at 200 control steps.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pendulum;

impl Task for Pendulum {
    const NAME: &'static str = "pendulum";
    const MJCF: &'static str = include_str!("../../../assets/models/pendulum.xml");
    const MJCF_FILE: &'static str = "assets/models/pendulum.xml";
    const ACT_DIM: usize = 1;
    const FRAME_SKIP: usize = 1;
    const MAX_EPISODE_STEPS: u32 = 200;

    fn obs_dim(&self) -> usize {
        3
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        no_params(Self::NAME, params)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        if m.nq != 1 || m.nv != 1 || m.nu != 1 {
            return Err(format!(
                "pendulum needs nq = 1, nv = 1, nu = 1; the model has nq = {}, nv = {}, nu = {}",
                m.nq, m.nv, m.nu
            ));
        }
        Ok(())
    }

    fn reset(&self, _m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        let (kq, kv) = key.split();
        let pi = std::f32::consts::PI;
        qpos[0] = kq.uniform_f32(0, -pi, pi) as f64;
        qvel[0] = kv.uniform_f32(0, -1.0, 1.0) as f64;
    }

    #[inline(always)]
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        ctrl[0] = action[0].max(R::splat(-1.0)).min(R::splat(1.0));
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let (s, c) = b.qpos[0].sin_cos();
        obs[0] = c;
        obs[1] = s;
        obs[2] = b.qvel[0];
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], _b: &Block<R>, _obs: &[R]) -> R {
        R::splat(0.0)
    }

    #[inline(always)]
    fn reward<R: Real>(&self, _: &[R], b: &Block<R>, action: &[R], _: R, _: &mut [R]) -> R {
        let (_, c) = b.qpos[0].sin_cos();
        let w = b.qvel[0];
        let u = action[0].max(R::splat(-1.0)).min(R::splat(1.0));
        -c - R::splat(0.01) * w * w - R::splat(0.001) * u * u
    }
}
// endregion

// region: pendulum-test
#[test]
fn pendulum_episodes_end_by_truncation_only() {
    use horde_physics::F32x16;
    let n = 40; // two full blocks of 16 lanes and a partial one
    let mut env = VecEnv::<Pendulum, F32x16>::new(n).unwrap();
    env.reset(Key::from_seed(7));
    assert_eq!((env.obs_dim(), env.act_dim()), (3, 1));
    let mut actions = vec![0.0f32; n];
    for step in 1..=450u32 {
        horde_env::random::uniform_actions(Key::from_seed(8), step as u64, &mut actions);
        let view = env.step(&actions);
        // No failure condition: nothing ever terminates...
        assert!(view.terminated.iter().all(|&t| !t));
        // ...and every env is cut off by the time limit at 200 and 400 steps.
        let at_limit = step % 200 == 0;
        assert!(view.truncated.iter().all(|&t| t == at_limit), "step {step}");
        for i in 0..n {
            let o = &view.obs[i * 3..i * 3 + 3];
            assert!((o[0] * o[0] + o[1] * o[1] - 1.0).abs() < 1e-5);
            let r = view.reward[i];
            assert!(r.is_finite() && r <= 1.0, "reward {r}");
            if at_limit {
                assert_eq!(view.episode_length[i], 200);
                // final_obs is the real next state (GAE bootstraps from it),
                // obs already the new episode's first observation.
                assert_ne!(&view.final_obs[i * 3..i * 3 + 3], o);
            }
        }
    }
    assert_eq!(env.diverged_count(), 0);
}
// endregion

/// The lanes are independent and bitwise equal to scalar code: 16 envs on
/// one `F32x16` block give the bits of 16 envs stepped one world at a time
/// in plain `f32`.
#[test]
fn pendulum_lanes_equal_scalar_f32() {
    use horde_physics::F32x16;
    let n = 16;
    let mut lanes = VecEnv::<Pendulum, F32x16>::new(n).unwrap();
    let mut scalar = VecEnv::<Pendulum, f32>::new(n).unwrap();
    lanes.reset(Key::from_seed(3));
    scalar.reset(Key::from_seed(3));
    let mut actions = vec![0.0f32; n];
    for step in 0..300u64 {
        horde_env::random::uniform_actions(Key::from_seed(4), step, &mut actions);
        let a = lanes.step(&actions);
        let (obs, rew) = (a.obs.to_vec(), a.reward.to_vec());
        let b = scalar.step(&actions);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&obs), bits(b.obs), "step {step}");
        assert_eq!(bits(&rew), bits(b.reward), "step {step}");
    }
}
