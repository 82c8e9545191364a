//! Ant-v5 (Gymnasium 1.2.2, `ant_v5.py`): a four-legged walker (a free
//! joint at the torso, two hinges per leg) on a floor plane, model
//! `assets/models/ant.xml` (Gymnasium's, MIT:
//! `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `forward_reward_weight` (default 1), `ctrl_cost_weight`
//!   (0.5), `contact_cost_weight` (5e-4), `healthy_reward` (1),
//!   `terminate_when_unhealthy` (true), `healthy_z_range` ((0.2, 1)),
//!   `contact_force_range` ((-1, 1)), `reset_noise_scale` (0.1),
//!   `exclude_current_positions_from_observation` (true),
//!   `include_cfrc_ext_in_observation` (true); `main_body` is the torso
//!   (body 1);
//! - reset: `qpos = qpos0 + U(-s, s)` per coordinate (the quaternion too:
//!   MuJoCo normalises it), `qvel = s N(0, 1)`;
//! - action (8): in `ctrlrange` `[-1, 1]` (motors, gear 150), clipped to it;
//! - 5 physics steps (dt 0.01, RK4) per control step (`dt` 0.05);
//! - obs (105; 107 with the x, y position; 27 or 29 without contact
//!   forces): `qpos[2..]` (or `qpos`), `qvel`, then `clip(cfrc_ext,
//!   contact_force_range)` of bodies 1.. (6 each, torque then force);
//!   `cfrc_ext` is MuJoCo's `mj_rnePostConstraint`'s after the control
//!   step, zero after a reset (as Gymnasium's, whose `set_state` does not
//!   compute it);
//! - healthy: the height `qpos[2]` in the closed interval
//!   `healthy_z_range` (and the state finite);
//! - reward: `reward_forward = forward_reward_weight x_velocity` with
//!   `x_velocity = (xpos[torso].x after - before) / dt` (the body's `xpos`
//!   as `mj_step` leaves it: under RK4 its last stage's, as Gymnasium reads
//!   it), `reward_ctrl = -ctrl_cost_weight |action|^2`, `reward_contact =
//!   -contact_cost_weight |clip(cfrc_ext, contact_force_range)|^2`,
//!   `reward_survive = healthy_reward` where healthy (else 0), summed;
//! - terminated: not healthy (when `terminate_when_unhealthy`); truncated:
//!   at 1000 control steps.

use super::locomotion::{ctrl_cost, interval, one_where};
use crate::task::{check_finite, check_nonnegative, clip, params_from_serde, params_to_serde};
use crate::task::{Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The Ant-v5 task: its parameters are Gymnasium's keyword arguments
/// (`xml_file`, `frame_skip` and `main_body` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ant {
    /// Weight of the forward velocity in the reward (default 1).
    pub forward_reward_weight: f64,
    /// Weight of the squared action in the cost (default 0.5).
    pub ctrl_cost_weight: f64,
    /// Weight of the squared clipped contact forces in the cost (default
    /// 5e-4).
    pub contact_cost_weight: f64,
    /// Reward per step while healthy (default 1).
    pub healthy_reward: f64,
    /// End the episode when unhealthy (default true).
    pub terminate_when_unhealthy: bool,
    /// Closed interval for the torso's height `qpos[2]` (default (0.2, 1)).
    #[serde(with = "interval")]
    pub healthy_z_range: [f64; 2],
    /// Interval the contact forces are clipped to (default (-1, 1)).
    #[serde(with = "interval")]
    pub contact_force_range: [f64; 2],
    /// Scale of the reset noise: half-width of the uniform `qpos` noise,
    /// standard deviation of the normal `qvel` noise (default 0.1).
    pub reset_noise_scale: f64,
    /// Leave the torso's x, y position out of the observation (default
    /// true).
    pub exclude_current_positions_from_observation: bool,
    /// Put the clipped contact forces `cfrc_ext` of bodies 1.. in the
    /// observation (default true).
    pub include_cfrc_ext_in_observation: bool,
}

impl Default for Ant {
    fn default() -> Self {
        Ant {
            forward_reward_weight: 1.0,
            ctrl_cost_weight: 0.5,
            contact_cost_weight: 5e-4,
            healthy_reward: 1.0,
            terminate_when_unhealthy: true,
            healthy_z_range: [0.2, 1.0],
            contact_force_range: [-1.0, 1.0],
            reset_noise_scale: 0.1,
            exclude_current_positions_from_observation: true,
            include_cfrc_ext_in_observation: true,
        }
    }
}

/// The action space (the motors' `ctrlrange`).
pub const ACTION_BOUND: f64 = 1.0;
/// The model's timestep.
pub const TIMESTEP: f64 = 0.01;
/// Gymnasium's `main_body`: the torso.
pub const MAIN_BODY: usize = 1;
/// Bodies of the model, the world included.
const NBODY: usize = 14;

