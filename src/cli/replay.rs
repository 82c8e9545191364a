//! `horde replay PATH.json -o PAGE.html`: turn a recording written by
//! `horde train --record` into one self-contained HTML replay page.

use anyhow::{bail, Context};
use horde_lab::recording::Recording;
use horde_lab::sweep_analysis::SweepReport;
use std::path::PathBuf;

/// Arguments of `horde replay`.
#[derive(clap::Args)]
pub struct Args {
    /// Recording written by `horde train --record PATH.json`.
    pub input: PathBuf,
    /// Where to write the HTML page (`-`: stdout).
    #[arg(short, long, value_name = "PAGE.html")]
    pub output: PathBuf,
    /// Also show this throughput sweep (the JSON of `horde sweep --json`),
    /// replacing any sweep stored in the recording.
    #[arg(long, value_name = "SWEEP.json")]
    pub sweep: Option<PathBuf>,
}

/// Reads the recording (and optional sweep), renders the page, writes it atomically.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::check_paths(
        &[("--output", Some(&args.output))],
        &[
            ("RUN.json", Some(&args.input)),
            ("--sweep", args.sweep.as_deref()),
        ],
        &[],
    )?;
    let mut rec = Recording::read(&args.input)?;
    if let Some(path) = &args.sweep {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading sweep {}", path.display()))?;
        let report: SweepReport = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a horde sweep report", path.display()))?;
        if report.format != "horde-sweep" || report.version != 1 {
            bail!(
                "{}: format {:?} version {}, expected \"horde-sweep\" version 1",
                path.display(),
                report.format,
                report.version
            );
        }
        rec.sweep = Some(report.points());
        rec.validate()
            .with_context(|| format!("sweep {}", path.display()))?;
    }
    let page = horde_lab::replay::render_page(&rec);
    super::write_output(&args.output, page.as_bytes())?;
    outln!(
        "wrote {} ({} KiB): {} clips, {} iterations{}",
        args.output.display(),
        page.len().div_ceil(1024),
        rec.clips.len(),
        rec.iterations.len(),
        if rec.sweep.is_some() {
            ", sweep chart"
        } else {
            ""
        }
    );
    Ok(())
}
