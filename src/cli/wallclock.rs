//! `horde wallclock`: measures a training run end to end on this machine
//! (this very binary launched as `horde train --quiet --json <tmp>`, with
//! `--task`/`--config` when given; wall time from launch to exit), upserts
//! this machine's row for that run in `wallclock.csv` as `measured`, keeps
//! every other row as it was (GPU tiers stay `pending` until measured on such
//! hardware, never estimated), and, with `--update-readme`, rewrites the
//! README table between its markers.

use anyhow::{bail, Context, Result};
use horde_lab::wallclock::{replace_marked_section, utc_now_rfc3339, WallclockRow, WallclockTable};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The README markers the table is spliced between.
pub const BEGIN_MARKER: &str = "<!-- wallclock:begin -->";
/// See [`BEGIN_MARKER`].
pub const END_MARKER: &str = "<!-- wallclock:end -->";

/// Tiers a new `wallclock.csv` starts with, as `pending` (no number).
pub const PENDING_TIERS: [(&str, &str); 2] = [
    ("gpu-1x", "1 datacenter GPU (e.g. NVIDIA H100)"),
    ("gpu-8x", "8 datacenter GPUs (e.g. 8x NVIDIA H100)"),
];

/// Arguments of `horde wallclock`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The table to update (created if missing, with the GPU tiers pending).
    #[arg(long, default_value = "wallclock.csv")]
    pub csv: PathBuf,
    /// Also rewrite the table of this README (between `<!-- wallclock:begin -->`
    /// and `<!-- wallclock:end -->`); without a value, README.md. Without
    /// this flag no README is touched.
    #[arg(long, value_name = "README.md", num_args = 0..=1, default_missing_value = "README.md")]
    pub update_readme: Option<PathBuf>,
    /// The tier this machine's measurement is filed under.
    #[arg(long, default_value = "cpu-local")]
    pub tier: String,
    /// Measure `horde train --task NAME` instead of the default run (a row
    /// of its own).
    #[arg(long, value_name = "NAME")]
    pub task: Option<String>,
    /// Measure `horde train --config FILE` (with `--task` when given; a row
    /// of its own), e.g. `configs/hopper.toml`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Extra arguments for the measured `horde train` run, whitespace
    /// separated (for tests: a tiny budget). The row then no longer measures
    /// the default run.
    #[arg(long, hide = true, allow_hyphen_values = true)]
    pub train_args: Option<String>,
}

/// What one measured training run gave.
struct Measured {
    wall_s: f64,
    eval_return: Option<f64>,
}

