//! `horde bench env`: env steps per second vs number of envs, with
//! uniform-random actions.

use anyhow::Context;
use horde_env::timing::process_cpu_seconds;
use horde_env::{random::uniform_actions, EnvConfig, Key, Precision};
use std::time::{Duration, Instant};

/// Environment steps per second vs number of envs.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task name.
    #[arg(long, default_value = "cartpole")]
    pub task: String,
    /// Comma-separated numbers of envs.
    #[arg(long, value_delimiter = ',', default_value = "16,256,4096,65536")]
    pub num_envs: Vec<usize>,
    /// Timed batched steps per size (each steps every env once).
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Untimed batched steps before timing.
    #[arg(long, default_value_t = 20)]
    pub warmup: u64,
    /// Physics precision: f32 (SIMD lanes, default) or f64.
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of resets and actions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One measured size.
#[derive(Debug, serde::Serialize)]
pub struct Row {
    /// Number of envs.
    pub num_envs: usize,
    /// Timed batched steps.
    pub steps: u64,
    /// Wall seconds of the timed steps, action generation included.
    pub seconds: f64,
    /// Env steps (control steps, with resets and observations) per second,
    /// action generation included.
    pub env_steps_per_sec: f64,
    /// Of `seconds`, the part spent generating the random actions
    /// (vectorised Threefry, one counter per action).
    pub action_seconds: f64,
    /// Env steps per second of `step` alone (actions excluded).
    pub env_steps_per_sec_step_only: f64,
    /// CPU seconds of all threads of the process during the timed steps
    /// (`CLOCK_PROCESS_CPUTIME_ID`; absent where unsupported). Unlike
    /// `seconds` it does not grow when other processes share the cores;
    /// with several threads it includes rayon's idle spinning.
    pub cpu_seconds: Option<f64>,
    /// Env steps per on-CPU second (`num_envs * steps / cpu_seconds`): with
    /// one thread, the single-core speed on an otherwise idle core.
    pub env_steps_per_cpu_sec: Option<f64>,
    /// Episodes finished during the timed steps.
    pub episodes: u64,
    /// Worlds that diverged and were reset.
    pub diverged: u64,
}

/// The whole benchmark.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// Task name.
    pub task: String,
    /// Physics precision.
    pub precision: String,
    /// Worker threads used.
    pub threads: usize,
    /// One row per number of envs.
    pub rows: Vec<Row>,
}

/// Refuses a size that cannot fit in memory, then, if it would take more
/// than a few seconds, says so with an estimate (one step of a small batch,
/// timed and extrapolated).
fn check_size(args: &Args, num_envs: usize) -> anyhow::Result<()> {
    let probe_n = num_envs.min(256);
    let mut probe = horde_env::make(
        &args.task,
        &EnvConfig {
            num_envs: probe_n,
            precision: args.precision,
            first_env: 0,
        },
    )
    .context("building the env")?;
    let (od, ad, nq) = (probe.obs_dim(), probe.act_dim(), probe.nq());
    let mut e = horde_ppo::memory::Estimate::default();
    e.add(
        "--num-envs",
        num_envs,
        &format!("{num_envs} envs of {}", args.task),
        num_envs as f64 * (horde_ppo::memory::env_bytes_per_env(od, ad, nq) + 4.0 * ad as f64),
    );
    e.check()?;
    let actions = vec![0.0f32; probe_n * ad];
    let t0 = Instant::now();
    probe.step(&actions);
    let per_env_step = t0.elapsed().as_secs_f64() / probe_n as f64;
    let threads = rayon::current_num_threads().max(1) as f64;
    let par = (num_envs as f64 / probe_n as f64).min(threads).max(1.0);
    let est = per_env_step * num_envs as f64 * (args.warmup + args.steps) as f64 / par;
    if est > super::slow_secs() {
        errln!(
            "num_envs {num_envs}: this size will take about {est:.1} s ({} warm-up + {} timed \
             steps of {num_envs} envs, extrapolated from one step of a small batch)",
            args.warmup,
            args.steps
        );
    }
    Ok(())
}

/// Measures one size in the current rayon pool.
pub fn measure(args: &Args, num_envs: usize) -> anyhow::Result<Row> {
    check_size(args, num_envs)?;
    let cfg = EnvConfig {
        num_envs,
        precision: args.precision,
        first_env: 0,
    };
    let mut env = horde_env::make(&args.task, &cfg).context("building the env")?;
    let root = Key::from_seed(args.seed);
    env.reset(root.fold_in(0));
    let akey = root.fold_in(1);
    let mut actions = vec![0.0f32; env.num_envs() * env.act_dim()];
    for s in 0..args.warmup {
        uniform_actions(akey, s, &mut actions);
        env.step(&actions);
    }
    let mut act_time = Duration::ZERO;
    let mut episodes = 0u64;
    let cpu0 = process_cpu_seconds();
    let t0 = Instant::now();
    for s in args.warmup..args.warmup + args.steps {
        let ta = Instant::now();
        uniform_actions(akey, s, &mut actions);
        act_time += ta.elapsed();
        let v = env.step(&actions);
        episodes += v.episode_length.iter().filter(|&&l| l > 0).count() as u64;
    }
    let secs = t0.elapsed().as_secs_f64();
    let cpu = match (cpu0, process_cpu_seconds()) {
        (Some(a), Some(b)) if b > a => Some(b - a),
        _ => None,
    };
    let total = (num_envs as u64 * args.steps) as f64;
    let act = act_time.as_secs_f64();
    Ok(Row {
        num_envs,
        steps: args.steps,
        seconds: secs,
        env_steps_per_sec: total / secs,
        action_seconds: act,
        env_steps_per_sec_step_only: total / (secs - act).max(1e-12),
        cpu_seconds: cpu,
        env_steps_per_cpu_sec: cpu.map(|c| total / c),
        episodes,
        diverged: env.diverged_count(),
    })
}

/// Runs `horde bench env`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    if args.num_envs.is_empty() {
        anyhow::bail!("--num-envs needs at least one size");
    }
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    let mut rows = Vec::new();
    if !args.json {
        outln!(
            "{:>9} {:>8} {:>10} {:>16} {:>16} {:>16}",
            "num_envs",
            "steps",
            "seconds",
            "env-steps/s",
            "step-only/s",
            "per-cpu-s"
        );
    }
    for &n in &args.num_envs {
        let row = pool.install(|| measure(&args, n))?;
        if !args.json {
            outln!(
                "{:>9} {:>8} {:>10.4} {:>16.0} {:>16.0} {:>16.0}",
                row.num_envs,
                row.steps,
                row.seconds,
                row.env_steps_per_sec,
                row.env_steps_per_sec_step_only,
                row.env_steps_per_cpu_sec.unwrap_or(f64::NAN)
            );
        }
        rows.push(row);
    }
    if args.json {
        let report = Report {
            task: args.task.clone(),
            precision: format!("{:?}", args.precision).to_lowercase(),
            threads,
            rows,
        };
        outln!("{}", serde_json::to_string(&report)?);
    }
    Ok(())
}
