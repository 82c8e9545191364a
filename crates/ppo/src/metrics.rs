//! Metrics of a run, as JSON: everything outside `timing` is a pure function
//! of (seed, config), byte-identical whatever the thread count; everything
//! that depends on the clock lives in `timing`.

use crate::config::PpoConfig;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// One iteration's deterministic statistics (CleanRL's metric names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 1-based iteration number.
    pub iteration: usize,
    /// env steps taken so far (global_step).
    pub env_steps: u64,
    /// charts/episode_return: mean return of the episodes that finished in
    /// this iteration's rollout (null if none did).
    #[serde(rename = "charts/episode_return")]
    pub episode_return: Option<f64>,
    /// charts/episode_length: their mean length.
    #[serde(rename = "charts/episode_length")]
    pub episode_length: Option<f64>,
    /// number of episodes that finished in this rollout.
    pub episodes: usize,
    /// losses/policy_loss, averaged over the iteration's minibatches.
    #[serde(rename = "losses/policy_loss")]
    pub policy_loss: f64,
    /// losses/value_loss.
    #[serde(rename = "losses/value_loss")]
    pub value_loss: f64,
    /// losses/entropy.
    #[serde(rename = "losses/entropy")]
    pub entropy: f64,
    /// losses/approx_kl.
    #[serde(rename = "losses/approx_kl")]
    pub approx_kl: f64,
    /// losses/clipfrac.
    #[serde(rename = "losses/clipfrac")]
    pub clipfrac: f64,
    /// losses/grad_norm: global gradient norm before clipping.
    #[serde(rename = "losses/grad_norm")]
    pub grad_norm: f64,
    /// worlds that diverged (NaN/inf) and were reset so far.
    pub diverged_worlds: u64,
}

/// Clock-dependent figures of one iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationTiming {
    /// iteration number.
    pub iteration: usize,
    /// charts/SPS: env steps per second of this iteration (rollout + update).
    #[serde(rename = "charts/SPS")]
    pub sps: f64,
    /// seconds in the rollout.
    pub rollout_s: f64,
    /// seconds in GAE + update.
    pub update_s: f64,
    /// seconds of both spent exchanging data between ranks (0 for one process).
    #[serde(default)]
    pub comm_s: f64,
}

impl IterationTiming {
    /// The figures of iteration `iteration`, of `batch_size` env steps, as
    /// [`crate::Trainer::iterate`] timed it.
    pub fn new(iteration: usize, batch_size: usize, t: &crate::IterTiming) -> IterationTiming {
        IterationTiming {
            iteration,
            sps: batch_size as f64 / (t.rollout_s + t.update_s),
            rollout_s: t.rollout_s,
            update_s: t.update_s,
            comm_s: t.comm_s,
        }
    }
}

/// Everything that depends on the clock or on the machine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// the whole run, from process start to the eval line.
    pub wall_s: f64,
    /// env steps / seconds spent in training iterations.
    pub env_steps_per_sec: f64,
    /// seconds in training iterations (rollout + update).
    pub train_s: f64,
    /// seconds in rollouts.
    pub rollout_s: f64,
    /// seconds in updates.
    pub update_s: f64,
    /// seconds in the final evaluation.
    pub eval_s: f64,
    /// worker threads (of each rank).
    pub threads: usize,
    /// processes the run was split over (`mpirun -np`; 1 for one process).
    #[serde(default = "one")]
    pub ranks: usize,
    /// seconds of the training iterations spent exchanging data between ranks.
    #[serde(default)]
    pub comm_s: f64,
    /// per-iteration figures.
    pub iterations: Vec<IterationTiming>,
}

fn one() -> usize {
    1
}

impl Timing {
    /// The timing of a run from its iterations' figures (this process's
    /// iterations, `batch_size` env steps each): the sums of their parts,
    /// and env steps per second of training time.
    pub fn new(
        wall_s: f64,
        eval_s: f64,
        threads: usize,
        ranks: usize,
        batch_size: usize,
        iterations: Vec<IterationTiming>,
    ) -> Timing {
        let (mut rollout_s, mut update_s, mut comm_s) = (0.0, 0.0, 0.0);
        for t in &iterations {
            rollout_s += t.rollout_s;
            update_s += t.update_s;
            comm_s += t.comm_s;
        }
        let train_s = rollout_s + update_s;
        Timing {
            wall_s,
            env_steps_per_sec: if train_s > 0.0 {
                (iterations.len() * batch_size) as f64 / train_s
            } else {
                0.0
            },
            train_s,
            rollout_s,
            update_s,
            eval_s,
            threads,
            ranks,
            comm_s,
            iterations,
        }
    }
}

/// The metrics file of `horde train --json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// horde version that produced the file.
    pub horde_version: String,
    /// the config used.
    pub config: PpoConfig,
    /// num_iterations.
    pub num_iterations: usize,
    /// batch_size.
    pub batch_size: usize,
    /// minibatch_size.
    pub minibatch_size: usize,
    /// gradient updates taken (num_iterations * update_epochs * num_minibatches).
    pub gradient_updates: usize,
    /// env steps taken.
    pub env_steps: u64,
    /// per-iteration statistics.
    pub iterations: Vec<IterationRecord>,
    /// mean return of the deterministic evaluation.
    pub eval_return: f64,
    /// each eval env's return.
    pub eval_returns: Vec<f64>,
    /// SHA-256 of the final policy and value parameters (little-endian f32, in
    /// checkpoint order).
    pub final_params_sha256: String,
    /// clock-dependent figures.
    pub timing: Timing,
    /// set when the run was interrupted (Ctrl-C / SIGTERM): the iterations
    /// it had done; `iterations` then stops there and the eval is of that
    /// policy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted_after: Option<usize>,
}

