//! Subcommand implementations, one module each, plus the few helpers they share.

/// `println!` that never panics: a closed stdout (`horde ... | head -1`)
/// ends the output quietly while the run goes on and writes its files. When
/// an output file is `-` (stdout), text goes to stderr instead.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::out_line(format_args!($($arg)*))
    };
}

/// `print!` that never panics (see [`outln!`]).
macro_rules! outp {
    ($($arg:tt)*) => {
        $crate::cli::out_part(format_args!($($arg)*))
    };
}

/// `eprint!` that never panics (a closed stderr is ignored).
macro_rules! errp {
    ($($arg:tt)*) => {
        $crate::cli::err_part(format_args!($($arg)*))
    };
}

/// `eprintln!` that never panics (a closed stderr is ignored).
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::cli::err_line(format_args!($($arg)*))
    };
}

pub mod bench_env;
pub mod bench_physics;
pub mod bench_train;
pub mod conformance;
pub mod env_rollout;
pub mod eval;
pub mod model;
pub mod ranks;
pub mod record;
pub mod replay;
pub mod seeds;
pub mod sweep;
pub mod tradeoff;
pub mod train;
pub mod wallclock;

use anyhow::{bail, Context};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::LazyLock;
use std::time::Instant;

/// Set when an output file is `-`: human-readable text then goes to stderr.
static STDOUT_TAKEN: AtomicBool = AtomicBool::new(false);

/// One line of human-readable output (see [`outln!`]).
pub fn out_line(args: std::fmt::Arguments<'_>) {
    out_part(format_args!("{args}\n"));
}

/// Human-readable output without a newline (see [`outp!`]).
pub fn out_part(args: std::fmt::Arguments<'_>) {
    if STDOUT_TAKEN.load(Ordering::Relaxed) {
        err_part(args);
    } else {
        let mut out = std::io::stdout().lock();
        let _ = out.write_fmt(args).and_then(|()| out.flush());
    }
}

/// One line on stderr (see [`errln!`]).
pub fn err_line(args: std::fmt::Arguments<'_>) {
    err_part(format_args!("{args}\n"));
}

/// Text on stderr without a newline (see [`errp!`]).
pub fn err_part(args: std::fmt::Arguments<'_>) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.flush());
}

/// Writes machine-readable bytes to stdout (for `--json -` and the JSON
/// reports); a closed stdout is ignored.
pub fn write_stdout(bytes: &[u8]) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(bytes).and_then(|()| out.flush());
}

/// Whether `path` means stdout (`-`, or `/dev/stdout` spelled out).
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-" || path.as_os_str() == "/dev/stdout"
}

