//! HalfCheetah-v5 (Gymnasium 1.2.2, `half_cheetah_v5.py`): a planar
//! two-legged runner (root slides `qpos[0]` x, `qpos[1]` z, hinge
//! `qpos[2]`, six leg hinges) on a floor plane, model
//! `assets/models/half_cheetah.xml` (Gymnasium's, MIT:
//! `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `forward_reward_weight` (default 1), `ctrl_cost_weight`
//!   (0.1), `reset_noise_scale` (0.1),
//!   `exclude_current_positions_from_observation` (true);
//! - reset: `qpos = qpos0 + U(-s, s)`, `qvel = s N(0, 1)` per coordinate;
//! - action (6): in `ctrlrange` `[-1, 1]` (motors), clipped to it;
//! - 5 physics steps (dt 0.01, Euler) per control step (`dt` 0.05);
//! - obs (17, or 18 with the x position): `qpos[1..]` (or `qpos`), `qvel`;
//! - reward: `reward_forward = forward_reward_weight x_velocity` with
//!   `x_velocity = (qpos[0] after - qpos[0] before) / dt`, `reward_ctrl =
//!   -ctrl_cost_weight |action|^2`, summed;
//! - terminated: never; truncated: at 1000 control steps.

use super::locomotion::{ctrl_cost, keep_x, observe_state, x_velocity};
use crate::task::{check_finite, check_nonnegative, params_from_serde, params_to_serde};
use crate::task::{Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The HalfCheetah-v5 task: its parameters are Gymnasium's keyword
/// arguments (`xml_file` and `frame_skip` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HalfCheetah {
    /// Weight of the forward velocity in the reward (default 1).
    pub forward_reward_weight: f64,
    /// Weight of the squared action in the cost (default 0.1).
    pub ctrl_cost_weight: f64,
    /// Scale of the reset noise: half-width of the uniform `qpos` noise,
    /// standard deviation of the normal `qvel` noise (default 0.1).
    pub reset_noise_scale: f64,
    /// Leave the root's x position out of the observation (default true).
    pub exclude_current_positions_from_observation: bool,
}

impl Default for HalfCheetah {
    fn default() -> Self {
        HalfCheetah {
            forward_reward_weight: 1.0,
            ctrl_cost_weight: 0.1,
            reset_noise_scale: 0.1,
            exclude_current_positions_from_observation: true,
        }
    }
}

/// The action space (the motors' `ctrlrange`).
pub const ACTION_BOUND: f64 = 1.0;
/// The model's timestep.
pub const TIMESTEP: f64 = 0.01;

impl Task for HalfCheetah {
    const NAME: &'static str = "half_cheetah";
    const MJCF: &'static str = include_str!("../../../../assets/models/half_cheetah.xml");
    const MJCF_FILE: &'static str = "assets/models/half_cheetah.xml";
    const ACT_DIM: usize = 6;
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: u32 = 1000;
    const REWARD_TERMS: &'static [&'static str] = &["reward_forward", "reward_ctrl"];
    /// The root's x before the step.
    const PRE_DIM: usize = 1;
    /// Gymnasium's `reward_threshold`.
    const SOLVE_RETURN: Option<f64> = Some(4800.0);

    fn obs_dim(&self) -> usize {
        18 - self.exclude_current_positions_from_observation as usize
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        params_from_serde(Self::NAME, params, |t: &Self| {
            check_finite("forward_reward_weight", t.forward_reward_weight)?;
            check_finite("ctrl_cost_weight", t.ctrl_cost_weight)?;
            check_nonnegative("reset_noise_scale", t.reset_noise_scale)
        })
    }

    fn params(&self) -> TaskParams {
        params_to_serde(self)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        super::check_sizes(Self::NAME, m, 9, 9, 6)?;
        super::locomotion::check_timestep(Self::NAME, m, TIMESTEP)?;
        (0..6).try_for_each(|j| super::check_ctrlrange(m, j, -ACTION_BOUND, ACTION_BOUND))
    }

    /// `kq, kv = split(key)`; `qpos[j] = qpos0[j] + U(-s, s)` from `kq`,
    /// `qvel[j] = s N(0, 1)` from `kv` (f64, counter `j`).
    fn reset(&self, m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        let (kq, kv) = key.split();
        let s = self.reset_noise_scale;
        super::qpos0_plus_uniform(m, kq, s, qpos);
        super::normal_noise(kv, s, qvel);
    }

    #[inline(always)]
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        super::clip_actions(action, ctrl, ACTION_BOUND);
    }

    #[inline(always)]
    fn keep<R: Real>(&self, b: &Block<R>, pre: &mut [R]) {
        keep_x(b, pre);
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let skip = self.exclude_current_positions_from_observation as usize;
        observe_state(b, skip, None, obs);
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], _b: &Block<R>, _obs: &[R]) -> R {
        R::splat(0.0)
    }

    #[inline(always)]
    fn reward<R: Real>(&self, pre: &[R], b: &Block<R>, action: &[R], _: R, terms: &mut [R]) -> R {
        let dt = TIMESTEP * Self::FRAME_SKIP as f64;
        let forward = R::splat(self.forward_reward_weight) * x_velocity(pre, b, dt);
        let ctrl = ctrl_cost(action, ACTION_BOUND, self.ctrl_cost_weight);
        terms[0] = forward;
        terms[1] = -ctrl;
        forward - ctrl
    }
}
