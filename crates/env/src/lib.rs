//! Batched environments on the batched physics engine, with autoreset, in the
//! shape Brax and PureJaxRL give JAX users.
//!
//! - [`make`] builds a [`BatchEnv`] of a registered task ([`task_names`]):
//!   `num_envs` worlds stepped together, each with its own episode, its own
//!   random stream and its own autoreset.
//! - [`BatchEnv::step`] applies the actions, runs the task's physics steps,
//!   computes observations, rewards and terminations, resets the envs whose
//!   episode ended (as Brax's `AutoResetWrapper`) and returns a [`StepView`]
//!   into preallocated buffers: no allocation in the hot loop. The final
//!   observation of an ended episode is kept ([`StepView::final_obs`]) so the
//!   learner can bootstrap a truncated episode from V(real next state).
//! - Randomness is explicit ([`Key`], JAX's Threefry-2x32): env `i`'s first
//!   episode draws its initial state from `key.fold_in(i)`, later ones from
//!   `key.fold_in(i).fold_in(e)` or, where the step names a reset key `k`,
//!   from `k.fold_in(i)` (see [`episode`]), so results are bitwise identical
//!   for any thread count and any chunking.
//! - A task ([`Task`]) is an MJCF model plus observation, reward, termination
//!   and reset functions, written once, generic over the physics number type,
//!   and run on SIMD lanes ([`Precision::F32`], the default) or on `f64`
//!   lanes ([`Precision::F64`]). Adding a task is one file in `src/tasks/`
//!   plus one line in its registry.
//!
//! The step runs in the rayon pool the caller installed, in fixed-size chunks
//! of SIMD blocks whose size does not depend on the thread count.

pub mod episode;
pub mod random;
pub mod task;
pub mod tasks;
pub mod timing;
mod vec_env;

pub use horde_physics::Model;
pub use horde_rng::Key;
pub use task::{Task, TaskParams};
pub use vec_env::VecEnv;

/// The number type the physics runs in. Observations, rewards and actions
/// cross the [`BatchEnv`] boundary as `f32` whatever the precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Precision {
    /// `f32` SIMD lanes (16 worlds per block). The default.
    #[default]
    F32,
    /// `f64` SIMD lanes (8 worlds per block).
    F64,
}

impl std::str::FromStr for Precision {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "f32" | "F32" => Ok(Precision::F32),
            "f64" | "F64" => Ok(Precision::F64),
            _ => Err(EnvError::UnknownPrecision(s.to_string())),
        }
    }
}

/// Options for building a batched env.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvConfig {
    /// Number of environments stepped together (at least 1).
    pub num_envs: usize,
    /// Physics precision (default [`Precision::F32`]).
    pub precision: Precision,
    /// The index of this batch's env 0 in a larger batch that is split into
    /// blocks (data-parallel training: each process steps one block). Every
    /// key an env draws (its reset states, its autoreset states) comes from
    /// its index in the larger batch, so the block's envs are bitwise the
    /// same envs as there. 0 for a batch of its own.
    pub first_env: usize,
}

impl EnvConfig {
    /// `num_envs` envs in the default precision.
    pub fn new(num_envs: usize) -> Self {
        EnvConfig {
            num_envs,
            precision: Precision::default(),
            first_env: 0,
        }
    }
}

/// Errors building or driving a batched env.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The task name is not registered.
    #[error("unknown task {0:?} (known tasks: {known})", known = task_names().join(", "))]
    UnknownTask(String),
    /// The task's parameters are not its own or have bad values.
    #[error("{0}")]
    BadParams(String),
    /// The precision name is neither `f32` nor `f64`.
    #[error("unknown precision {0:?} (expected f32 or f64)")]
    UnknownPrecision(String),
    /// `num_envs` was 0.
    #[error("num_envs must be at least 1, got {0}")]
    ZeroEnvs(usize),
    /// The action slice has the wrong length.
    #[error("expected {expected} actions (num_envs * act_dim), got {got}")]
    ActionLen {
        /// num_envs * act_dim
        expected: usize,
        /// the length given
        got: usize,
    },
    /// The task's MJCF model failed to compile.
    #[error("task {task}: compiling its MJCF model failed")]
    Mjcf {
        /// the task
        task: &'static str,
        /// the compiler's error
        #[source]
        source: horde_mjcf::MjcfError,
    },
    /// The key list of [`BatchEnv::reset_envs`] has the wrong length.
    #[error("reset_envs takes one entry per env: expected {expected}, got {got}")]
    ResetLen {
        /// num_envs
        expected: usize,
        /// the length given
        got: usize,
    },
    /// The compiled model does not fit the task (wrong sizes).
    #[error("task {task}: model does not fit the task: {msg}")]
    ModelMismatch {
        /// the task
        task: &'static str,
        /// what is wrong
        msg: String,
    },
    /// A world state that does not fit (env index, slice lengths).
    #[error("{0}")]
    BadState(String),
    /// A snapshot does not fit this env.
    #[error("cannot restore env snapshot: {0}")]
    Snapshot(String),
    /// The physics engine rejected the model.
    #[error("task {task}: the physics engine rejected the model")]
    Physics {
        /// the task
        task: &'static str,
        /// the engine's error
        #[source]
        source: horde_physics::PhysicsError,
    },
}

