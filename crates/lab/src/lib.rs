//! horde-lab: the experiments people run and what they look at.
//!
//! * [`recording`]: the replay recording format and the [`recording::Recorder`]
//!   a training loop feeds.
//! * [`scene`]: what the replay draws, from a compiled model (its bodies,
//!   geoms and camera), and the body poses of the envs from their `qpos`.
//! * [`sweep_analysis`]: peak / plateau / cliff of a throughput sweep, and the
//!   `horde sweep` / `horde tradeoff` tables and JSON reports.
//! * [`svg`]: dependency-free SVG charts (throughput, tradeoff, learning curve).
//! * [`seed_band`]: the seeded band of `horde seeds` (per-seed eval returns,
//!   median, quartiles, five-seed group medians), its table, JSON and chart.
//! * [`wallclock`]: `wallclock.csv` (read, upsert by tier, atomic write,
//!   Markdown rendering).
//! * [`replay`]: the self-contained HTML replay page.
//! * [`experiments`]: the measurements behind `horde sweep`, `horde tradeoff`
//!   and `horde seeds` (whole PPO iterations timed, training runs at a fixed
//!   budget or per seed), their up-front validation, and the local device
//!   description.
//!
//! Everything but [`experiments`] and [`scene`] is pure data in, text out;
//! [`experiments`] drives the trainer of `horde-ppo`, [`scene`] the physics
//! crate's kinematics.

mod codec;
pub mod experiments;
pub mod recording;
pub mod replay;
pub mod scene;
pub mod seed_band;
pub mod svg;
pub mod sweep_analysis;
pub mod wallclock;

/// Atomic file writes (temp file + rename), shared with the trainer's metrics and checkpoints.
pub use horde_ppo::metrics::write_atomic;