/// Writes an output file: `-` is stdout, an existing non-regular file
/// (`/dev/null`, a FIFO) is written in place, a regular file atomically.
pub fn write_output(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if is_stdout(path) {
        write_stdout(bytes);
        return Ok(());
    }
    horde_lab::write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// What identifies a file: the canonical path of an existing file (links
/// resolved), else the canonical directory joined with the file name.
fn identity(path: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(path) {
        return c;
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(dir), path.file_name()) {
        (Ok(d), Some(n)) => d.join(n),
        _ => path.to_path_buf(),
    }
}

/// Checks, before any work, the output files of a command (flag, path) and
/// its input files: each output's directory exists and takes files, no
/// output is a directory, and no two outputs, nor an output and an input, are
/// the same file (a `-` output is stdout, at most one). `same_ok` lists
/// (output flag, input flag) pairs that may name the same file (`--save`
/// onto the `--resume` checkpoint).
pub fn check_paths(
    outputs: &[(&str, Option<&Path>)],
    inputs: &[(&str, Option<&Path>)],
    same_ok: &[(&str, &str)],
) -> anyhow::Result<()> {
    let outputs: Vec<(&str, &Path)> = outputs
        .iter()
        .filter_map(|(f, p)| p.map(|p| (*f, p)))
        .collect();
    let inputs: Vec<(&str, &Path)> = inputs
        .iter()
        .filter_map(|(f, p)| p.map(|p| (*f, p)))
        .collect();
    let stdout: Vec<&str> = outputs
        .iter()
        .filter(|(_, p)| is_stdout(p))
        .map(|(f, _)| *f)
        .collect();
    if stdout.len() > 1 {
        bail!(
            "{} all name stdout (-): at most one output can go there",
            stdout.join(" and ")
        );
    }
    for &(flag, path) in &outputs {
        if is_stdout(path) {
            continue;
        }
        if path.as_os_str().is_empty() {
            bail!("{flag}: the path is empty");
        }
        let meta = std::fs::metadata(path).ok();
        if meta.as_ref().is_some_and(|m| m.is_dir()) {
            bail!("{flag} {}: is a directory, not a file", path.display());
        }
        if meta.as_ref().is_some_and(|m| !m.is_file()) {
            continue; // a device or FIFO, written in place
        }
        let Some(name) = path.file_name() else {
            bail!("{flag} {}: not a file name", path.display());
        };
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        match std::fs::metadata(dir) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => bail!(
                "{flag} {}: {} is not a directory",
                path.display(),
                dir.display()
            ),
            Err(_) => bail!(
                "{flag} {}: directory {} does not exist",
                path.display(),
                dir.display()
            ),
        }
        // The directory must take a new file (the atomic write's temp file).
        let probe = dir.join(format!(
            ".{}.probe.{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        match std::fs::File::create(&probe) {
            Ok(_) => {
                let _ = std::fs::remove_file(&probe);
            }
            Err(e) => bail!(
                "{flag} {}: cannot create files in {}: {e}",
                path.display(),
                dir.display()
            ),
        }
    }
    let ids: Vec<(&str, &Path, PathBuf, bool)> = outputs
        .iter()
        .filter(|(_, p)| !is_stdout(p))
        .map(|&(f, p)| (f, p, identity(p), true))
        .chain(inputs.iter().map(|&(f, p)| (f, p, identity(p), false)))
        .collect();
    for (i, a) in ids.iter().enumerate() {
        for b in &ids[i + 1..] {
            if a.2 != b.2 || !(a.3 || b.3) {
                continue;
            }
            // Two uses of one device (/dev/null) are harmless.
            if std::fs::metadata(a.1).is_ok_and(|m| !m.is_file()) {
                continue;
            }
            if same_ok.contains(&(a.0, b.0)) || same_ok.contains(&(b.0, a.0)) {
                continue;
            }
            let (what_a, what_b) = (
                if a.3 { "output" } else { "input" },
                if b.3 { "output" } else { "input" },
            );
            bail!(
                "{} {} ({what_a}) and {} {} ({what_b}) are the same file: give each output its own path",
                a.0,
                a.1.display(),
                b.0,
                b.1.display()
            );
        }
    }
    if !stdout.is_empty() {
        STDOUT_TAKEN.store(true, Ordering::Relaxed);
    }
    Ok(())
}

/// A run stopped by Ctrl-C / SIGTERM after writing what it was asked to:
/// `main` prints the message and exits with 130.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// Seconds above which a bench size or the first training iteration warns
/// with an estimate (`HORDE_SLOW_SECS`, default 3).
pub fn slow_secs() -> f64 {
    std::env::var("HORDE_SLOW_SECS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .unwrap_or(3.0)
}

/// The process start (forced first thing in `main`), for wall-clock figures.
pub static START: LazyLock<Instant> = LazyLock::new(Instant::now);

/// A rayon pool with `threads` workers (all cores if `None`); work inside it
/// is split in fixed chunks, so results do not depend on this number.
pub fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    if threads == Some(0) {
        anyhow::bail!("--threads must be at least 1");
    }
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t);
    }
    Ok(b.build()?)
}
