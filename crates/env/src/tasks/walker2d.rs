//! Walker2d-v5 (Gymnasium 1.2.2, `walker2d_v5.py`): a planar two-legged
//! walker (root slides `qpos[0]` x, `qpos[1]` z, hinge `qpos[2]`, three
//! hinges per leg) on a floor plane, model `assets/models/walker2d_v5.xml`
//! (Gymnasium's, MIT: `assets/models/LICENSE-gymnasium.txt`).
//!
//! - parameters: `forward_reward_weight` (default 1), `ctrl_cost_weight`
//!   (1e-3), `healthy_reward` (1), `terminate_when_unhealthy` (true),
//!   `healthy_z_range` ((0.8, 2)), `healthy_angle_range` ((-1, 1)),
//!   `reset_noise_scale` (5e-3), `exclude_current_positions_from_observation`
//!   (true);
//! - reset: `qpos = qpos0 + U(-s, s)`, `qvel = U(-s, s)` per coordinate;
//! - action (6): in `ctrlrange` `[-1, 1]` (motors, gear 100), clipped to it;
//! - 4 physics steps (dt 0.002, RK4) per control step (`dt` 0.008);
//! - obs (17, or 18 with the x position): `qpos[1..]` (or `qpos`),
//!   `clip(qvel, -10, 10)`;
//! - healthy: the height `qpos[1]` inside `healthy_z_range` and the angle
//!   `qpos[2]` inside `healthy_angle_range` (open intervals);
//! - reward: `reward_forward = forward_reward_weight x_velocity`,
//!   `reward_ctrl = -ctrl_cost_weight |action|^2`, `reward_survive =
//!   healthy_reward` where healthy (else 0), summed;
//! - terminated: not healthy (when `terminate_when_unhealthy`); truncated:
//!   at 1000 control steps.

use super::locomotion::{inside, interval};
use crate::task::{check_finite, check_nonnegative};
use horde_physics::{Block, Real};

/// The Walker2d-v5 task: its parameters are Gymnasium's keyword arguments
/// (`xml_file` and `frame_skip` are fixed).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Walker2d {
    /// Weight of the forward velocity in the reward (default 1).
    pub forward_reward_weight: f64,
    /// Weight of the squared action in the cost (default 1e-3).
    pub ctrl_cost_weight: f64,
    /// Reward per step while healthy (default 1).
    pub healthy_reward: f64,
    /// End the episode when unhealthy (default true).
    pub terminate_when_unhealthy: bool,
    /// Open interval for the height `qpos[1]` (default (0.8, 2)).
    #[serde(with = "interval")]
    pub healthy_z_range: [f64; 2],
    /// Open interval for the angle `qpos[2]` (default (-1, 1)).
    #[serde(with = "interval")]
    pub healthy_angle_range: [f64; 2],
    /// Half-width of the uniform reset noise of `qpos` and `qvel` (default
    /// 5e-3).
    pub reset_noise_scale: f64,
    /// Leave the root's x position out of the observation (default true).
    pub exclude_current_positions_from_observation: bool,
}

impl Default for Walker2d {
    fn default() -> Self {
        Walker2d {
            forward_reward_weight: 1.0,
            ctrl_cost_weight: 1e-3,
            healthy_reward: 1.0,
            terminate_when_unhealthy: true,
            healthy_z_range: [0.8, 2.0],
            healthy_angle_range: [-1.0, 1.0],
            reset_noise_scale: 5e-3,
            exclude_current_positions_from_observation: true,
        }
    }
}

/// The action space (the motors' `ctrlrange`).
pub const ACTION_BOUND: f64 = 1.0;
/// The model's timestep.
pub const TIMESTEP: f64 = 0.002;

impl Walker2d {
    /// Gymnasium's `is_healthy`, per lane.
    #[inline(always)]
    pub fn healthy<R: Real>(&self, b: &Block<R>) -> R::Mask {
        inside(b.qpos[1], self.healthy_z_range) & inside(b.qpos[2], self.healthy_angle_range)
    }

    /// The checks of `from_params`: finite weights, `low < high`
    /// intervals, a non-negative noise scale.
    fn check_params(&self) -> Result<(), String> {
        check_finite("forward_reward_weight", self.forward_reward_weight)?;
        check_finite("ctrl_cost_weight", self.ctrl_cost_weight)?;
        check_finite("healthy_reward", self.healthy_reward)?;
        super::locomotion::check_interval("healthy_z_range", self.healthy_z_range)?;
        super::locomotion::check_interval("healthy_angle_range", self.healthy_angle_range)?;
        check_nonnegative("reset_noise_scale", self.reset_noise_scale)
    }
}

super::locomotion::planar_walker_task!(
    Walker2d,
    name: "walker2d",
    file: "assets/models/walker2d_v5.xml",
    nq: 9,
    nu: 6,
    solve: None
);
