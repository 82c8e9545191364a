//! Memory a run needs, estimated from its sizes before anything is
//! allocated, against the memory this machine has available: a size that
//! cannot fit is refused with an error naming the parameter and the
//! estimate, instead of the process aborting in the allocator.
//!
//! The estimates are deliberately generous (upper bounds of what the
//! buffers take, with the transient copies of initialisation), computed in
//! `f64` so that no product of sizes can overflow.

use crate::config::PpoConfig;

/// Used when `/proc/meminfo` cannot be read: a fixed bound.
pub const FALLBACK_AVAILABLE_BYTES: u64 = 8 << 30;

/// The memory available for a run: `MemAvailable` from `/proc/meminfo`, or
/// [`FALLBACK_AVAILABLE_BYTES`] where that cannot be read. Returns the bytes
/// and where the figure came from.
pub fn available_bytes() -> (u64, &'static str) {
    let parsed = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| parse_mem_available(&text));
    match parsed {
        Some(b) => (b, "MemAvailable in /proc/meminfo"),
        None => (
            FALLBACK_AVAILABLE_BYTES,
            "a fixed bound: /proc/meminfo could not be read",
        ),
    }
}

/// `MemAvailable:  123456 kB` -> bytes.
pub fn parse_mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut parts = line["MemAvailable:".len()..].split_whitespace();
    let n: u64 = parts.next()?.parse().ok()?;
    let unit = match parts.next() {
        Some("kB") | Some("KB") | Some("kb") => 1024,
        None => 1,
        Some(_) => return None,
    };
    n.checked_mul(unit)
}

/// Bytes, for messages: `1.5 GiB`, `312 MiB`, `12 KiB`.
pub fn fmt_bytes(b: f64) -> String {
    const K: f64 = 1024.0;
    if !b.is_finite() {
        return "an unrepresentable amount".into();
    }
    if b >= K * K * K * K {
        format!("{:.1} TiB", b / (K * K * K * K))
    } else if b >= K * K * K {
        format!("{:.1} GiB", b / (K * K * K))
    } else if b >= K * K {
        format!("{:.0} MiB", b / (K * K))
    } else {
        format!("{:.0} KiB", (b / K).ceil())
    }
}

/// One part of an estimate: the parameter that drives it, a description, bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// the parameter (config key / flag name) that drives this part
    pub param: &'static str,
    /// its value, as written
    pub value: String,
    /// what the memory holds
    pub what: String,
    /// bytes
    pub bytes: f64,
}

/// An estimate of the memory a run needs, in parts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    /// the parts, in no particular order
    pub parts: Vec<Part>,
}

/// A run (or a benchmark size) that cannot fit in this machine's memory.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "{param}{sep}{value} cannot fit in this machine's memory: it needs about {need} \
     ({detail}), more than the {avail} available ({source_of})",
    sep = if param.starts_with("--") { " " } else { " = " }
)]
pub struct TooBig {
    /// the parameter that drives the largest part
    pub param: &'static str,
    /// its value
    pub value: String,
    /// the estimate, formatted
    pub need: String,
    /// the parts, formatted
    pub detail: String,
    /// the available memory, formatted
    pub avail: String,
    /// where the available figure came from
    pub source_of: &'static str,
}

impl Estimate {
    /// Adds a part.
    pub fn add(&mut self, param: &'static str, value: impl ToString, what: &str, bytes: f64) {
        self.parts.push(Part {
            param,
            value: value.to_string(),
            what: what.to_string(),
            bytes,
        });
    }

    /// Total bytes.
    pub fn total(&self) -> f64 {
        self.parts.iter().map(|p| p.bytes).sum()
    }

    /// Refuses the estimate if it exceeds `available` bytes, naming the
    /// parameter of the largest part.
    pub fn check_against(
        &self,
        available: u64,
        source_of: &'static str,
    ) -> Result<(), Box<TooBig>> {
        let total = self.total();
        if total.is_finite() && total <= available as f64 {
            return Ok(());
        }
        let Some(big) = self.parts.iter().max_by(|a, b| a.bytes.total_cmp(&b.bytes)) else {
            return Ok(());
        };
        let mut parts: Vec<&Part> = self.parts.iter().collect();
        parts.sort_by(|a, b| b.bytes.total_cmp(&a.bytes));
        let detail = parts
            .iter()
            .take(3)
            .map(|p| format!("{}: {}", p.what, fmt_bytes(p.bytes)))
            .collect::<Vec<_>>()
            .join("; ");
        Err(Box::new(TooBig {
            param: big.param,
            value: big.value.clone(),
            need: fmt_bytes(total),
            detail,
            avail: fmt_bytes(available as f64),
            source_of,
        }))
    }

    /// [`Estimate::check_against`] this machine's [`available_bytes`].
    pub fn check(&self) -> Result<(), Box<TooBig>> {
        let (avail, source_of) = available_bytes();
        self.check_against(avail, source_of)
    }
}

/// Bytes of one env of a batched env with these sizes (state, observation
/// buffers, bookkeeping; the per-chunk scratch is amortised over 128 envs).
pub fn env_bytes_per_env(obs_dim: usize, act_dim: usize, nq: usize) -> f64 {
    let (od, ad, nq) = (obs_dim as f64, act_dim as f64, nq as f64);
    // qpos + qvel in f64 lanes, slot (key, episode, time), obs and final obs,
    // reward/flags/episode stats, the actions passed in, plus the snapshot a
    // checkpoint takes and a generous share of the chunk scratch block.
    2.0 * (16.0 * nq + 64.0 + 8.0 * od + 16.0 + 4.0 * ad) + 256.0
}

