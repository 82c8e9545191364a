//! horde-lab: the experiments people run and what they look at.
//!
//! * [`recording`]: the replay recording format and the [`recording::Recorder`]
//!   a training loop feeds.
//! * [`sweep_analysis`]: peak / plateau / cliff of a throughput sweep, and the
//!   `horde sweep` / `horde tradeoff` tables and JSON reports.
//! * [`svg`]: dependency-free SVG charts (throughput, tradeoff, learning curve).
//! * [`wallclock`]: `wallclock.csv` (read, upsert by tier, atomic write,
//!   Markdown rendering).
//! * [`replay`]: the self-contained HTML replay page.
//! * [`experiments`]: the measurements behind `horde sweep` and
//!   `horde tradeoff` (whole PPO iterations timed, fixed-budget training runs),
//!   their up-front validation, and the local device description.
//!
//! Everything but [`experiments`] is pure data in, text out; [`experiments`]
//! drives the trainer of `horde-ppo`.

mod codec;
pub mod experiments;
pub mod recording;
pub mod replay;
pub mod svg;
pub mod sweep_analysis;
pub mod wallclock;

/// Atomic file writes (temp file + rename), shared with the trainer's metrics and checkpoints.
pub use horde_ppo::metrics::write_atomic;
