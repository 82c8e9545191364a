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