/// What one batched step returns: views into the env's own preallocated
/// buffers (no allocation). Env-major layouts: env `i`'s observation is
/// `obs[i * obs_dim..(i + 1) * obs_dim]`.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// Observation after autoreset `[num_envs * obs_dim]`: where an episode
    /// ended this step, the first observation of the new episode.
    pub obs: &'a [f32],
    /// Reward of the step `[num_envs]`.
    pub reward: &'a [f32],
    /// The reward's terms as the task reports them separately
    /// (`BatchEnv::reward_terms` names them) `[num_envs * reward_terms]`:
    /// env `i`'s are `reward_terms[i * n..(i + 1) * n]`.
    pub reward_terms: &'a [f32],
    /// The task's failure condition holds after the step `[num_envs]`: no
    /// value bootstrap. A world that diverged (NaN/inf) also ends as
    /// terminated.
    pub terminated: &'a [bool],
    /// The time limit was reached and the episode did not terminate
    /// `[num_envs]`: bootstrap from V(`final_obs`).
    pub truncated: &'a [bool],
    /// The real next observation of the step, before any autoreset
    /// `[num_envs * obs_dim]`; equal to `obs` where the episode did not end.
    /// For a diverged world (whose real next state is not finite) it is the
    /// first observation of the new episode.
    pub final_obs: &'a [f32],
    /// Where `terminated || truncated`: the finished episode's return (sum of
    /// rewards, this step's included); else 0. `[num_envs]`
    pub episode_return: &'a [f32],
    /// Where `terminated || truncated`: the finished episode's length in
    /// control steps, this step included; else 0. `[num_envs]`
    pub episode_length: &'a [u32],
}

