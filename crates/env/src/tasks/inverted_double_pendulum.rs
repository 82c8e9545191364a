//! InvertedDoublePendulum-v5 (Gymnasium 1.2.2,
//! `inverted_double_pendulum_v5.py`): a cart on a rail (`qpos[0]`)
//! carrying two poles on hinges (`qpos[1]`, `qpos[2]`), model
//! `assets/models/inverted_double_pendulum.xml` (Gymnasium's, MIT:
//! `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `healthy_reward` (default 10), `reset_noise_scale` (0.1);
//! - reset: `qpos = qpos0 + U(-s, s)`, `qvel = s N(0, 1)` per coordinate;
//! - action (1): in `ctrlrange` `[-1, 1]` (motor, gear 500), clipped to it;
//! - 5 physics steps (dt 0.01, RK4) per control step;
//! - obs (9): `qpos[0]`, `sin qpos[1..3]`, `cos qpos[1..3]`, `clip(qvel,
//!   -10, 10)`, `clip(qfrc_constraint[0], -10, 10)`;
//! - `(x, _, y)`: the position of the site `tip` (`(0, 0, 0.6)` in body
//!   `pole2`) as MuJoCo's `mj_step` leaves `site_xpos` (from the last RK4
//!   stage's kinematics, what Gymnasium reads);
//! - terminated: `y <= 1`;
//! - reward: `reward_survive = healthy_reward` where not terminated (else
//!   0), `distance_penalty = -(0.01 x^2 + (y - 2)^2)`, `velocity_penalty =
//!   -(1e-3 qvel[1]^2 + 5e-3 qvel[2]^2)`, summed;
//! - truncated: at 1000 control steps.

use crate::task::{check_finite, check_nonnegative, clip, params_from_serde, params_to_serde};
use crate::task::{Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The InvertedDoublePendulum-v5 task: its parameters are Gymnasium's
/// keyword arguments (`xml_file` and `frame_skip` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InvertedDoublePendulum {
    /// Reward per step while not terminated (default 10).
    pub healthy_reward: f64,
    /// Scale of the reset noise: half-width of the uniform `qpos` noise,
    /// standard deviation of the normal `qvel` noise (default 0.1).
    pub reset_noise_scale: f64,
}

impl Default for InvertedDoublePendulum {
    fn default() -> Self {
        InvertedDoublePendulum {
            healthy_reward: 10.0,
            reset_noise_scale: 0.1,
        }
    }
}

/// The action space (the motor's `ctrlrange`).
pub const ACTION_BOUND: f64 = 1.0;
/// The body carrying the site `tip`.
pub const TIP_BODY: usize = 3;
/// The site `tip`'s position in its body's frame (`<site name="tip"
/// pos="0 0 .6"/>`: horde's MJCF compiler does not keep sites).
pub const TIP_POS: [f64; 3] = [0.0, 0.0, 0.6];

/// `site_xpos` of the site `tip`: `xpos + xmat pos` of its body (MuJoCo's
/// `mj_local2Global`), its x and z.
#[inline(always)]
pub fn tip_xz<R: Real>(b: &Block<R>) -> (R, R) {
    let (p, m) = (b.xpos[TIP_BODY], b.xmat[TIP_BODY]);
    let v = TIP_POS.map(R::splat);
    let x = p[0] + (m[0] * v[0] + m[1] * v[1] + m[2] * v[2]);
    let z = p[2] + (m[6] * v[0] + m[7] * v[1] + m[8] * v[2]);
    (x, z)
}

// region: inverted-double-pendulum
impl Task for InvertedDoublePendulum {
    const NAME: &'static str = "inverted_double_pendulum";
    const MJCF: &'static str =
        include_str!("../../../../assets/models/inverted_double_pendulum.xml");
    const MJCF_FILE: &'static str = "assets/models/inverted_double_pendulum.xml";
    const ACT_DIM: usize = 1;
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: u32 = 1000;
    const REWARD_TERMS: &'static [&'static str] =
        &["reward_survive", "distance_penalty", "velocity_penalty"];
    /// The observation reads `qfrc_constraint`: computed at reset as
    /// Gymnasium's `set_state` runs `mj_forward`.
    const FORWARD_AT_RESET: bool = true;
    /// Gymnasium's `reward_threshold`.
    const SOLVE_RETURN: Option<f64> = Some(9100.0);

    fn obs_dim(&self) -> usize {
        9
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        params_from_serde(Self::NAME, params, |t: &Self| {
            check_finite("healthy_reward", t.healthy_reward)?;
            check_nonnegative("reset_noise_scale", t.reset_noise_scale)
        })
    }

    fn params(&self) -> TaskParams {
        params_to_serde(self)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        super::check_sizes(Self::NAME, m, 3, 3, 1)?;
        super::check_body(m, TIP_BODY, "pole2")?;
        super::check_ctrlrange(m, 0, -ACTION_BOUND, ACTION_BOUND)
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
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let (s1, c1) = b.qpos[1].sin_cos();
        let (s2, c2) = b.qpos[2].sin_cos();
        obs[0] = b.qpos[0];
        obs[1] = s1;
        obs[2] = s2;
        obs[3] = c1;
        obs[4] = c2;
        for k in 0..3 {
            obs[5 + k] = clip(b.qvel[k], -10.0, 10.0);
        }
        obs[8] = clip(b.qfrc_constraint[0], -10.0, 10.0);
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], b: &Block<R>, _obs: &[R]) -> R {
        let (_, y) = tip_xz(b);
        R::blend(y.le_mask(R::splat(1.0)), R::splat(1.0), R::splat(0.0))
    }

    #[inline(always)]
    fn reward<R: Real>(&self, _: &[R], b: &Block<R>, _: &[R], term: R, terms: &mut [R]) -> R {
        let (x, y) = tip_xz(b);
        let dy = y - R::splat(2.0);
        let dist_penalty = R::splat(0.01) * x * x + dy * dy;
        let (v1, v2) = (b.qvel[1], b.qvel[2]);
        let vel_penalty = R::splat(1e-3) * v1 * v1 + R::splat(5e-3) * v2 * v2;
        let alive_bonus = R::splat(self.healthy_reward) * (R::splat(1.0) - term);
        terms[0] = alive_bonus;
        terms[1] = -dist_penalty;
        terms[2] = -vel_penalty;
        alive_bonus - dist_penalty - vel_penalty
    }
}
// endregion
