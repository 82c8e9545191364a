//! The registered tasks. Adding a task: a file here with a struct
//! implementing [`crate::Task`], and one line in the `registry!` call below.
//!
//! The Gymnasium MuJoCo v5 tasks ([`inverted_pendulum`],
//! [`inverted_double_pendulum`], [`reacher`], [`half_cheetah`], [`hopper`],
//! [`walker2d`], [`ant`]) follow Gymnasium 1.2.2's
//! definitions; their models come from Gymnasium (MIT, see
//! `assets/models/LICENSE-gymnasium.txt`).

pub mod ant;
pub mod cartpole;
pub mod half_cheetah;
pub mod hopper;
pub mod inverted_double_pendulum;
pub mod inverted_pendulum;
mod locomotion;
pub mod reacher;
pub mod walker2d;

use crate::task::clip;
use crate::{BatchEnv, EnvConfig, EnvError, Precision, Task, TaskParams, VecEnv};
use horde_physics::{F32x16, F64x8, Model, Real};
use horde_rng::Key;

macro_rules! registry {
    ($($task:ty),* $(,)?) => {
        /// Names of the registered tasks, in registry order.
        pub(crate) const NAMES: &[&str] = &[$(<$task as Task>::NAME),*];

        /// Builds the registered task named `name` with `params`.
        pub(crate) fn make(
            name: &str,
            params: &TaskParams,
            cfg: &EnvConfig,
        ) -> Result<Box<dyn BatchEnv>, EnvError> {
            $(
                if name == <$task as Task>::NAME {
                    let task = <$task>::from_params(params).map_err(EnvError::BadParams)?;
                    return Ok(match cfg.precision {
                        Precision::F32 => {
                            Box::new(VecEnv::<$task, F32x16>::with_task(task, cfg.num_envs)?.with_first_env(cfg.first_env))
                        }
                        Precision::F64 => {
                            Box::new(VecEnv::<$task, F64x8>::with_task(task, cfg.num_envs)?.with_first_env(cfg.first_env))
                        }
                    });
                }
            )*
            Err(EnvError::UnknownTask(name.to_string()))
        }

        /// The parameters of the registered task `name` with `params` set.
        pub(crate) fn params(name: &str, params: &TaskParams) -> Result<TaskParams, EnvError> {
            $(
                if name == <$task as Task>::NAME {
                    return <$task>::from_params(params)
                        .map(|t| t.params())
                        .map_err(EnvError::BadParams);
                }
            )*
            Err(EnvError::UnknownTask(name.to_string()))
        }
    };
}

// region: registry
registry!(
    cartpole::Cartpole,
    inverted_pendulum::InvertedPendulum,
    inverted_double_pendulum::InvertedDoublePendulum,
    reacher::Reacher,
    half_cheetah::HalfCheetah,
    hopper::Hopper,
    walker2d::Walker2d,
    ant::Ant,
);
// endregion

/// Checks the model's `nq`, `nv`, `nu` against what task `task` assumes.
pub(crate) fn check_sizes(
    task: &str,
    m: &Model,
    nq: usize,
    nv: usize,
    nu: usize,
) -> Result<(), String> {
    if (m.nq, m.nv, m.nu) != (nq, nv, nu) {
        return Err(format!(
            "{task} needs nq = {nq}, nv = {nv}, nu = {nu}; the model has nq = {}, nv = {}, nu = {}",
            m.nq, m.nv, m.nu
        ));
    }
    Ok(())
}

/// Checks that body `id` is named `name`.
pub(crate) fn check_body(m: &Model, id: usize, name: &str) -> Result<(), String> {
    match m.body_name.get(id) {
        Some(n) if n == name => Ok(()),
        other => Err(format!(
            "body {id} should be {name:?}, the model has {:?}",
            other.map(String::as_str).unwrap_or("none")
        )),
    }
}

/// Checks that actuator `j` is limited to `[lo, hi]` (the task's action space).
pub(crate) fn check_ctrlrange(m: &Model, j: usize, lo: f64, hi: f64) -> Result<(), String> {
    if !m.actuator_ctrllimited[j] || m.actuator_ctrlrange[j] != [lo, hi] {
        return Err(format!(
            "actuator {j} should be limited to [{lo}, {hi}], the model has ctrllimited = {}, ctrlrange = {:?}",
            m.actuator_ctrllimited[j], m.actuator_ctrlrange[j]
        ));
    }
    Ok(())
}

/// Gymnasium's `init_qpos + uniform(low=-s, high=s)`: `qpos[j] = qpos0[j] +
/// U(-s, s)` from `key` with counter `j` (f64 uniforms).
pub(crate) fn qpos0_plus_uniform(m: &Model, key: Key, s: f64, qpos: &mut [f64]) {
    for (j, q) in qpos.iter_mut().enumerate() {
        *q = m.qpos0[j] + key.uniform_range(j as u64, -s, s);
    }
}

/// `out[j] = U(-s, s)` from `key` with counter `j` (f64 uniforms).
pub(crate) fn uniform_noise(key: Key, s: f64, out: &mut [f64]) {
    for (j, v) in out.iter_mut().enumerate() {
        *v = key.uniform_range(j as u64, -s, s);
    }
}

/// `out[j] = s N(0, 1)` from `key` with counter `j` (f64 normals):
/// Gymnasium's `scale * standard_normal(n)`.
pub(crate) fn normal_noise(key: Key, s: f64, out: &mut [f64]) {
    for (j, v) in out.iter_mut().enumerate() {
        *v = key.normal(j as u64) * s;
    }
}

/// `ctrl[j] = clip(action[j], -bound, bound)` for every actuator:
/// Gymnasium's `ClipAction` on a symmetric `ctrlrange`.
#[inline(always)]
pub(crate) fn clip_actions<R: Real>(action: &[R], ctrl: &mut [R], bound: f64) {
    for (c, &a) in ctrl.iter_mut().zip(action) {
        *c = clip(a, -bound, bound);
    }
}
