//! Reacher-v5 (Gymnasium 1.2.2, `reacher_v5.py`): a two-link arm in the
//! plane (hinges `qpos[0]`, `qpos[1]`) and a target (slides `qpos[2]`,
//! `qpos[3]`), model `assets/models/reacher.xml` (Gymnasium's, MIT:
//! `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `reward_dist_weight` (default 1), `reward_control_weight`
//!   (default 1);
//! - reset: `qpos = qpos0 + U(-0.1, 0.1)` per coordinate, then the target
//!   `qpos[2..4]` uniform in the disc of radius 0.2 (rejection from the
//!   square `U(-0.2, 0.2)^2`); `qvel = U(-0.005, 0.005)` for the arm, 0 for
//!   the target;
//! - action (2): torques in `ctrlrange` `[-1, 1]` (motors, gear 200),
//!   clipped to it (Gymnasium's `ClipAction`);
//! - 2 physics steps (dt 0.01, RK4) per control step;
//! - obs (10): `cos qpos[0..2]`, `sin qpos[0..2]`, `qpos[2..4]`,
//!   `qvel[0..2]`, `(xpos[fingertip] - xpos[target])[0..2]` (body positions
//!   as MuJoCo's `mj_step` leaves them, what Gymnasium reads);
//! - reward: `reward_dist = -|xpos[fingertip] - xpos[target]|
//!   reward_dist_weight`, `reward_ctrl = -|action|^2 reward_control_weight`,
//!   summed;
//! - terminated: never; truncated: at 50 control steps.

use crate::task::{check_finite, clip, params_from_serde, params_to_serde};
use crate::task::{Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The Reacher-v5 task: its parameters are Gymnasium's keyword arguments
/// (`xml_file` and `frame_skip` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Reacher {
    /// Weight of the distance term (default 1).
    pub reward_dist_weight: f64,
    /// Weight of the control term (default 1).
    pub reward_control_weight: f64,
}

impl Default for Reacher {
    fn default() -> Self {
        Reacher {
            reward_dist_weight: 1.0,
            reward_control_weight: 1.0,
        }
    }
}

/// The action space (the motors' `ctrlrange`).
pub const ACTION_BOUND: f64 = 1.0;
/// Body `fingertip`.
pub const FINGERTIP: usize = 3;
/// Body `target`.
pub const TARGET: usize = 4;
/// Half-width of the uniform reset noise of `qpos`.
pub const QPOS_NOISE: f64 = 0.1;
/// The target is uniform in the disc of this radius.
pub const GOAL_RADIUS: f64 = 0.2;
/// Half-width of the uniform reset noise of the arm's `qvel`.
pub const QVEL_NOISE: f64 = 0.005;

// region: reacher
impl Task for Reacher {
    const NAME: &'static str = "reacher";
    const MJCF: &'static str = include_str!("../../../../assets/models/reacher.xml");
    const MJCF_FILE: &'static str = "assets/models/reacher.xml";
    const ACT_DIM: usize = 2;
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: u32 = 50;
    const REWARD_TERMS: &'static [&'static str] = &["reward_dist", "reward_ctrl"];
    /// The observation reads `xpos`: computed at reset as Gymnasium's
    /// `set_state` runs `mj_forward`.
    const FORWARD_AT_RESET: bool = true;
    /// Gymnasium's `reward_threshold`.
    const SOLVE_RETURN: Option<f64> = Some(-3.75);

    fn obs_dim(&self) -> usize {
        10
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        params_from_serde(Self::NAME, params, |t: &Self| {
            check_finite("reward_dist_weight", t.reward_dist_weight)?;
            check_finite("reward_control_weight", t.reward_control_weight)
        })
    }

    fn params(&self) -> TaskParams {
        params_to_serde(self)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        super::check_sizes(Self::NAME, m, 4, 4, 2)?;
        super::check_body(m, FINGERTIP, "fingertip")?;
        super::check_body(m, TARGET, "target")?;
        for j in 0..2 {
            super::check_ctrlrange(m, j, -ACTION_BOUND, ACTION_BOUND)?;
        }
        Ok(())
    }

    /// `kq, kg, kv = split(key, 3)`; `qpos[j] = qpos0[j] + U(-0.1, 0.1)`
    /// from `kq` (counter `j`); the goal: the first pair (counters `2a`,
    /// `2a + 1`, `a = 0, 1, ...`) of `U(-0.2, 0.2)` from `kg` inside the
    /// disc; `qvel[j] = U(-0.005, 0.005)` from `kv` for the arm.
    fn reset(&self, m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        let (kq, kg, kv) = key.split3();
        super::qpos0_plus_uniform(m, kq, QPOS_NOISE, qpos);
        let r = GOAL_RADIUS;
        // Accepts with probability pi / 4 per pair: 2^-100 of resets would
        // need more than 440 pairs; the bound only keeps the loop finite.
        let mut goal = [0.0, 0.0];
        for a in 0..1u64 << 20 {
            let g = [
                kg.uniform_range(2 * a, -r, r),
                kg.uniform_range(2 * a + 1, -r, r),
            ];
            if (g[0] * g[0] + g[1] * g[1]).sqrt() < r {
                goal = g;
                break;
            }
        }
        qpos[2] = goal[0];
        qpos[3] = goal[1];
        super::uniform_noise(kv, QVEL_NOISE, &mut qvel[..2]);
        qvel[2..].fill(0.0);
    }

    #[inline(always)]
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        super::clip_actions(action, ctrl, ACTION_BOUND);
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let (s0, c0) = b.qpos[0].sin_cos();
        let (s1, c1) = b.qpos[1].sin_cos();
        obs[0] = c0;
        obs[1] = c1;
        obs[2] = s0;
        obs[3] = s1;
        obs[4] = b.qpos[2];
        obs[5] = b.qpos[3];
        obs[6] = b.qvel[0];
        obs[7] = b.qvel[1];
        obs[8] = b.xpos[FINGERTIP][0] - b.xpos[TARGET][0];
        obs[9] = b.xpos[FINGERTIP][1] - b.xpos[TARGET][1];
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], _b: &Block<R>, _obs: &[R]) -> R {
        R::splat(0.0)
    }

    #[inline(always)]
    fn reward<R: Real>(&self, _: &[R], b: &Block<R>, action: &[R], _: R, terms: &mut [R]) -> R {
        let (f, t) = (b.xpos[FINGERTIP], b.xpos[TARGET]);
        let d = [f[0] - t[0], f[1] - t[1], f[2] - t[2]];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let reward_dist = -(dist * R::splat(self.reward_dist_weight));
        let a0 = clip(action[0], -ACTION_BOUND, ACTION_BOUND);
        let a1 = clip(action[1], -ACTION_BOUND, ACTION_BOUND);
        let reward_ctrl = -((a0 * a0 + a1 * a1) * R::splat(self.reward_control_weight));
        terms[0] = reward_dist;
        terms[1] = reward_ctrl;
        reward_dist + reward_ctrl
    }
}
// endregion
