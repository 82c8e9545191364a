//! `horde conformance`: replays a MuJoCo conformance fixture (all cases as
//! one batch) through the batched engine and reports the scaled errors of
//! tests/data/conformance/README.md.

use anyhow::Context;
use horde_physics::conformance::{replay, Fixture, Report};
use horde_physics::conformance_v2::{is_v2, replay_v2, FixtureV2, ReportV2};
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
    /// Format-2 tolerances `qpos,qvel,qacc` for the one-step errors (the
    /// snapshots' efc_force and qacc use the qacc bound); the exit status is
    /// 1 when a figure is above them, or when a snapshot's number of
    /// constraint rows differs from MuJoCo's. Default: 10x the fixtures'
    /// "converged vs default" figure with floors 1e-10 (qpos, qvel) and
    /// 1e-8 (qacc) in f64; 1e-5, 1e-4, 1e-2 in f32.
    #[arg(long, value_delimiter = ',')]
    pub tol: Option<Vec<f64>>,
}

/// The fixtures README's "converged vs default" figures (qpos, qvel, qacc)
/// per model, MuJoCo 4.0.1.
const CONVERGED: &[(&str, [f64; 3])] = &[
    ("limits_arm", [3.3e-11, 5.0e-10, 9.9e-07]),
    ("inverted_pendulum", [3.4e-09, 1.4e-07, 2.3e-07]),
    ("inverted_double_pendulum", [4.4e-10, 2.1e-08, 1.0e-07]),
    ("reacher", [0.0, 9.9e-17, 1.9e-16]),
    ("ball_chain", [0.0, 0.0, 0.0]),
    ("ball_limits", [1.2e-16, 4.2e-15, 2.8e-16]),
    ("half_cheetah", [5.9e-16, 3.9e-15, 3.5e-16]),
    ("hopper", [1.1e-17, 1.3e-16, 1.0e-15]),
    ("walker2d_v5", [1.3e-16, 2.0e-15, 7.8e-15]),
    ("ant", [1.7e-16, 1.6e-16, 2.5e-16]),
    ("drop_scene", [5.7e-09, 1.5e-07, 2.6e-07]),
];

/// The default format-2 tolerances for a model and precision.
pub fn default_tol(model: &str, f32: bool) -> [f64; 3] {
    if f32 {
        return [1e-5, 1e-4, 1e-2];
    }
    let c = CONVERGED
        .iter()
        .find(|(n, _)| *n == model)
        .map_or([0.0; 3], |(_, c)| *c);
    [
        (10.0 * c[0]).max(1e-10),
        (10.0 * c[1]).max(1e-10),
        (10.0 * c[2]).max(1e-8),
    ]
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.fixture)
        .with_context(|| format!("cannot read fixture {}", args.fixture.display()))?;
    if is_v2(&text) {
        return run_v2(&args, &text);
    }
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
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        print_table(&args, &fixture, &report);
    }
    Ok(())
}

fn print_table(args: &Args, f: &Fixture, r: &Report) {
    outln!(
        "{} on {} ({}): {} cases x {} steps, one batch",
        args.fixture.display(),
        args.model.display(),
        r.precision,
        r.cases,
        r.steps
    );
    outln!("scaled error = |error| / max(1, max |reference|), max over cases");
    let i = &r.initial;
    outln!("initial state (forward at qpos0, qvel0, ctrl[0]):");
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
        outln!("  {k:<15} {v:.3e}");
    }
    let n100 = f.nsteps.min(100);
    outln!("trajectory      steps 1-{n100:<6} steps 1-{}", f.nsteps);
    let (a, b) = (&r.max_scaled_error_100, &r.max_scaled_error);
    for (k, x, y) in [
        ("qpos", a.qpos, b.qpos),
        ("qvel", a.qvel, b.qvel),
        ("qacc", a.qacc, b.qacc),
    ] {
        outln!("  {k:<13} {x:<14.3e} {y:.3e}");
    }
}