/// Launches `exe train --quiet --json <tmp> [extra...]` and times it from
/// launch to exit. A failing run is an error carrying its output.
fn measure(exe: &Path, extra: &[String]) -> Result<Measured> {
    let tmp = std::env::temp_dir().join(format!(
        "horde-wallclock-{}-{}.json",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    let mut cmd = Command::new(exe);
    cmd.arg("train")
        .arg("--quiet")
        .arg("--json")
        .arg(&tmp)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let start = Instant::now();
    let out = cmd
        .output()
        .with_context(|| format!("launching {}", exe.display()))?;
    let wall_s = start.elapsed().as_secs_f64();
    let json = std::fs::read_to_string(&tmp);
    let _ = std::fs::remove_file(&tmp);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let stdout = String::from_utf8_lossy(&out.stdout);
        let detail = if stderr.trim().is_empty() {
            stdout.trim().to_string()
        } else {
            stderr.trim().to_string()
        };
        bail!(
            "the training run `{} train --quiet --json <tmp>{}` failed ({}); nothing was written{}",
            exe.display(),
            extra.iter().map(|a| format!(" {a}")).collect::<String>(),
            out.status,
            if detail.is_empty() {
                String::new()
            } else {
                format!(":\n{detail}")
            }
        );
    }
    let json = json.context("the training run exited successfully but wrote no --json file")?;
    let v: serde_json::Value =
        serde_json::from_str(&json).context("the training run's --json file is not JSON")?;
    Ok(Measured {
        wall_s,
        eval_return: v.get("eval_return").and_then(serde_json::Value::as_f64),
    })
}

pub fn run(args: Args) -> Result<()> {
    if args.tier.trim().is_empty() || args.tier.contains([',', '"', '\n']) {
        bail!(
            "--tier {:?}: a tier name must be non-empty, without commas, quotes or newlines",
            args.tier
        );
    }
    // Everything that could fail is checked before the (long) measurement.
    let existed = args.csv.exists();
    let mut table = WallclockTable::read_or_empty(&args.csv)?;
    if !existed {
        for (tier, device) in PENDING_TIERS {
            table.ensure_pending(tier, device);
        }
    }
    super::check_paths(
        &[
            ("--csv", Some(&args.csv)),
            ("--update-readme", args.update_readme.as_deref()),
        ],
        &[],
        &[],
    )?;
    let readme = match &args.update_readme {
        None => None,
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--update-readme: reading {}", path.display()))?;
            replace_marked_section(&text, BEGIN_MARKER, END_MARKER, "")
                .with_context(|| format!("{}", path.display()))?;
            Some((path, text))
        }
    };
    if let Some(t) = &args.task {
        horde_env::task_params(t, &Default::default()).with_context(|| format!("--task {t}"))?;
    }
    // The run: what `horde train` is given, which is also the row's key.
    let mut run_args: Vec<String> = Vec::new();
    if let Some(t) = &args.task {
        run_args.extend(["--task".into(), t.clone()]);
    }
    if let Some(c) = &args.config {
        if !c.is_file() {
            bail!("--config {}: no such file", c.display());
        }
        run_args.extend(["--config".into(), c.display().to_string()]);
    }
    let run = match run_args.is_empty() {
        true => horde_lab::wallclock::DEFAULT_RUN.to_string(),
        false => run_args.join(" "),
    };
    let test_args: Vec<String> = args
        .train_args
        .as_deref()
        .unwrap_or("")
        .split_whitespace()
        .map(str::to_string)
        .collect();
    if !test_args.is_empty() {
        errln!(
            "warning: --train-args {:?}: this row will not measure the run it names",
            test_args.join(" ")
        );
    }
    let extra: Vec<String> = run_args.iter().chain(&test_args).cloned().collect();
    let exe = std::env::current_exe().context("locating the horde binary")?;
    let device = horde_lab::experiments::local_device();
    errln!(
        "measuring `{} train --quiet{}` end to end on {device} ...",
        exe.display(),
        run_args.iter().map(|a| format!(" {a}")).collect::<String>()
    );
    let m = measure(&exe, &extra)?;
    let row = WallclockRow::measured(
        &args.tier,
        &device,
        &run,
        m.wall_s,
        &utc_now_rfc3339(),
        env!("CARGO_PKG_VERSION"),
    );
    table.upsert(row)?;
    let new_readme = readme
        .map(|(path, text)| {
            replace_marked_section(&text, BEGIN_MARKER, END_MARKER, &table.to_markdown())
                .map(|t| (path, t))
        })
        .transpose()?;
    table.write(&args.csv)?;
    if let Some((path, text)) = &new_readme {
        super::write_output(path, text.as_bytes())?;
    }
    outln!(
        "tier {}, run {run}: {:.1} s wall, launch to exit{} on {device}",
        args.tier,
        m.wall_s,
        m.eval_return
            .map(|r| format!(" (eval return {r:.1})"))
            .unwrap_or_default()
    );
    outln!(
        "updated {}{}",
        args.csv.display(),
        match &args.update_readme {
            None => " (README untouched: --update-readme rewrites its table)".to_string(),
            Some(p) => format!(" and the table in {}", p.display()),
        }
    );
    Ok(())
}
