//! The task abstraction: an MJCF model plus reset, action, observation,
//! reward and termination functions.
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
//! Adding a task: write `src/tasks/<name>.rs` with a unit struct implementing
//! [`Task`], and add one line to the registry macro in `src/tasks/mod.rs`.

use horde_physics::{Block, Model, Real};
use horde_rng::Key;

// region: task-trait
/// A reinforcement-learning task on an MJCF model.
pub trait Task: Send + Sync + 'static {
    /// Registered name (`horde env rollout --task NAME`).
    const NAME: &'static str;
    /// The MJCF source of the model (shipped in the binary, `include_str!`).
    const MJCF: &'static str;
    /// Where the MJCF source comes from (for error messages), e.g.
    /// `assets/models/cartpole.xml`.
    const MJCF_FILE: &'static str;
    /// Observation size per env.
    const OBS_DIM: usize;
    /// Action size per env.
    const ACT_DIM: usize;
    /// Physics steps per control step.
    const FRAME_SKIP: usize;
    /// Episode time limit in control steps (truncation).
    const MAX_EPISODE_STEPS: u32;
    /// Whether `observe`, `reward` or `terminated` read derived quantities
    /// (`xpos`, `cvel`, ...). If so, the env runs `horde_physics::forward`
    /// before computing them (after the physics steps and after resets), so
    /// they describe the current `qpos`/`qvel`; otherwise derived quantities
    /// are those of the last step's pre-integration state and must not be
    /// read.
    const NEEDS_FORWARD: bool = false;
    /// The episode return at which the task counts as solved (shown by the
    /// replay page and the tradeoff table), if the task has one.
    const SOLVE_RETURN: Option<f64> = None;

    /// Checks that the compiled model has the sizes the task assumes
    /// (`nq`, `nv`, `nu`, ...); the message says what does not fit.
    fn check_model(m: &Model) -> Result<(), String>;

    /// The initial state of a new episode drawn from `key` (one key per env
    /// and episode, see [`crate::episode`]): writes `qpos` (`nq`) and `qvel`
    /// (`nv`), in `f64` (rounded to the physics precision by the env).
    /// `ctrl` starts at 0.
    fn reset(m: &Model, key: Key, qpos: &mut [f64], qvel: &mut [f64]);

    /// Writes `ctrl` (`nu` lanes) from the policy's raw `action` (`ACT_DIM`
    /// lanes); this is where the task clips actions.
    fn apply_action<R: Real>(action: &[R], ctrl: &mut [R]);

    /// Writes the observation (`OBS_DIM` lanes) of every world of the block.
    fn observe<R: Real>(b: &Block<R>, obs: &mut [R]);

    /// Reward of the control step that led to the block's current state,
    /// with `action` the raw action of that step.
    fn reward<R: Real>(b: &Block<R>, action: &[R]) -> R;

    /// The failure condition of the block's current state, per lane: a
    /// positive value (1) where terminated, 0 elsewhere.
    fn terminated<R: Real>(b: &Block<R>) -> R;
}
// endregion
