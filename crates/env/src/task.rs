//! The task abstraction: an MJCF model plus parameters, reset, action,
//! observation, termination and reward functions.
//!
//! The lane-wise functions are generic over the physics number type `R`
//! ([`horde_physics::Real`]): the same source runs on `f32` SIMD lanes, on
//! `f64` lanes and on plain `f64`. They are `#[inline(always)]` in the tasks so
//! they are compiled under the instruction set chosen by
//! `horde_physics::simd::dispatch`, inside the env's kernel. They see one
//! block of `R::LANES` worlds and must treat lanes independently (no
//! cross-lane operations), which is what makes results independent of the
//! batching.
//!
//! A task value is its parameters: Gymnasium's keyword arguments with
//! Gymnasium's names and defaults (its `Default`), read from `name = value`
//! pairs by [`Task::from_params`] (see [`params_from_serde`]); a task without
//! parameters is a unit struct (see [`no_params`]).
//!
//! Adding a task: write `src/tasks/<name>.rs` with a struct implementing
//! [`Task`], and add one line to the registry macro in `src/tasks/mod.rs`.

use horde_physics::{Block, Model, Real};
use horde_rng::Key;

/// A task's parameters as `name = value` pairs (JSON values: numbers,
/// booleans, strings, arrays), e.g. `{"reset_noise_scale": 0.1}`.
pub type TaskParams = serde_json::Map<String, serde_json::Value>;

