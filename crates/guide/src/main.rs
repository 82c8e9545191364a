//! `horde-guide render` rewrites docs/guide/*.md from the source and the
//! measurement files; `horde-guide check` says what is out of date (exit 1).

use anyhow::{anyhow, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "horde-guide",
    about = "Renders and checks horde's guide (docs/guide)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The repository root (default: the nearest directory above the current
    /// one that holds docs/guide and a Cargo.toml, else this workspace).
    #[arg(long, global = true)]
    root: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Fill every panel, figure, table and colophon and rewrite the chapters
    /// that change (atomically); writes nothing if anything cannot be resolved.
    Render,
    /// Report every panel, fingerprint, figure or region marker that is out
    /// of date or broken, naming chapter, panel and region; exit 1 if any.
    Check,
    /// List the files the check reads, one per line.
    Inputs,
}

fn root(cli: &Cli) -> Result<PathBuf> {
    if let Some(r) = &cli.root {
        return Ok(r.clone());
    }
    let cwd = std::env::current_dir()?;
    if let Some(r) = horde_guide::find_root(&cwd) {
        return Ok(r);
    }
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    horde_guide::find_root(&here).ok_or_else(|| {
        anyhow!(
            "cannot find the repository root (a directory with docs/guide and Cargo.toml) \
             above {}; pass --root",
            cwd.display()
        )
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let root = match root(&cli) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match cli.command {
        Command::Render => match horde_guide::render(&root) {
            Ok(changed) if changed.is_empty() => {
                println!("the guide is up to date");
                ExitCode::SUCCESS
            }
            Ok(changed) => {
                for c in changed {
                    println!("rendered {c}");
                }
                ExitCode::SUCCESS
            }
            Err(p) => {
                eprintln!("{p}");
                eprintln!("error: nothing was written ({} problems)", p.0.len());
                ExitCode::FAILURE
            }
        },
        Command::Check => match horde_guide::check(&root) {
            Ok(()) => {
                println!("the guide matches the source and the measurement files");
                ExitCode::SUCCESS
            }
            Err(p) => {
                eprintln!("{p}");
                eprintln!("error: the guide is out of date ({} problems)", p.0.len());
                ExitCode::FAILURE
            }
        },
        Command::Inputs => match horde_guide::inputs(&root) {
            Ok(files) => {
                for f in files {
                    println!("{f}");
                }
                ExitCode::SUCCESS
            }
            Err(p) => {
                eprintln!("{p}");
                ExitCode::FAILURE
            }
        },
    }
}
