//! `horde seeds`: the same training run once per seed, and the band of eval
//! returns it gives (RL is judged on the seeded band, not one run).

use anyhow::{Context, Result};
use horde_lab::experiments;
use horde_lab::seed_band::{parse_seeds, SeedReport};
use std::path::PathBuf;

/// Arguments of `horde seeds`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seeds to train: comma-separated seeds or inclusive ranges (0-19, 0,3,7, 0-4,10-14).
    #[arg(long, default_value = "0-9")]
    pub seeds: String,
    /// Every PPO hyperparameter but `seed` (as for `horde train`).
    #[command(flatten)]
    pub hyper: super::train::HyperArgs<super::train::NoSeed>,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Another band to show next to this one (a `horde seeds --json`
    /// report, e.g. the JAX/MJX reference's in docs/seeds_reference.json).
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Write the report (summary and per-seed rows) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw eval return against the seeds' rank as an SVG file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Draw the median and quartiles over seeds of the training episode
    /// return per iteration as an SVG file (with --compare's, if given).
    #[arg(long)]
    pub curve_plot: Option<PathBuf>,
    /// Print only the table (no progress on stderr).
    #[arg(long)]
    pub quiet: bool,
    /// Train nothing: print the table of this `--json` report (and
    /// `--compare`'s summary) and draw its `--plot` / `--curve-plot` (e.g. to
    /// redraw a stored band). The training flags are not used.
    #[arg(long, value_name = "REPORT.json", conflicts_with = "json")]
    pub from: Option<PathBuf>,
}

/// Reads a `horde seeds --json` report.
fn read_report(p: &std::path::Path) -> Result<SeedReport> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    SeedReport::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
}

/// Prints the table of `report`, and `compare`'s summary with the paired
/// line when there is one.
fn print_report(report: &SeedReport, compare: Option<&SeedReport>) {
    outp!("{}", report.table());
    if let Some(c) = compare {
        outln!("{}: {}", c.label, c.summary.line());
        if let Some(p) = horde_lab::seed_band::Paired::of(report, c) {
            outln!("{}", p.line(&c.label));
        }
    }
}

/// Writes the `--plot` and `--curve-plot` of `report`.
fn draw(args: &Args, report: &SeedReport, compare: Option<&SeedReport>) -> Result<()> {
    if let Some(path) = &args.plot {
        let svg = report.svg(compare)?;
        super::write_output(path, svg.as_bytes())?;
    }
    if let Some(path) = &args.curve_plot {
        let svg = report.curve_svg(compare)?;
        super::write_output(path, svg.as_bytes())?;
    }
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    // Everything is checked before the first run: the output files, the
    // seed list, the config, the comparison file.
    super::check_paths(
        &[
            ("--json", args.json.as_deref()),
            ("--plot", args.plot.as_deref()),
            ("--curve-plot", args.curve_plot.as_deref()),
        ],
        &[
            ("--config", args.hyper.config.as_deref()),
            ("--compare", args.compare.as_deref()),
            ("--from", args.from.as_deref()),
        ],
        &[],
    )?;
    let compare = args.compare.as_deref().map(read_report).transpose()?;
    if let Some(from) = &args.from {
        let report = read_report(from)?;
        print_report(&report, compare.as_ref());
        return draw(&args, &report, compare.as_ref());
    }
    let seeds = parse_seeds(&args.seeds).context("--seeds")?;
    let base = args.hyper.resolve()?;
    let solve = horde_env::make(&base.task, &horde_env::EnvConfig::new(1))?.solve_threshold();
    // Under mpirun each rank trains its own seeds (the k-th seed on rank
    // k % ranks), each run on one process as `horde train --seed S` would;
    // rank 0 gathers the rows and writes the report.
    let comm = super::ranks::world();
    let (rank, ranks) = (comm.rank(), comm.size());
    let mut run = serde_json::to_value(&base)?;
    run["seeds"] = serde_json::json!(seeds);
    super::ranks::check_same_run(&*comm, &run.to_string())?;
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    let start = std::time::Instant::now();
    let mine = pool.install(|| {
        let mut out = Vec::with_capacity(seeds.len());
        for (k, &seed) in seeds.iter().enumerate().filter(|(k, _)| k % ranks == rank) {
            let r = experiments::train_seed(&base, seed)?;
            if !args.quiet {
                let on = if ranks > 1 {
                    format!(" on rank {rank}")
                } else {
                    String::new()
                };
                errln!(
                    "seed {seed:>6} ({:>3}/{}){on}: eval return {:6.1}  {:.2} s",
                    k + 1,
                    seeds.len(),
                    r.eval_return,
                    r.timing.wall_s
                );
            }
            out.push((k, r));
        }
        anyhow::Ok(out)
    })?;
    let rows = if ranks == 1 {
        mine.into_iter().map(|(_, r)| r).collect()
    } else {
        let all = horde_ppo::dist::gather_all(&*comm, serde_json::to_string(&mine)?.as_bytes())?;
        if rank != 0 {
            return Ok(());
        }
        let mut rows = Vec::with_capacity(seeds.len());
        for part in all {
            rows.extend(serde_json::from_slice::<
                Vec<(usize, horde_lab::seed_band::SeedRow)>,
            >(&part)?);
        }
        rows.sort_by_key(|(k, _)| *k);
        rows.into_iter().map(|(_, r)| r).collect()
    };
    let device = experiments::local_device();
    let meta = serde_json::json!({
        "horde_version": env!("CARGO_PKG_VERSION"),
        "device": device,
        "threads": threads,
        "ranks": ranks,
        "measured_at": horde_lab::wallclock::utc_now_rfc3339(),
        "wall_s": start.elapsed().as_secs_f64(),
        "what": "one training run per seed with the same config; eval return = mean return \
                 of the deterministic evaluation (each row is the run `horde train --seed S` gives)",
        "config": base,
        "config_note": "seed is set per run",
    });
    let label = format!("horde {}", env!("CARGO_PKG_VERSION"));
    let report = SeedReport::new(&label, &base.task, solve, meta, rows)?;
    print_report(&report, compare.as_ref());
    outln!(
        "({} on {device}, {threads} threads, {} envs, {} env steps per run)",
        base.task,
        base.num_envs,
        base.total_steps
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        super::write_output(path, text.as_bytes())?;
    }
    draw(&args, &report, compare.as_ref())
}
