//! Cartpole: a cart on a frictionless rail (slide joint, `qpos[0]`) carrying
//! a pole on a hinge (`qpos[1]`, 0 = upright), model `assets/models/cartpole.xml`.
//!
//! - reset: `qpos` and `qvel` uniform in `[-0.05, 0.05]` per coordinate;
//! - action (1): clipped to `[-1, 1]` into `ctrl[0]` (motor, gear 10);
//! - 2 physics steps (dt 0.01) per control step;
//! - obs (5): `(qpos[0], qvel[0], cos qpos[1], sin qpos[1], qvel[1])`;
//! - reward: +1 per control step, the terminating step included;
//! - terminated: `|qpos[1]| > 0.2095` or `|qpos[0]| > 2.4`;
//! - truncated: at 500 control steps (unless terminated on that step).

use crate::task::{no_params, Task, TaskParams};
use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// The cartpole task (see the module docs); it has no parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cartpole;

/// Half-width of the uniform reset distribution of every qpos/qvel coordinate.
pub const RESET_BOUND: f64 = 0.05;
/// Termination threshold on `|qpos[1]|` (hinge angle, radians).
pub const ANGLE_LIMIT: f64 = 0.2095;
/// Termination threshold on `|qpos[0]|` (cart position, metres).
pub const CART_LIMIT: f64 = 2.4;

// region: cartpole
impl Task for Cartpole {
    const NAME: &'static str = "cartpole";
    const MJCF: &'static str = include_str!("../../../../assets/models/cartpole.xml");
    const MJCF_FILE: &'static str = "assets/models/cartpole.xml";
    const ACT_DIM: usize = 1;
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: u32 = 500;
    /// The course's bar: a mean return of 350 of the 500 possible.
    const SOLVE_RETURN: Option<f64> = Some(350.0);

    fn obs_dim(&self) -> usize {
        5
    }

    fn from_params(params: &TaskParams) -> Result<Self, String> {
        no_params(Self::NAME, params)
    }

    fn check_model(&self, m: &Model) -> Result<(), String> {
        if m.nq != 2 || m.nv != 2 || m.nu != 1 {
            return Err(format!(
                "cartpole needs nq = 2, nv = 2, nu = 1; the model has nq = {}, nv = {}, nu = {}",
                m.nq, m.nv, m.nu
            ));
        }
        Ok(())
    }

    /// `kq, kv = split(key)`, then `qpos` and `qvel` f32-uniform in
    /// `[-0.05, 0.05)` from `kq` and `kv`: bit for bit the reset state JAX
    /// draws for the same key (`jax.random.uniform(kq, (nq,), float32, ...)`).
    fn reset(&self, _m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]) {
        let (kq, kv) = key.split();
        let b = RESET_BOUND as f32;
        for (j, q) in qpos.iter_mut().enumerate() {
            *q = kq.uniform_f32(j as u64, -b, b) as f64;
        }
        for (j, v) in qvel.iter_mut().enumerate() {
            *v = kv.uniform_f32(j as u64, -b, b) as f64;
        }
    }

    #[inline(always)]
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]) {
        ctrl[0] = action[0].max(R::splat(-1.0)).min(R::splat(1.0));
    }

    #[inline(always)]
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]) {
        let (s, c) = b.qpos[1].sin_cos();
        obs[0] = b.qpos[0];
        obs[1] = b.qvel[0];
        obs[2] = c;
        obs[3] = s;
        obs[4] = b.qvel[1];
    }

    #[inline(always)]
    fn terminated<R: Real>(&self, _pre: &[R], b: &Block<R>, _obs: &[R]) -> R {
        let (one, zero) = (R::splat(1.0), R::splat(0.0));
        let pole = b.qpos[1].abs().select_gt(R::splat(ANGLE_LIMIT), one, zero);
        let cart = b.qpos[0].abs().select_gt(R::splat(CART_LIMIT), one, zero);
        pole.max(cart)
    }

    #[inline(always)]
    fn reward<R: Real>(&self, _: &[R], _: &Block<R>, _: &[R], _: R, _: &mut [R]) -> R {
        R::splat(1.0)
    }
}
// endregion
