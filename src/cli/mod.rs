//! Subcommand implementations, one module each.
pub mod model;
pub mod conformance;
pub mod env_rollout;
pub mod train;
pub mod eval;
pub mod bench_physics;
pub mod bench_env;
pub mod bench_train;
pub mod sweep;
pub mod tradeoff;
pub mod wallclock;
pub mod replay;