// region: task-trait
/// A reinforcement-learning task on an MJCF model. The value carries the
/// task's parameters; `Default` is the task with its default parameters.
pub trait Task: Sized + Clone + Default + Send + Sync + 'static {
    /// Registered name (`horde env rollout --task NAME`).
    const NAME: &'static str;
    /// The MJCF source of the model (shipped in the binary, `include_str!`).
    const MJCF: &'static str;
    /// Where the MJCF source comes from (for error messages), e.g.
    /// `assets/models/cartpole.xml`.
    const MJCF_FILE: &'static str;
    /// Action size per env.
    const ACT_DIM: usize;
    /// Physics steps per control step.
    const FRAME_SKIP: usize;
    /// Episode time limit in control steps (truncation).
    const MAX_EPISODE_STEPS: u32;
    /// Names of the reward terms [`Task::reward`] reports separately (as
    /// Gymnasium's `info`), e.g. `["reward_dist", "reward_ctrl"]`.
    const REWARD_TERMS: &'static [&'static str] = &[];
    /// Lanes of state [`Task::keep`] keeps per env from the end of one
    /// control step (or a reset) for the next step's [`Task::terminated`]
    /// and [`Task::reward`] (e.g. the position before the step for a
    /// forward-progress reward).
    const PRE_DIM: usize = 0;
    /// Whether the env runs `horde_physics::forward` after the physics
    /// steps (and after resets), so that the derived quantities (`xpos`,
    /// `cvel`, `qfrc_constraint`, ...) that `observe`, `terminated` and
    /// `reward` read describe the current `qpos`/`qvel`. Without it they are
    /// what MuJoCo's `mj_step` leaves, which is what Gymnasium reads: those
    /// of the last step's forward pass (with RK4, its last stage).
    const NEEDS_FORWARD: bool = false;
    /// Whether the env runs `horde_physics::forward` after resets (and
    /// `set_state`) before observing, as Gymnasium's `set_state` runs
    /// `mj_forward`. Needed by every task whose observation reads derived
    /// quantities.
    const FORWARD_AT_RESET: bool = Self::NEEDS_FORWARD;
    /// Whether the env runs `horde_physics::rne_post_constraint` after the
    /// physics steps, so that `cfrc_ext` holds the contact forces per body
    /// (Gymnasium runs `mj_rnePostConstraint` after every `mj_step`). A
    /// reset world has zero `cfrc_ext`, as after `mj_resetData` (Gymnasium's
    /// `set_state` runs `mj_forward`, which does not compute it).
    const NEEDS_CFRC_EXT: bool = false;
    /// The episode return at which the task counts as solved (shown by the
    /// replay page and the tradeoff table), if the task has one.
    const SOLVE_RETURN: Option<f64> = None;

    /// Observation size per env (it may depend on the parameters, e.g.
    /// Gymnasium's `exclude_current_positions_from_observation`).
    fn obs_dim(&self) -> usize;

    /// The task with the parameters `params` (the others at their
    /// defaults); an unknown name or a bad value is an error naming it.
    fn from_params(params: &TaskParams) -> Result<Self, String>;

    /// The task's parameters, every one of them (for reports).
    fn params(&self) -> TaskParams {
        TaskParams::new()
    }

    /// Checks that the compiled model has the sizes the task assumes
    /// (`nq`, `nv`, `nu`, ...); the message says what does not fit.
    fn check_model(&self, m: &Model) -> Result<(), String>;

    /// The initial state of a new episode drawn from `key` (one key per env
    /// and episode, see [`crate::episode`]): writes `qpos` (`nq`) and `qvel`
    /// (`nv`), in `f64` (rounded to the physics precision by the env).
    /// `ctrl` and `qacc_warmstart` start at 0.
    fn reset(&self, m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]);

    /// Writes `ctrl` (`nu` lanes) from the policy's raw `action` (`ACT_DIM`
    /// lanes); this is where the task clips actions.
    fn apply_action<R: Real>(&self, action: &[R], ctrl: &mut [R]);

    /// Keeps in `pre` (`PRE_DIM` lanes) what the next control step's
    /// `terminated` and `reward` need of the state it starts from; the env
    /// stores it per env. Called at the end of every control step (after
    /// the physics steps and the passes `NEEDS_FORWARD` / `NEEDS_CFRC_EXT`
    /// ask for) and after every reset or `set_state` (after the forward pass
    /// of `FORWARD_AT_RESET`): derived quantities are what Gymnasium reads
    /// there (after a step, those `mj_step` leaves: with RK4, its last
    /// stage's; after a reset, those of `mj_forward`).
    #[inline(always)]
    fn keep<R: Real>(&self, _b: &Block<R>, _pre: &mut [R]) {}

    /// Writes the observation ([`Task::obs_dim`] lanes) of every world of the block.
    fn observe<R: Real>(&self, b: &Block<R>, obs: &mut [R]);

    /// The failure condition after the control step, per lane: a positive
    /// value (1) where terminated, 0 elsewhere. `pre` is what `keep` kept
    /// at the step's start, `obs` the observation of the block's state.
    fn terminated<R: Real>(&self, pre: &[R], b: &Block<R>, obs: &[R]) -> R;

    /// Reward of the control step that led to the block's current state,
    /// with `action` the raw action of that step, `pre` what `keep` kept
    /// at the step's start and `terminated` the value `terminated` returned. Writes the
    /// reward terms (`REWARD_TERMS.len()` lanes) into `terms`.
    fn reward<R: Real>(
        &self,
        pre: &[R],
        b: &Block<R>,
        action: &[R],
        terminated: R,
        terms: &mut [R],
    ) -> R;
}
// endregion

/// [`Task::from_params`] for a task without parameters: `Ok` for no
/// parameters, an error naming the first one otherwise.
pub fn no_params<T: Default>(task: &str, params: &TaskParams) -> Result<T, String> {
    match params.keys().next() {
        None => Ok(T::default()),
        Some(k) => Err(format!("task {task} takes no parameters, got {k:?}")),
    }
}