fn run_v2(args: &Args, text: &str) -> anyhow::Result<()> {
    let fixture = FixtureV2::parse(text)
        .with_context(|| format!("cannot load fixture {}", args.fixture.display()))?;
    let model = horde_mjcf::load_file(&args.model)
        .with_context(|| format!("cannot compile model {}", args.model.display()))?;
    let f32 = args.precision == Precision::F32;
    let tol = match &args.tol {
        Some(t) if t.len() == 3 && t.iter().all(|x| *x >= 0.0) => [t[0], t[1], t[2]],
        Some(t) => anyhow::bail!(
            "--tol takes three non-negative numbers qpos,qvel,qacc (got {} values: {t:?})",
            t.len()
        ),
        None => default_tol(&fixture.model, f32),
    };
    let report = if f32 {
        replay_v2::<F32x16>(&model, &fixture)
    } else {
        replay_v2::<F64x8>(&model, &fixture)
    }
    .with_context(|| {
        format!(
            "cannot replay {} on {}",
            args.fixture.display(),
            args.model.display()
        )
    })?;
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        print_table_v2(args, &report, tol);
    }
    let failures = failures_v2(&report, tol, f32);
    if !failures.is_empty() {
        anyhow::bail!(
            "{} is beyond tolerance: {}",
            args.fixture.display(),
            failures.join("; ")
        );
    }
    Ok(())
}

/// What of a format-2 report is beyond `tol` (qpos, qvel, qacc).
pub fn failures_v2(r: &ReportV2, tol: [f64; 3], f32: bool) -> Vec<String> {
    let mut out = Vec::new();
    let o = &r.one_step;
    for (k, v, t) in [
        ("one-step qpos", o.qpos, tol[0]),
        ("one-step qvel", o.qvel, tol[1]),
        ("one-step qacc", o.qacc, tol[2]),
    ] {
        if v.is_nan() || v > t {
            out.push(format!("{k} {v:.3e} > {t:.1e}"));
        }
    }
    let s = &r.snapshots;
    if !f32 && (s.nefc_mismatch > 0 || s.ncon_mismatch > 0) {
        out.push(format!(
            "{} snapshots with another number of rows, {} with another number of contacts",
            s.nefc_mismatch, s.ncon_mismatch
        ));
    }
    if !f32 && s.contact_unmatched > 0 {
        out.push(format!(
            "{} MuJoCo contacts without a contact of the same geom pair",
            s.contact_unmatched
        ));
    }
    out
}

fn print_table_v2(args: &Args, r: &ReportV2, tol: [f64; 3]) {
    outln!(
        "{} on {} ({}): format 2, {} cases x {} steps",
        args.fixture.display(),
        args.model.display(),
        r.precision,
        r.cases,
        r.steps
    );
    outln!("scaled error = |error| / max(1, max |reference|), max over cases and steps");
    let (o, t) = (&r.one_step, &r.trajectory.max_scaled_error_50);
    outln!("               one step   (tolerance)   free rollout, steps 1-50");
    for (k, a, tl, b) in [
        ("qpos", o.qpos, tol[0], t.qpos),
        ("qvel", o.qvel, tol[1], t.qvel),
        ("qacc", o.qacc, tol[2], t.qacc),
    ] {
        outln!("  {k:<11} {a:<10.3e} ({tl:<9.1e})   {b:.3e}");
    }
    let s = &r.snapshots;
    outln!(
        "snapshots: {} (nefc mismatch {}, ncon mismatch {}, row ids mismatch {}, state mismatch {})",
        s.count, s.nefc_mismatch, s.ncon_mismatch, s.efc_id_mismatch, s.efc_state_mismatch
    );
    outln!(
        "  contacts by geom pair: unmatched {}  dist {:.3e}  pos {:.3e}  normal {:.3e}  tangents {:.3e}  geom frames {:.3e}",
        s.contact_unmatched,
        s.max_contact_dist_error,
        s.max_contact_pos_error,
        s.max_contact_normal_error,
        s.max_contact_tangent_error,
        s.max_geom_frame_error
    );
    outln!(
        "  efc_force {:.3e}  qacc {:.3e}  qacc_smooth {:.3e}  efc_pos {:.3e}  efc_D {:.3e}  efc_R {:.3e}  efc_aref {:.3e}  qfrc_constraint {:.3e}",
        s.max_efc_force_error,
        s.max_qacc_error,
        s.max_qacc_smooth_error,
        s.max_efc_pos_error,
        s.max_efc_D_error,
        s.max_efc_R_error,
        s.max_efc_aref_error,
        s.max_qfrc_constraint_error
    );
    outln!(
        "solver iterations per step: mean {:.2}, max {}",
        r.solver_iterations.mean,
        r.solver_iterations.max
    );
}
