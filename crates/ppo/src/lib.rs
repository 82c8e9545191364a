//! PPO (CleanRL / PureJaxRL's continuous-action PPO) on horde's batched
//! environments: rollout storage `[num_steps][num_envs]`, GAE with
//! termination and truncation kept apart, the clipped surrogate with
//! per-minibatch advantage normalisation, value clipping, entropy bonus,
//! global-norm gradient clipping and Adam, in minibatch epochs; optionally
//! CleanRL's observation normalisation, reward scaling and learning-rate
//! annealing ([`normalize`]).
//!
//! Every random number comes from a [`horde_rng::Key`] derived from the seed
//! (init, env resets, action noise, minibatch shuffles, eval), so a seed and a
//! config give bitwise identical results whatever the thread count.

pub mod checkpoint;
pub mod config;
pub mod dist;
pub mod gae;
pub mod loss;
pub mod memory;
pub mod metrics;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod net;
pub mod normalize;
pub mod policy;
pub mod train;

pub use config::{ConfigError, PpoConfig, PrecisionName};
pub use metrics::{IterationRecord, IterationTiming, RunMetrics, Timing};
pub use policy::Policy;
pub use train::{train, EvalResult, IterTiming, TrainError, Trainer};