/// N environments of one task stepped as one batch.
pub trait BatchEnv: Send {
    /// The task's registered name.
    fn task(&self) -> &str;
    /// Number of envs.
    fn num_envs(&self) -> usize;
    /// Observation size per env.
    fn obs_dim(&self) -> usize;
    /// Action size per env.
    fn act_dim(&self) -> usize;
    /// Episode time limit in control steps.
    fn max_episode_steps(&self) -> u32;
    /// Names of the reward terms reported in [`StepView::reward_terms`].
    fn reward_terms(&self) -> &'static [&'static str];
    /// The task's parameters, every one of them.
    fn task_params(&self) -> TaskParams;
    /// Lower bounds of the action space `[act_dim]` (the actuators'
    /// `ctrlrange`; `-inf` where unlimited).
    fn action_low(&self) -> &[f32];
    /// Upper bounds of the action space `[act_dim]`.
    fn action_high(&self) -> &[f32];
    /// Resets every env: env `i`'s first episode draws its initial state from
    /// `key.fold_in(i)` (JAX's `split(key, num_envs)[i]`), its episode `e >= 1`
    /// (counting from 0 here) from `key.fold_in(i).fold_in(e)` unless the step
    /// that starts it names a reset key. Also clears the diverged count.
    fn reset(&mut self, key: Key);
    /// Resets the envs `i` with `keys[i] = Some(k)`, each as [`BatchEnv::reset`]
    /// would with `k` as env `i`'s own key (its first episode from `k`, so
    /// `reset(key)` is `reset_envs` with `key.fold_in(i)` for every env),
    /// and touches nothing of the others: their worlds, warm starts,
    /// episodes, keys, observations and last-step results stay as they
    /// were (Gymnasium's `reset(options={"reset_mask": ...})`). The
    /// diverged count is kept. An error if `keys` is not `num_envs` long
    /// (nothing changes then).
    fn reset_envs(&mut self, keys: &[Option<Key>]) -> Result<(), EnvError>;
    /// Current observations `[num_envs * obs_dim]`.
    fn obs(&self) -> &[f32];
    /// Views of what the last step wrote (after a [`BatchEnv::reset`]: the
    /// reset's observations, zero rewards, no episode ended): the same
    /// buffers every call returns, at the same addresses for the env's
    /// whole life (the buffers are allocated once, when the env is built),
    /// so bindings can hand them out as zero-copy arrays.
    fn last_step(&self) -> StepView<'_>;
    /// Steps all envs with `actions` `[num_envs * act_dim]` (clipped by the
    /// task), autoresets the ended envs and returns views of the results;
    /// an error (and no state change) if `actions` has the wrong length.
    fn try_step(&mut self, actions: &[f32]) -> Result<StepView<'_>, EnvError>;
    /// [`BatchEnv::try_step`], except that an env `i` whose episode ends in
    /// this step starts its next one from `reset_key.fold_in(i)`: the
    /// Brax/JAX autoreset `reset_batch(split(reset_key, num_envs))` with a
    /// fresh key every step, as the JAX/MJX reference PPO draws it.
    fn try_step_with_reset_key(
        &mut self,
        actions: &[f32],
        reset_key: Key,
    ) -> Result<StepView<'_>, EnvError>;
    /// [`BatchEnv::try_step`] for callers that size their buffers from
    /// `num_envs() * act_dim()`.
    ///
    /// # Panics
    /// If `actions.len() != num_envs() * act_dim()`.
    fn step(&mut self, actions: &[f32]) -> StepView<'_> {
        match self.try_step(actions) {
            Ok(v) => v,
            Err(e) => panic!("BatchEnv::step: {e}"),
        }
    }
    /// Generalized coordinates of every env `[num_envs * nq]` as `f32`
    /// (for recording / replay), written into `out` (resized).
    fn qpos_f32(&self, out: &mut Vec<f32>);
    /// The compiled model every env simulates (sizes, geoms, joints: what a
    /// replay needs to draw the envs from their `qpos`).
    fn model(&self) -> &Model;
    /// Number of generalized coordinates per env.
    fn nq(&self) -> usize;
    /// Number of degrees of freedom per env.
    fn nv(&self) -> usize;
    /// `qpos` `[nq]` and `qvel` `[nv]` of env `env`, as `f64` (an error for
    /// an env out of range).
    fn world_state(&self, env: usize) -> Result<(Vec<f64>, Vec<f64>), EnvError>;
    /// Sets env `env`'s world to (`qpos`, `qvel`), rounded to the physics
    /// precision, with a zero solver warm start, without touching its
    /// episode; its observation (`obs()`) is recomputed. An error naming
    /// the problem for an env out of range or slices that are not `nq` /
    /// `nv` long (nothing changes then).
    fn set_world_state(&mut self, env: usize, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError>;
    /// Number of worlds that diverged (NaN/inf) and were reset since the last
    /// [`BatchEnv::reset`].
    fn diverged_count(&self) -> u64;
    /// Seconds of simulated time per control step (timestep x frame skip).
    fn control_dt(&self) -> f64;
    /// The episode return at which the task counts as solved, if it has one.
    fn solve_threshold(&self) -> Option<f64>;
    /// Everything that determines the env's future (world states, episode
    /// bookkeeping, random keys, observations), for bit-exact resume.
    fn snapshot(&self) -> EnvSnapshot;
    /// Restores a [`BatchEnv::snapshot`] of an env of the same task, size and
    /// precision (an error naming the mismatch otherwise; nothing changes then).
    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError>;
}

