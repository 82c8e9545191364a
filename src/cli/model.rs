//! `horde model info`: compile an MJCF file and print the model, either as
//! a short summary or as JSON with the keys of the conformance fixtures'
//! `static` section.

use horde_mjcf::Model;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

/// Arguments of `horde model info`.
#[derive(clap::Args)]
pub struct InfoArgs {
    /// The MJCF (MuJoCo XML) file to compile.
    pub path: PathBuf,
    /// Print JSON with exactly the keys and meanings of the conformance
    /// fixtures' `static` section (world body excluded from `bodies`), plus
    /// `nq nv nu nbody timestep gravity` (`nbody` counts the world).
    #[arg(long)]
    pub json: bool,
}

/// Compile `args.path` and print it; a bad file is an error naming file,
/// line, element and attribute.
pub fn run_info(args: InfoArgs) -> anyhow::Result<()> {
    let (model, report) = horde_mjcf::load_file_report(&args.path)?;
    let text = if args.json {
        let mut v = info_json(&model);
        v["ignored"] = report
            .ignored
            .iter()
            .map(|i| json!({"element": i.element, "line": i.line, "what": i.what}))
            .collect();
        v["simulated"] = match model.check_supported() {
            Ok(()) => Value::Bool(true),
            Err(e) => Value::String(e.to_string()),
        };
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let mut s = summary(&model, &args.path.display().to_string());
        if !report.ignored.is_empty() {
            let _ = writeln!(s, "ignored (no effect on dynamics):");
            for i in &report.ignored {
                let _ = writeln!(s, "  line {:<5} <{}> {}", i.line, i.element, i.what);
            }
        }
        if let Err(e) = model.check_supported() {
            let _ = writeln!(s, "not simulated yet: {e}");
        }
        s
    };
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        // a closed pipe (`horde model info x.xml | head`) is not an error
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

/// The fixtures' `static` section for `m`, plus the sizes and options.
pub fn info_json(m: &Model) -> Value {
    let bodies: Vec<Value> = (1..m.nbody)
        .map(|i| {
            json!({
                "id": i,
                "name": m.body_name[i],
                "parentid": m.body_parentid[i],
                "mass": m.body_mass[i],
                "inertia": m.body_inertia[i],
                "ipos": m.body_ipos[i],
                "iquat": m.body_iquat[i],
                "pos": m.body_pos[i],
                "quat": m.body_quat[i],
                "inertia_tensor": horde_mjcf::inertia_tensor(&m.body_iquat[i], &m.body_inertia[i]),
            })
        })
        .collect();
    let joints: Vec<Value> = (0..m.njnt)
        .map(|j| {
            json!({
                "id": j,
                "name": m.jnt_name[j],
                "type": m.jnt_type[j].as_str(),
                "bodyid": m.jnt_bodyid[j],
                "qposadr": m.jnt_qposadr[j],
                "dofadr": m.jnt_dofadr[j],
                "pos": m.jnt_pos[j],
                "axis": m.jnt_axis[j],
                "limited": m.jnt_limited[j],
                "range": m.jnt_range[j],
                "margin": m.jnt_margin[j],
                "solref": m.jnt_solref[j],
                "solimp": m.jnt_solimp[j],
                "stiffness": m.jnt_stiffness[j],
            })
        })
        .collect();
    json!({
        "nq": m.nq,
        "nv": m.nv,
        "nu": m.nu,
        "nbody": m.nbody,
        "timestep": m.opt.timestep,
        "gravity": m.opt.gravity,
        "world_body_included": false,
        "bodies": bodies,
        "joints": joints,
        "dof_armature": m.dof_armature,
        "dof_damping": m.dof_damping,
        "dof_frictionloss": m.dof_frictionloss,
        "qpos0": m.qpos0,
        "qpos_spring": m.qpos_spring,
        "option": {
            "integrator": m.opt.integrator.as_str(),
            "iterations": m.opt.iterations,
            "tolerance": m.opt.tolerance,
            "ls_iterations": m.opt.ls_iterations,
            "ls_tolerance": m.opt.ls_tolerance,
            "impratio": m.opt.impratio,
            "disableflags": m.opt.disableflags,
        },
        "actuator_gear": m.actuator_gear,
        "actuator_ctrlrange": m.actuator_ctrlrange,
        "actuator_ctrllimited": m.actuator_ctrllimited,
        "actuator_trnid": m.actuator_trnid,
    })
}

/// A short human-readable description of `m`.
fn summary(m: &Model, path: &str) -> String {
    let mut s = String::new();
    let name = if m.name.is_empty() {
        "(unnamed)"
    } else {
        &m.name
    };
    let _ = writeln!(s, "model {name} ({path})");
    let _ = writeln!(
        s,
        "  nq {}  nv {}  nu {}  nbody {} (world included)  ngeom {}",
        m.nq, m.nv, m.nu, m.nbody, m.ngeom
    );
    let _ = writeln!(
        s,
        "  timestep {}  gravity {:?}  integrator {}  eulerdamp {}  solver Newton (iterations {}, tolerance {})",
        m.opt.timestep,
        m.opt.gravity,
        m.opt.integrator.as_str(),
        m.opt.eulerdamp,
        m.opt.iterations,
        m.opt.tolerance
    );
    let _ = writeln!(s, "bodies:");
    for i in 1..m.nbody {
        let joints: Vec<String> = (0..m.body_jntnum[i])
            .map(|k| {
                let j = m.body_jntadr[i] + k;
                format!("{} ({})", m.jnt_name[j], m.jnt_type[j].as_str())
            })
            .collect();
        let _ = writeln!(
            s,
            "  {i} {:<12} parent {}  mass {:.6}  com {:?}  joints: {}",
            m.body_name[i],
            m.body_parentid[i],
            m.body_mass[i],
            m.body_ipos[i],
            if joints.is_empty() {
                "none (welded)".to_string()
            } else {
                joints.join(", ")
            }
        );
    }
    if m.nu > 0 {
        let _ = writeln!(s, "actuators:");
        for a in 0..m.nu {
            let _ = writeln!(
                s,
                "  {a} {:<12} motor on joint {}  gear {}  ctrlrange {:?}{}",
                m.actuator_name[a],
                m.jnt_name[m.actuator_trnid[a]],
                m.actuator_gear[a],
                m.actuator_ctrlrange[a],
                if m.actuator_ctrllimited[a] {
                    " (clamped)"
                } else {
                    ""
                }
            );
        }
    }
    s
}
