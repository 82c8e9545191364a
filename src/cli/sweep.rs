//! `horde sweep`: the throughput of whole PPO iterations (rollout + GAE +
//! update) at each num_envs, the peak, and where throughput stops growing or
//! falls (the wall-clock cliff) on this machine. The points are timed in
//! interleaved rounds, so that load from other processes is spread over all
//! of them.

use anyhow::Result;
use horde_lab::experiments::{self, SweepMeasurement, SweepStage};
use horde_lab::sweep_analysis::SweepReport;
use std::path::PathBuf;

/// Arguments of `horde sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Comma-separated num_envs values to measure.
    #[arg(long, value_delimiter = ',', default_value = "16,64,256,1024,4096")]
    pub num_envs: Vec<usize>,
    /// Untimed warm-up iterations per num_envs.
    #[arg(long, default_value_t = 1)]
    pub warmup: usize,
    /// Timed iterations per num_envs, taken in interleaved rounds (the median
    /// is reported).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Each timed sample runs whole iterations of one num_envs back to back
    /// until it covers at least this many env steps (0: one iteration), so
    /// that short and long iterations are exposed alike to load from other
    /// processes.
    #[arg(long, default_value_t = 32768)]
    pub sample_steps: usize,
    /// Every PPO hyperparameter but `num_envs` and `total_steps`, which
    /// the sweep sets per point (as for `horde train`).
    #[command(flatten)]
    pub hyper: super::train::HyperArgs<super::train::NoNumEnvsOrBudget>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the report (rows, analysis, how it was measured) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw throughput vs num_envs (log x axis) as an SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print only the table and the summary (no progress on stderr).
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
    // Every point is validated before any is measured.
    experiments::plan_sweep(
        &base,
        &args.num_envs,
        args.warmup,
        args.repeats,
        args.sample_steps,
    )?;
    // Under mpirun every point's trainer is split over the ranks, so the
    // sweep measures their throughput together; rank 0 prints and writes.
    let comm = super::ranks::world();
    let mut run = serde_json::to_value(&base)?;
    run["sweep"] = serde_json::json!([
        args.num_envs,
        [args.warmup, args.repeats, args.sample_steps]
    ]);
    super::ranks::check_same_run(&*comm, &run.to_string())?;
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    let quiet = args.quiet || comm.rank() != 0;
    if !quiet {
        errln!(
            "warming up {} trainers ({} iteration{} each), then {} interleaved rounds of one timed sample \
             (whole iterations covering at least {} env steps) per num_envs",
            args.num_envs.len(),
            args.warmup,
            if args.warmup == 1 { "" } else { "s" },
            args.repeats,
            args.sample_steps
        );
    }
    let measured: Vec<SweepMeasurement> = pool.install(|| {
        experiments::sweep(
            &base,
            &args.num_envs,
            args.warmup,
            args.repeats,
            args.sample_steps,
            &comm,
            &mut |stage| {
                if quiet {
                    return;
                }
                match stage {
                    SweepStage::WarmedUp { num_envs } => {
                        errln!("  num_envs {num_envs:>6}: warmed up")
                    }
                    SweepStage::Round { done, of } => errln!("  round {done}/{of} timed"),
                }
            },
        )
    })?;
    if comm.rank() != 0 {
        return Ok(());
    }
    let device = experiments::local_device();
    let meta = serde_json::json!({
        "horde_version": env!("CARGO_PKG_VERSION"),
        "device": device,
        "threads": threads,
        "ranks": comm.size(),
        "warmup": args.warmup,
        "repeats": args.repeats,
        "sample_steps": args.sample_steps,
        "num_steps": base.num_steps,
        "measured_at": horde_lab::wallclock::utc_now_rfc3339(),
        "what": "median seconds per whole PPO iteration (rollout + GAE + update), warm-up excluded, \
                 timed in interleaved rounds (one sample per num_envs per round; a sample is whole \
                 iterations back to back covering at least sample_steps env steps)",
        "base_config": base,
        "base_config_note": "num_envs and total_steps are set per point",
        "measurements": measured,
    });
    let rows: Vec<_> = measured.iter().map(SweepMeasurement::row).collect();
    let report = SweepReport::new(&base.task, meta, &rows)?;
    outp!("{}", report.table());
    outln!("{}", report.analysis.summary());
    outln!(
        "({} on {device}, {threads} threads, median of {} interleaved timed samples of at least {} env steps \
         after {} warm-up)",
        base.task, args.repeats, args.sample_steps, args.warmup
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        super::write_output(path, text.as_bytes())?;
    }
    if let Some(path) = &args.plot {
        let subtitle = format!(
            "{} · {device} · {threads} threads · median of {} samples of at least {} env steps",
            base.task, args.repeats, args.sample_steps
        );
        let svg = report.svg(Some(&subtitle))?;
        super::write_output(path, svg.as_bytes())?;
    }
    Ok(())
}