impl Ant {
    /// Gymnasium's `is_healthy`, per lane: `lo <= qpos[2] <= hi` (false
    /// for NaN; a non-finite state is flagged as diverged by the env).
    #[inline(always)]
    pub fn healthy<R: Real>(&self, b: &Block<R>) -> R::Mask {
        let z = b.qpos[2];
        let [lo, hi] = self.healthy_z_range;
        R::splat(lo).le_mask(z) & z.le_mask(R::splat(hi))
    }

    /// `contact_cost_weight * sum(clip(cfrc_ext, contact_force_range)^2)`.
    #[inline(always)]
    fn contact_cost<R: Real>(&self, b: &Block<R>) -> R {
        let [lo, hi] = self.contact_force_range;
        let mut s = R::splat(0.0);
        for f in &b.cfrc_ext[1..] {
            for &x in f {
                let c = clip(x, lo, hi);
                s += c * c;
            }
        }
        s * R::splat(self.contact_cost_weight)
    }
}

impl Task for Ant {
    const NAME: &'static str = "ant";
    const MJCF: &'static str = include_str!("../../../../assets/models/ant.xml");
    const MJCF_FILE: &'static str = "assets/models/ant.xml";
    const ACT_DIM: usize = 8;
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: u32 = 1000;
    const REWARD_TERMS: &'static [&'static str] = &[
        "reward_forward",
        "reward_ctrl",
        "reward_contact",
        "reward_survive",
    ];
    /// The torso's x (`xpos`) at the end of the previous step.
    const PRE_DIM: usize = 1;
    /// `xpos` after a reset is that of `mj_forward`.
    const FORWARD_AT_RESET: bool = true;
    const NEEDS_CFRC_EXT: bool = true;
    /// Gymnasium's `reward_threshold`.
    const SOLVE_RETURN: Option<f64> = Some(6000.0);

    fn obs_dim(&self) -> usize {
        let state = 29 - 2 * self.exclude_current_positions_from_observation as usize;
        state + 6 * (NBODY - 1) * self.include_cfrc_ext_in_observation as usize
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        params_from_serde(Self::NAME, params, |t: &Self| {
            check_finite("forward_reward_weight", t.forward_reward_weight)?;
            check_finite("ctrl_cost_weight", t.ctrl_cost_weight)?;
            check_finite("contact_cost_weight", t.contact_cost_weight)?;
            check_finite("healthy_reward", t.healthy_reward)?;
            super::locomotion::check_interval("healthy_z_range", t.healthy_z_range)?;
            super::locomotion::check_interval("contact_force_range", t.contact_force_range)?;
            check_nonnegative("reset_noise_scale", t.reset_noise_scale)
        })
    }

    fn params(&self) -> TaskParams {
        params_to_serde(self)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        super::check_sizes(Self::NAME, m, 15, 14, 8)?;
        super::locomotion::check_timestep(Self::NAME, m, TIMESTEP)?;
        super::check_body(m, MAIN_BODY, "torso")?;
        if m.nbody != NBODY {
            return Err(format!(
                "{} needs {NBODY} bodies, the model has {}",
                Self::NAME,
                m.nbody
            ));
        }
        (0..8).try_for_each(|j| super::check_ctrlrange(m, j, -ACTION_BOUND, ACTION_BOUND))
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
        pre[0] = b.xpos[MAIN_BODY][0];
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let skip = 2 * self.exclude_current_positions_from_observation as usize;
        let nq = b.qpos.len() - skip;
        obs[..nq].copy_from_slice(&b.qpos[skip..]);
        obs[nq..nq + b.qvel.len()].copy_from_slice(&b.qvel);
        if self.include_cfrc_ext_in_observation {
            let [lo, hi] = self.contact_force_range;
            let o = &mut obs[nq + b.qvel.len()..];
            for (i, f) in b.cfrc_ext[1..].iter().enumerate() {
                for (e, &x) in f.iter().enumerate() {
                    o[6 * i + e] = clip(x, lo, hi);
                }
            }
        }
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], b: &Block<R>, _obs: &[R]) -> R {
        if self.terminate_when_unhealthy {
            one_where::<R>(!self.healthy(b))
        } else {
            R::splat(0.0)
        }
    }

    #[inline(always)]
    fn reward<R: Real>(&self, pre: &[R], b: &Block<R>, action: &[R], _: R, terms: &mut [R]) -> R {
        let dt = TIMESTEP * Self::FRAME_SKIP as f64;
        let x_velocity = (b.xpos[MAIN_BODY][0] - pre[0]) / R::splat(dt);
        let forward = R::splat(self.forward_reward_weight) * x_velocity;
        let ctrl = ctrl_cost(action, ACTION_BOUND, self.ctrl_cost_weight);
        let contact = self.contact_cost(b);
        let survive = R::splat(self.healthy_reward) * one_where::<R>(self.healthy(b));
        terms[0] = forward;
        terms[1] = -ctrl;
        terms[2] = -contact;
        terms[3] = survive;
        forward + survive - (ctrl + contact)
    }
}
