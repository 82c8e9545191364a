//! `horde conformance`: replays a MuJoCo conformance fixture (all cases as
//! one batch) through the batched engine and reports the scaled errors of
//! tests/data/conformance/README.md.

use anyhow::Context;
use horde_physics::conformance::{replay, Fixture, Report};
use horde_physics::{F32x16, F64x8};
use std::path::PathBuf;

/// Float precision of the replay.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// f64 lanes (F64x8)
    F64,
    /// f32 lanes (F32x16)
    F32,
}

/// Replay a conformance fixture and report errors against MuJoCo.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The fixture (e.g. tests/data/conformance/cartpole.json).
    pub fixture: PathBuf,
    /// The MJCF model the fixture was made from (e.g. assets/models/cartpole.xml).
    #[arg(long)]
    pub model: PathBuf,
    /// Precision of the engine.
    #[arg(long, value_enum, default_value = "f64")]
    pub precision: Precision,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.fixture)
        .with_context(|| format!("cannot read fixture {}", args.fixture.display()))?;
    let fixture = Fixture::parse(&text)
        .with_context(|| format!("cannot load fixture {}", args.fixture.display()))?;
    let model = horde_mjcf::load_file(&args.model)
        .with_context(|| format!("cannot compile model {}", args.model.display()))?;
    let report = match args.precision {
        Precision::F64 => replay::<F64x8>(&model, &fixture),
        Precision::F32 => replay::<F32x16>(&model, &fixture),
    }
    .with_context(|| {
        format!(
            "cannot replay {} on {}",
            args.fixture.display(),
            args.model.display()
        )
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_table(&args, &fixture, &report);
    }
    Ok(())
}

fn print_table(args: &Args, f: &Fixture, r: &Report) {
    println!(
        "{} on {} ({}): {} cases x {} steps, one batch",
        args.fixture.display(),
        args.model.display(),
        r.precision,
        r.cases,
        r.steps
    );
    println!("scaled error = |error| / max(1, max |reference|), max over cases");
    let i = &r.initial;
    println!("initial state (forward at qpos0, qvel0, ctrl[0]):");
    for (k, v) in [
        ("M", i.M),
        ("qfrc_bias", i.qfrc_bias),
        ("qfrc_passive", i.qfrc_passive),
        ("qfrc_actuator", i.qfrc_actuator),
        ("actuator_force", i.actuator_force),
        ("qacc_init", i.qacc_init),
        ("xpos", i.xpos),
        ("xquat", i.xquat),
        ("xipos", i.xipos),
    ] {
        println!("  {k:<15} {v:.3e}");
    }
    let n100 = f.nsteps.min(100);
    println!("trajectory      steps 1-{n100:<6} steps 1-{}", f.nsteps);
    let (a, b) = (&r.max_scaled_error_100, &r.max_scaled_error);
    for (k, x, y) in [
        ("qpos", a.qpos, b.qpos),
        ("qvel", a.qvel, b.qvel),
        ("qacc", a.qacc, b.qacc),
    ] {
        println!("  {k:<13} {x:<14.3e} {y:.3e}");
    }
}