/// [`Task::from_params`] for a task whose struct is its parameters with
/// serde defaults (`#[serde(default, deny_unknown_fields)]`): unknown names
/// and values of the wrong type are errors naming them, and `validate`
/// checks the values.
pub fn params_from_serde<T: serde::de::DeserializeOwned>(
    task: &str,
    params: &TaskParams,
    validate: impl FnOnce(&T) -> Result<(), String>,
) -> Result<T, String> {
    let t: T = match serde_json::from_value(serde_json::Value::Object(params.clone())) {
        Ok(t) => t,
        Err(e) => {
            // Name the offending parameter: the first that fails alone.
            for (k, v) in params {
                let one = TaskParams::from_iter([(k.clone(), v.clone())]);
                if let Err(e1) = serde_json::from_value::<T>(serde_json::Value::Object(one)) {
                    return Err(format!("task {task}: parameter {k} = {v}: {e1}"));
                }
            }
            return Err(format!("task {task}: {e}"));
        }
    };
    validate(&t).map_err(|e| format!("task {task}: {e}"))?;
    Ok(t)
}

/// [`Task::params`] for a task whose struct is its parameters.
pub fn params_to_serde<T: serde::Serialize>(t: &T) -> TaskParams {
    match serde_json::to_value(t) {
        Ok(serde_json::Value::Object(m)) => m,
        _ => TaskParams::new(),
    }
}

/// Checks that `value` (the parameter `name`) is finite and `>= 0`.
pub fn check_nonnegative(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(format!("{name} must be a finite number >= 0, got {value}"))
    }
}

/// Checks that `value` (the parameter `name`) is finite.
pub fn check_finite(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(format!("{name} must be a finite number, got {value}"))
    }
}

/// Parses `name=value` (the `--task-param` syntax) into `params`: the value
/// is read as JSON where it parses (`0.1`, `true`, `[0.2, 1.0]`), else as a
/// string. Errors name what is malformed.
pub fn parse_param(s: &str, params: &mut TaskParams) -> Result<(), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("task parameter {s:?}: expected name=value"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("task parameter {s:?}: empty name"));
    }
    let value = value.trim();
    let v = serde_json::from_str(value)
        .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
    params.insert(name.to_string(), v);
    Ok(())
}

/// Lane-wise `lo <= x <= hi` clipping of an action (NaN stays NaN's
/// clipped bound: `max` of NaN gives `lo`, as the env's cartpole).
#[inline(always)]
pub fn clip<R: Real>(x: R, lo: f64, hi: f64) -> R {
    x.max(R::splat(lo)).min(R::splat(hi))
}

/// Lane-wise: 1 where `x` is not finite (NaN or infinite), else 0
/// (`numpy.isfinite`'s complement).
#[inline(always)]
pub fn not_finite<R: Real>(x: R) -> R {
    let zero = R::splat(0.0);
    // x * 0 is 0 for finite x, NaN for NaN and infinities
    R::blend((x * zero).eq_mask(zero), zero, R::splat(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_param_reads_json_or_strings() {
        let mut p = TaskParams::new();
        parse_param("reset_noise_scale=0.1", &mut p).unwrap();
        parse_param("flag = true", &mut p).unwrap();
        parse_param("range=[0.2, 1.0]", &mut p).unwrap();
        parse_param("file=model.xml", &mut p).unwrap();
        assert_eq!(p["reset_noise_scale"], serde_json::json!(0.1));
        assert_eq!(p["flag"], serde_json::json!(true));
        assert_eq!(p["range"], serde_json::json!([0.2, 1.0]));
        assert_eq!(p["file"], serde_json::json!("model.xml"));
        assert!(parse_param("novalue", &mut p)
            .unwrap_err()
            .contains("name=value"));
        assert!(parse_param("=1", &mut p)
            .unwrap_err()
            .contains("empty name"));
    }

    #[test]
    fn not_finite_lanes() {
        use horde_physics::F64x8;
        let x = F64x8::from_f64_lanes(|l| match l {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e300,
            _ => l as f64,
        });
        let m = not_finite(x);
        let lanes: Vec<f64> = (0..8).map(|l| m.lane(l)).collect();
        assert_eq!(lanes, [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(not_finite(f64::NAN), 1.0);
        assert_eq!(not_finite(2.0f32), 0.0);
    }
}