/// The full state of a batched env (see [`BatchEnv::snapshot`]). Per-env
/// vectors cover `num_envs` rounded up to whole SIMD blocks (the padding envs
/// are simulated too). World coordinates are stored as `f64`, which holds
/// `f32` values exactly.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvSnapshot {
    /// task name.
    pub task: String,
    /// num_envs.
    pub num_envs: usize,
    /// physics precision (`"f32"` / `"f64"`).
    pub precision: String,
    /// qpos of every world, `[padded * nq]`.
    pub qpos: Vec<f64>,
    /// qvel of every world, `[padded * nv]`.
    pub qvel: Vec<f64>,
    /// the constraint solver's warm start of every world, `[padded * nv]`
    /// (empty in snapshots written before it was kept: restored as 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub qacc_warmstart: Vec<f64>,
    /// what the task kept for each world's next step (`Task::keep`),
    /// `[padded * PRE_DIM]` (empty for tasks that keep nothing, and in
    /// snapshots written before it was kept: recomputed from the state, as
    /// after a reset).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kept: Vec<f64>,
    /// simulated time of every world.
    pub time: Vec<f64>,
    /// each env's random key.
    pub keys: Vec<[u32; 2]>,
    /// control steps of each env's current episode.
    pub steps: Vec<u32>,
    /// return so far of each env's current episode.
    pub ret: Vec<f32>,
    /// index of each env's current episode.
    pub episode: Vec<u64>,
    /// current observations, `[padded * obs_dim]`.
    pub obs: Vec<f32>,
    /// worlds diverged since the last reset.
    pub diverged: u64,
}

/// Names of the registered tasks.
pub fn task_names() -> &'static [&'static str] {
    tasks::NAMES
}

/// Builds a batched env of the registered task `task`; unknown names and
/// zero envs are errors naming the offending value. The env is reset with
/// `Key::from_seed(0)`; call [`BatchEnv::reset`] with your own key.
pub fn make(task: &str, cfg: &EnvConfig) -> Result<Box<dyn BatchEnv>, EnvError> {
    make_with_params(task, &TaskParams::new(), cfg)
}

/// [`make`] with task parameters (`params`: Gymnasium's keyword arguments
/// by name; the others keep their defaults). An unknown parameter or a bad
/// value is an error naming it.
pub fn make_with_params(
    task: &str,
    params: &TaskParams,
    cfg: &EnvConfig,
) -> Result<Box<dyn BatchEnv>, EnvError> {
    if cfg.num_envs == 0 {
        return Err(EnvError::ZeroEnvs(cfg.num_envs));
    }
    tasks::make(task, params, cfg)
}

/// The parameters of task `task` with `params` set on top of its defaults
/// (an error for an unknown task, parameter or bad value).
pub fn task_params(task: &str, params: &TaskParams) -> Result<TaskParams, EnvError> {
    tasks::params(task, params)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_inputs_are_errors() {
        let e = make("nope", &EnvConfig::new(4)).err().unwrap();
        assert!(e.to_string().contains("\"nope\""), "{e}");
        assert!(e.to_string().contains("cartpole"), "{e}");
        let e = make("cartpole", &EnvConfig::new(0)).err().unwrap();
        assert!(e.to_string().contains("got 0"), "{e}");
        let mut p = TaskParams::new();
        task::parse_param("reset_noise_scale=0.1", &mut p).unwrap();
        let e = make_with_params("cartpole", &p, &EnvConfig::new(1))
            .err()
            .unwrap();
        assert!(e.to_string().contains("no parameters"), "{e}");
        let e = make_with_params("reacher", &p, &EnvConfig::new(1))
            .err()
            .unwrap();
        assert!(e.to_string().contains("reset_noise_scale"), "{e}");
        for task in task_names() {
            let env = make(task, &EnvConfig::new(3)).unwrap();
            assert_eq!(env.task(), *task);
            assert_eq!(env.action_low().len(), env.act_dim());
        }
        let mut p = TaskParams::new();
        task::parse_param("reset_noise_scale=-1", &mut p).unwrap();
        let e = make_with_params("inverted_pendulum", &p, &EnvConfig::new(1))
            .err()
            .unwrap();
        assert!(e.to_string().contains("reset_noise_scale"), "{e}");
        let mut p = TaskParams::new();
        task::parse_param("healthy_reward=ten", &mut p).unwrap();
        let e = make_with_params("inverted_double_pendulum", &p, &EnvConfig::new(1))
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("healthy_reward") || e.to_string().contains("ten"),
            "{e}"
        );
        assert!("f16".parse::<Precision>().is_err());
        assert_eq!("f64".parse::<Precision>().unwrap(), Precision::F64);
    }

    #[test]
    fn wrong_action_length_is_an_error() {
        let mut env = make("cartpole", &EnvConfig::new(3)).unwrap();
        let e = env.try_step(&[0.0; 2]).err().unwrap();
        assert!(
            matches!(
                e,
                EnvError::ActionLen {
                    expected: 3,
                    got: 2
                }
            ),
            "{e}"
        );
    }
}