impl RunMetrics {
    /// The metrics of `trainer`'s run as it stands, with the final
    /// evaluation `eval` and the clock's figures `timing` (`horde train
    /// --json` and the Python package's `horde.train` both write these).
    pub fn new(
        trainer: &crate::Trainer,
        eval: &crate::EvalResult,
        timing: Timing,
        interrupted_after: Option<usize>,
    ) -> RunMetrics {
        let cfg = trainer.config();
        let total = cfg.num_iterations();
        RunMetrics {
            horde_version: env!("CARGO_PKG_VERSION").to_string(),
            config: cfg.clone(),
            num_iterations: total,
            batch_size: cfg.batch_size(),
            minibatch_size: cfg.minibatch_size(),
            gradient_updates: total * cfg.update_epochs * cfg.num_minibatches,
            env_steps: trainer.env_steps,
            iterations: trainer.records.clone(),
            eval_return: eval.mean_return,
            eval_returns: eval.returns.clone(),
            final_params_sha256: trainer.net.params_sha256(),
            timing,
            interrupted_after,
        }
    }
}

static TMP_COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The temp-file prefix of [`write_atomic`] for a target named `name`.
fn tmp_prefix(name: &std::ffi::OsStr) -> String {
    format!(".{}.tmp.", name.to_string_lossy())
}

/// Removes the temp files `.NAME.tmp.<pid>.<n>` that a killed write to the
/// same target left in `dir`: those of processes that no longer run (where
/// `/proc` tells; elsewhere nothing is removed). Returns how many were removed.
pub fn remove_stale_temps(dir: &Path, name: &std::ffi::OsStr) -> usize {
    let proc_fs = Path::new("/proc/self");
    if !proc_fs.exists() {
        return 0;
    }
    let prefix = tmp_prefix(name);
    let own = std::process::id();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let mut parts = rest.split('.');
        let (Some(pid), Some(n), None) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let (Ok(pid), true) = (pid.parse::<u32>(), n.parse::<u64>().is_ok()) else {
            continue;
        };
        let is_file = entry.file_type().is_ok_and(|t| t.is_file());
        if pid != own
            && is_file
            && !Path::new(&format!("/proc/{pid}")).exists()
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// Writes `bytes` to `path` atomically: a temp file in the same directory
/// (unique per process and call), flushed and synced, then renamed over the
/// target. On failure the temp file is removed and the target is left as it
/// was; a path without a file name is an error. Temp files that killed
/// writes to the same target left behind are removed first.
///
/// A target that exists and is not a regular file (`/dev/null`,
/// `/dev/stdout`, a FIFO, a terminal) is written in place instead: renaming
/// over it would replace the device or pipe by a regular file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() && !m.is_dir() {
            let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
            f.write_all(bytes)?;
            return f.flush();
        }
    }
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} has no file name", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    remove_stale_temps(&dir, name);
    let tmp = dir.join(format!(
        "{}{}.{}",
        tmp_prefix(name),
        std::process::id(),
        TMP_COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("horde-aw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("m.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        assert!(write_atomic(&dir.join("no/such/dir/x"), b"x").is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_killed_writes_temp_file_is_removed_by_the_next_write() {
        let dir = std::env::temp_dir().join(format!("horde-aw-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ck.safetensors");
        // pid 4294967295 cannot run (Linux pids stop at 2^22); pid 1 runs.
        let stale = dir.join(".ck.safetensors.tmp.4294967295.0");
        let live = dir.join(".ck.safetensors.tmp.1.3");
        let other = dir.join(".other.tmp.4294967295.0");
        for f in [&stale, &live, &other] {
            std::fs::write(f, b"partial").unwrap();
        }
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert!(!stale.exists(), "the stale temp file is left behind");
        assert!(live.exists(), "a running process's temp file was removed");
        assert!(other.exists(), "another target's temp file was removed");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[cfg(unix)]
    #[test]
    fn non_regular_targets_are_written_in_place() {
        // A FIFO gets the bytes and stays a FIFO (a rename would have put a
        // regular file in its place, as it did over /dev/null run as root;
        // a FIFO tests that without risking /dev/null).
        use std::os::unix::fs::FileTypeExt;
        let dir = std::env::temp_dir().join(format!("horde-aw-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            let reader = {
                let fifo = fifo.clone();
                std::thread::spawn(move || std::fs::read(&fifo).unwrap())
            };
            write_atomic(&fifo, b"through the pipe").unwrap();
            // Checked before joining: had the FIFO been replaced, the reader
            // would wait on it for ever.
            assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
            assert_eq!(reader.join().unwrap(), b"through the pipe");
        } else {
            eprintln!("mkfifo not available: FIFO case skipped");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
