//! InvertedPendulum-v5 (Gymnasium 1.2.2, `inverted_pendulum_v5.py`): a cart
//! on a rail (slide joint, `qpos[0]`) carrying a pole on a hinge
//! (`qpos[1]`, 0 = upright), model `assets/models/inverted_pendulum.xml`
//! (Gymnasium's, MIT: `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `reset_noise_scale` (default 0.01);
//! - reset: `qpos = qpos0 + U(-s, s)`, `qvel = U(-s, s)` per coordinate,
//!   `s = reset_noise_scale`;
//! - action (1): the force in `ctrlrange` `[-3, 3]` (motor, gear 100),
//!   clipped to it (Gymnasium's `ClipAction`);
//! - 2 physics steps (dt 0.02, RK4) per control step;
//! - obs (4): `(qpos[0], qpos[1], qvel[0], qvel[1])`;
//! - terminated: an observation entry is not finite, or `|qpos[1]| > 0.2`;
//! - reward: `reward_survive = 1` where not terminated, else 0;
//! - truncated: at 1000 control steps.

use crate::task::{check_nonnegative, not_finite, params_from_serde, params_to_serde};
use crate::task::{Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The InvertedPendulum-v5 task: its parameters are Gymnasium's keyword
/// arguments (`xml_file` and `frame_skip` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InvertedPendulum {
    /// Half-width of the uniform reset noise on every `qpos`/`qvel`
    /// coordinate (default 0.01).
    pub reset_noise_scale: f64,
}

impl Default for InvertedPendulum {
    fn default() -> Self {
        InvertedPendulum {
            reset_noise_scale: 0.01,
        }
    }
}

/// The action space (the motor's `ctrlrange`).
pub const ACTION_BOUND: f64 = 3.0;
/// Termination threshold on `|qpos[1]|` (hinge angle, radians).
pub const ANGLE_LIMIT: f64 = 0.2;

// region: inverted-pendulum
impl Task for InvertedPendulum {
    const NAME: &'static str = "inverted_pendulum";
    const MJCF: &'static str = include_str!("../../../../assets/models/inverted_pendulum.xml");
    const MJCF_FILE: &'static str = "assets/models/inverted_pendulum.xml";
    const ACT_DIM: usize = 1;
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: u32 = 1000;
    const REWARD_TERMS: &'static [&'static str] = &["reward_survive"];
    /// Gymnasium's `reward_threshold`.
    const SOLVE_RETURN: Option<f64> = Some(950.0);

    fn obs_dim(&self) -> usize {
        4
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        params_from_serde(Self::NAME, params, |t: &Self| {
            check_nonnegative("reset_noise_scale", t.reset_noise_scale)
        })
    }

    fn params(&self) -> TaskParams {
        params_to_serde(self)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        super::check_sizes(Self::NAME, m, 2, 2, 1)?;
        super::check_ctrlrange(m, 0, -ACTION_BOUND, ACTION_BOUND)
    }

    /// `kq, kv = split(key)`; `qpos[j] = qpos0[j] + U(-s, s)` from `kq`,
    /// `qvel[j] = U(-s, s)` from `kv` (f64 uniforms, counter `j`).
    fn reset(&self, m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        let (kq, kv) = key.split();
        super::qpos0_plus_uniform(m, kq, self.reset_noise_scale, qpos);
        super::uniform_noise(kv, self.reset_noise_scale, qvel);
    }

    #[inline(always)]
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        super::clip_actions(action, ctrl, ACTION_BOUND);
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        obs[0] = b.qpos[0];
        obs[1] = b.qpos[1];
        obs[2] = b.qvel[0];
        obs[3] = b.qvel[1];
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], _b: &Block<R>, obs: &[R]) -> R {
        let (one, zero) = (R::splat(1.0), R::splat(0.0));
        let mut t = obs[1].abs().select_gt(R::splat(ANGLE_LIMIT), one, zero);
        for &o in &obs[..self.obs_dim()] {
            t = t.max(not_finite(o));
        }
        t
    }

    #[inline(always)]
    fn reward<R: Real>(&self, _: &[R], _: &Block<R>, _: &[R], term: R, terms: &mut [R]) -> R {
        let survive = R::splat(1.0) - term;
        terms[0] = survive;
        survive
    }
}
// endregion