/// The memory a training run with `cfg` needs, for an env with these
/// observation / action / qpos sizes.
pub fn training_estimate(cfg: &PpoConfig, obs_dim: usize, act_dim: usize, nq: usize) -> Estimate {
    let f = |x: usize| x as f64;
    let (od, ad, h) = (f(obs_dim), f(act_dim), f(cfg.hidden));
    let mut e = Estimate::default();
    // Parameters of actor and critic; each has Adam m and v, a gradient, a
    // pending update and the transient copies of the orthogonal init (f64).
    let params = |n_out: f64| (od + 1.0) * h + (h + 1.0) * h + (h + 1.0) * n_out;
    let p = params(ad) + params(1.0);
    // per network, the fused training workspace: 4 x 256 rows x hidden and
    // the transposed weights.
    let fused = 2.0 * 4.0 * (4.0 * 256.0 * h + h * h + 2.0 * h * (ad + 1.0));
    e.add(
        "hidden",
        cfg.hidden,
        &format!(
            "the networks' parameters, gradients and Adam state at hidden = {}",
            cfg.hidden
        ),
        4.0 * p * 6.0 + 8.0 * 3.0 * h * h + fused,
    );
    let rows = f(cfg.num_envs) * f(cfg.num_steps);
    // obs, actions, logprobs, rewards, values, final values, advantages,
    // returns (f32), two flags, the permutation and its scratch (8 bytes each).
    let per_row = 4.0 * (od + ad + 6.0) + 2.0 + 16.0;
    e.add(
        "num_envs",
        cfg.num_envs,
        &format!(
            "rollout storage of num_envs x num_steps = {} x {} rows",
            cfg.num_envs, cfg.num_steps
        ),
        rows * per_row,
    );
    // Inference workspaces: per 256 rows, two hidden activations per network.
    let infer_per_row = 2.0 * 2.0 * 4.0 * h + 4.0 * (ad + 2.0);
    e.add(
        "num_envs",
        cfg.num_envs,
        &format!("{} training envs and their inference buffers", cfg.num_envs),
        f(cfg.num_envs) * (env_bytes_per_env(obs_dim, act_dim, nq) + infer_per_row),
    );
    // Minibatch rows gathered by each network's thread.
    let mbs = f(cfg.minibatch_size());
    e.add(
        "num_envs",
        cfg.num_envs,
        "the minibatch gathers",
        mbs * 4.0 * (2.0 * od + ad + 5.0),
    );
    e.parts
        .push(eval_part(cfg, cfg.eval_envs, obs_dim, act_dim, nq));
    e
}

/// The memory of a deterministic evaluation on `eval_envs` envs.
pub fn eval_part(
    cfg: &PpoConfig,
    eval_envs: usize,
    obs_dim: usize,
    act_dim: usize,
    nq: usize,
) -> Part {
    let (od, ad, h) = (obs_dim as f64, act_dim as f64, cfg.hidden as f64);
    // env, mean actions, returns (f64), observations, flags, inference buffers.
    let per_env = env_bytes_per_env(obs_dim, act_dim, nq)
        + 4.0 * ad
        + 8.0
        + 4.0 * od
        + 2.0
        + 2.0 * 2.0 * 4.0 * h
        + 8.0;
    Part {
        param: "eval_envs",
        value: eval_envs.to_string(),
        what: format!("{eval_envs} evaluation envs and their buffers"),
        bytes: eval_envs as f64 * per_env,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_meminfo() {
        let text = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   22000000 kB\n";
        assert_eq!(parse_mem_available(text), Some(22_000_000 * 1024));
        assert_eq!(parse_mem_available("MemTotal: 5 kB\n"), None);
        assert_eq!(parse_mem_available("MemAvailable: x kB\n"), None);
        let (b, _) = available_bytes();
        assert!(b > 0);
    }

    #[test]
    fn default_run_fits_and_huge_sizes_name_their_parameter() {
        let cfg = PpoConfig::default();
        let e = training_estimate(&cfg, 5, 1, 2);
        assert!(e.total() < 64.0 * 1024.0 * 1024.0, "{e:?}");
        e.check_against(1 << 30, "test").unwrap();
        let cases = [
            (
                PpoConfig {
                    hidden: 100_000,
                    ..PpoConfig::default()
                },
                "hidden = 100000",
            ),
            (
                PpoConfig {
                    num_envs: 100_000_000,
                    total_steps: usize::MAX,
                    ..PpoConfig::default()
                },
                "num_envs = 100000000",
            ),
            (
                PpoConfig {
                    eval_envs: 1_000_000_000,
                    ..PpoConfig::default()
                },
                "eval_envs = 1000000000",
            ),
        ];
        for (cfg, want) in cases {
            let err = training_estimate(&cfg, 5, 1, 2)
                .check_against(24 << 30, "test")
                .unwrap_err()
                .to_string();
            assert!(err.contains(want), "{err}");
            assert!(err.contains("GiB") || err.contains("TiB"), "{err}");
            assert!(err.contains("24.0 GiB available (test)"), "{err}");
        }
    }

    #[test]
    fn formats_bytes() {
        assert_eq!(fmt_bytes(1536.0), "2 KiB");
        assert_eq!(fmt_bytes(3.0 * 1024.0 * 1024.0), "3 MiB");
        assert_eq!(fmt_bytes(1.5 * (1u64 << 30) as f64), "1.5 GiB");
        assert_eq!(fmt_bytes(f64::INFINITY), "an unrepresentable amount");
    }
}
