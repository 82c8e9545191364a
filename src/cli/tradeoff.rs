//! `horde tradeoff`: full training runs at the same env-step budget for each
//! num_envs. More envs buy more data per second, but the same budget then
//! buys fewer gradient updates; the eval return says which wins.

use anyhow::Result;
use horde_lab::experiments::{self, TradeoffRun};
use horde_lab::sweep_analysis::{fmt_rate, TradeoffReport};
use std::path::PathBuf;

/// Arguments of `horde tradeoff`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Comma-separated num_envs values, one training run each.
    #[arg(long, value_delimiter = ',', default_value = "16,64,256,1024")]
    pub num_envs: Vec<usize>,
    /// Every PPO hyperparameter but `num_envs` (as for `horde train`);
    /// `total_steps` is every run's budget (whole iterations only: a run
    /// takes total_steps / (num_envs * num_steps) iterations).
    #[command(flatten)]
    pub hyper: super::train::HyperArgs<super::train::NoNumEnvs>,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the report (rows and per-run details) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw eval return and throughput vs num_envs as an SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print only the table (no progress on stderr).
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    super::check_paths(
        &[
            ("--json", args.json.as_deref()),
            ("--plot", args.plot.as_deref()),
        ],
        &[("--config", args.hyper.config.as_deref())],
        &[],
    )?;
    let base = args.hyper.resolve_unchecked()?;
    // Every run is validated before any is trained: a budget smaller than one
    // iteration at some num_envs is rejected here, naming that num_envs.
    experiments::plan_tradeoff(&base, &args.num_envs)?;
    // Under mpirun every run is split over the ranks (each num_envs must be
    // at least their number); rank 0 prints and writes.
    let comm = super::ranks::world();
    let mut run = serde_json::to_value(&base)?;
    run["num_envs_list"] = serde_json::json!(args.num_envs);
    super::ranks::check_same_run(&*comm, &run.to_string())?;
    let quiet = args.quiet || comm.rank() != 0;
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    let runs: Vec<TradeoffRun> = pool.install(|| {
        let mut out = Vec::new();
        for &n in &args.num_envs {
            if !quiet {
                errp!(
                    "num_envs {n:>6}: training {} iterations of {} env steps ... ",
                    base.total_steps / (n * base.num_steps),
                    n * base.num_steps
                );
            }
            let r = experiments::train_at(&base, n, &comm)?;
            if !quiet {
                errln!(
                    "eval return {:.1}, {} env-steps/s, {:.1} s",
                    r.eval_return,
                    fmt_rate(r.env_steps_per_sec),
                    r.wall_s
                );
            }
            out.push(r);
        }
        anyhow::Ok(out)
    })?;
    if comm.rank() != 0 {
        return Ok(());
    }
    let device = experiments::local_device();
    let notes = experiments::budget_notes(&runs, base.total_steps);
    let meta = serde_json::json!({
        "horde_version": env!("CARGO_PKG_VERSION"),
        "device": device,
        "threads": threads,
        "ranks": comm.size(),
        "measured_at": horde_lab::wallclock::utc_now_rfc3339(),
        "what": "one training run per num_envs at the same env-step budget and seed; \
                 gradient_updates = iterations x update_epochs x num_minibatches; \
                 eval return = mean return of the deterministic evaluation",
        "base_config": base,
        "base_config_note": "num_envs is set per run",
        "runs": runs,
        "notes": notes,
    });
    let rows: Vec<_> = runs.iter().map(TradeoffRun::row).collect();
    let report = TradeoffReport::new(
        &base.task,
        base.total_steps as u64,
        base.seed,
        None,
        meta,
        &rows,
    )?;
    outp!("{}", report.table());
    for n in &notes {
        outln!("note: {n}");
    }
    outln!(
        "({} on {device}, {threads} threads, seed {}; gradient updates = iterations x {} epochs x {} minibatches)",
        base.task, base.seed, base.update_epochs, base.num_minibatches
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        super::write_output(path, text.as_bytes())?;
    }
    if let Some(path) = &args.plot {
        let svg = report.svg(None)?;
        super::write_output(path, svg.as_bytes())?;
    }
    Ok(())
}
