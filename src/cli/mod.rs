//! Subcommand implementations, one module each, plus the few helpers they share.

pub mod bench_env;
pub mod bench_physics;
pub mod bench_train;
pub mod conformance;
pub mod env_rollout;
pub mod eval;
pub mod model;
pub mod record;
pub mod replay;
pub mod seeds;
pub mod sweep;
pub mod tradeoff;
pub mod train;
pub mod wallclock;

use horde_ppo::PpoConfig;
use std::sync::LazyLock;
use std::time::Instant;

/// The process start (forced first thing in `main`), for wall-clock figures.
pub static START: LazyLock<Instant> = LazyLock::new(Instant::now);

/// A rayon pool with `threads` workers (all cores if `None`); work inside it
/// is split in fixed chunks, so results do not depend on this number.
pub fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    if threads == Some(0) {
        anyhow::bail!("--threads must be at least 1");
    }
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t);
    }
    Ok(b.build()?)
}

/// The evaluation flags of `horde tradeoff` and `horde seeds`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Envs of the deterministic evaluation [default: 64].
    #[arg(long)]
    pub eval_envs: Option<usize>,
    /// Control steps of the deterministic evaluation [default: 500].
    #[arg(long)]
    pub eval_steps: Option<usize>,
}

impl EvalArgs {
    /// Sets the given eval sizes in `cfg` (the others stay as they are).
    pub fn apply(&self, cfg: &mut PpoConfig) {
        if let Some(e) = self.eval_envs {
            cfg.eval_envs = e;
        }
        if let Some(e) = self.eval_steps {
            cfg.eval_steps = e;
        }
    }
}
