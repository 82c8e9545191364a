//! Every MuJoCo 4.0.1 fixture's `static` section (compiler output) against
//! the model horde compiles from the same XML, to 1e-12 relative.

use horde_mjcf::{inertia_tensor, load_file, Model};
use serde_json::Value;
use std::path::{Path, PathBuf};

const TOL: f64 = 1e-12;

fn data_dir() -> PathBuf {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/conformance"
    ))
    .to_path_buf()
}

fn models_dir() -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/models")).to_path_buf()
}

fn fixtures() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .expect("conformance data directory")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    assert!(v.len() >= 4, "expected the 4 fixtures, found {v:?}");
    v
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

/// `|a - b| <= TOL * max(|a|, |b|, scale)`: relative, with `scale` (the
/// magnitude of the quantity as a whole) as the floor, so that entries that
/// are roundoff-sized in MuJoCo (e.g. 1e-18 off-diagonals of a rotated
/// tensor) compare against the tensor's size rather than their own.
fn check(what: &str, got: &[f64], want: &[f64], scale: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = TOL * g.abs().max(w.abs()).max(scale);
        assert!(
            (g - w).abs() <= tol,
            "{what}[{k}]: got {g:e}, want {w:e} (diff {:e})\n got  {got:?}\n want {want:?}",
            g - w
        );
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn check_fixture(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let fx: Value = serde_json::from_str(&text).unwrap();
    let name = fx["model"].as_str().unwrap();
    let m: Model = load_file(&models_dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let st = &fx["static"];
    let ctx = |s: &str| format!("{name}: {s}");

    assert_eq!(m.nq as u64, fx["nq"].as_u64().unwrap(), "{name} nq");
    assert_eq!(m.nv as u64, fx["nv"].as_u64().unwrap(), "{name} nv");
    assert_eq!(m.nu as u64, fx["nu"].as_u64().unwrap(), "{name} nu");
    assert_eq!(
        m.nbody as u64,
        fx["nbody"].as_u64().unwrap(),
        "{name} nbody"
    );
    check(
        &ctx("timestep"),
        &[m.opt.timestep],
        &[f(&fx["timestep"])],
        0.0,
    );
    check(
        &ctx("gravity"),
        &m.opt.gravity,
        &vec_of(&fx["gravity"]),
        1.0,
    );
    assert_eq!(m.opt.eulerdamp, fx["eulerdamp"].as_bool().unwrap());
    assert_eq!(st["world_body_included"], Value::Bool(false));

    check_bodies(name, &m, st);

    let joints = st["joints"].as_array().unwrap();
    assert_eq!(joints.len(), m.njnt, "{name}: joints");
    for j in joints {
        let id = j["id"].as_u64().unwrap() as usize;
        let jn = j["name"].as_str().unwrap();
        let c = |s: &str| format!("{name} joint {jn}: {s}");
        assert_eq!(m.jnt_name[id], jn);
        assert_eq!(m.jnt_type[id].as_str(), j["type"].as_str().unwrap());
        assert_eq!(m.jnt_bodyid[id] as u64, j["bodyid"].as_u64().unwrap());
        assert_eq!(m.jnt_qposadr[id] as u64, j["qposadr"].as_u64().unwrap());
        assert_eq!(m.jnt_dofadr[id] as u64, j["dofadr"].as_u64().unwrap());
        let pos = vec_of(&j["pos"]);
        check(&c("pos"), &m.jnt_pos[id], &pos, max_abs(&pos));
        check(&c("axis"), &m.jnt_axis[id], &vec_of(&j["axis"]), 1.0);
    }

    check_dofs_and_actuators(name, &m, st);

    // every dof of these models is the single dof of its joint
    for d in 0..m.nv {
        assert_eq!(m.dof_jntid[d], d);
        assert_eq!(m.dof_bodyid[d], m.jnt_bodyid[d]);
    }
}

/// Format 1 and 2: the per-body section.
fn check_bodies(name: &str, m: &Model, st: &Value) {
    let bodies = st["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), m.nbody - 1, "{name}: bodies (world excluded)");
    for b in bodies {
        let id = b["id"].as_u64().unwrap() as usize;
        let bn = b["name"].as_str().unwrap();
        let c = |s: &str| format!("{name} body {bn}: {s}");
        assert_eq!(m.body_name[id], bn);
        assert_eq!(m.body_parentid[id] as u64, b["parentid"].as_u64().unwrap());
        check(&c("mass"), &[m.body_mass[id]], &[f(&b["mass"])], 0.0);
        let ipos = vec_of(&b["ipos"]);
        check(&c("ipos"), &m.body_ipos[id], &ipos, max_abs(&ipos));
        let pos = vec_of(&b["pos"]);
        check(&c("pos"), &m.body_pos[id], &pos, max_abs(&pos));
        check(&c("quat"), &m.body_quat[id], &vec_of(&b["quat"]), 1.0);

        // inertia: tensor (frame independent) and sorted principal moments
        let want_t: Vec<f64> = b["inertia_tensor"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(vec_of)
            .collect();
        let got_t: Vec<f64> = inertia_tensor(&m.body_iquat[id], &m.body_inertia[id])
            .iter()
            .flatten()
            .copied()
            .collect();
        check(&c("inertia_tensor"), &got_t, &want_t, max_abs(&want_t));
        let mut got_i = m.body_inertia[id].to_vec();
        let mut want_i = vec_of(&b["inertia"]);
        got_i.sort_by(f64::total_cmp);
        want_i.sort_by(f64::total_cmp);
        check(&c("sorted inertia"), &got_i, &want_i, max_abs(&want_i));

        // horde copies MuJoCo's conventions for the principal frame too, so
        // iquat and the moment order match as well (up to the quaternion's
        // sign, which does not change the frame)
        let want_q = vec_of(&b["iquat"]);
        let got_q = m.body_iquat[id];
        let sign = if got_q[0] * want_q[0]
            + got_q[1] * want_q[1]
            + got_q[2] * want_q[2]
            + got_q[3] * want_q[3]
            < 0.0
        {
            -1.0
        } else {
            1.0
        };
        let got_q: Vec<f64> = got_q.iter().map(|x| sign * x).collect();
        check(&c("iquat"), &got_q, &want_q, 1.0);
        check(
            &c("inertia (MuJoCo order)"),
            &m.body_inertia[id],
            &vec_of(&b["inertia"]),
            max_abs(&want_i),
        );
    }
}

/// Format 1 and 2: dof armature and damping, and the actuators.
fn check_dofs_and_actuators(name: &str, m: &Model, st: &Value) {
    let ctx = |s: &str| format!("{name}: {s}");
    let arm = vec_of(&st["dof_armature"]);
    check(&ctx("dof_armature"), &m.dof_armature, &arm, 0.0);
    let damp = vec_of(&st["dof_damping"]);
    check(&ctx("dof_damping"), &m.dof_damping, &damp, 0.0);
    check(
        &ctx("actuator_gear"),
        &m.actuator_gear,
        &vec_of(&st["actuator_gear"]),
        0.0,
    );
    let want_cr: Vec<f64> = st["actuator_ctrlrange"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(vec_of)
        .collect();
    let got_cr: Vec<f64> = m.actuator_ctrlrange.iter().flatten().copied().collect();
    check(&ctx("actuator_ctrlrange"), &got_cr, &want_cr, 0.0);
    let want_cl: Vec<bool> = st["actuator_ctrllimited"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_bool().unwrap())
        .collect();
    assert_eq!(
        m.actuator_ctrllimited, want_cl,
        "{name}: actuator_ctrllimited"
    );
    let want_trn: Vec<usize> = st["actuator_trnid"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(m.actuator_trnid, want_trn, "{name}: actuator_trnid");
}

#[test]
fn every_fixture_static_section_matches() {
    for p in fixtures() {
        check_fixture(&p);
    }
}

#[test]
fn cartpole_tree_fields() {
    let m = load_file(&models_dir().join("cartpole.xml")).unwrap();
    assert_eq!(m.body_name, ["world", "cart", "pole"]);
    assert_eq!(m.body_parentid, [0, 0, 1]);
    assert_eq!(m.body_rootid, [0, 1, 1]);
    assert_eq!(m.body_weldid, [0, 1, 2]);
    assert_eq!(m.body_jntnum, [0, 1, 1]);
    assert_eq!(m.body_jntadr[1..], [0, 1]);
    assert_eq!(m.body_dofnum, [0, 1, 1]);
    assert_eq!(m.body_dofadr[1..], [0, 1]);
    assert_eq!(m.dof_parentid, [None, Some(0)]);
    assert_eq!(m.qpos0, [0.0, 0.0]);
    assert_eq!(m.qpos_spring, [0.0, 0.0]);
    assert_eq!(m.jnt_stiffness, [0.0, 0.0]);
    assert_eq!(m.jnt_limited, [false, false]);
    assert_eq!(m.ngeom, 2);
    assert_eq!(m.geom_bodyid, [1, 2]);
    assert_eq!(m.geom_name, ["cart", "pole"]);
    assert_eq!(m.geom_size[0], [0.2, 0.15, 0.1]);
    assert_eq!(m.geom_size[1], [0.045, 0.5, 0.0]);
    assert_eq!(m.geom_pos[1], [0.0, 0.0, 0.5]);
    assert_eq!(m.geom_contype, [0, 0]);
    assert_eq!(m.geom_conaffinity, [0, 0]);
    assert_eq!(m.actuator_name, ["slide"]);
    // the world body: no mass, frame at the origin
    assert_eq!(m.body_mass[0], 0.0);
    assert_eq!(m.body_ipos[0], [0.0; 3]);
    assert_eq!(m.body_iquat[0], [1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn cartpole_double_dof_chain() {
    let m = load_file(&models_dir().join("cartpole_double.xml")).unwrap();
    assert_eq!(m.dof_parentid, [None, Some(0), Some(1)]);
    assert_eq!(m.body_rootid, [0, 1, 1, 1]);
    assert_eq!(m.body_weldid, [0, 1, 2, 3]);
}

// ------------------------------------------------------------ format 2 --

/// The format-2 fixtures shipped with the repository (full files) and the
/// `option` + `static` sections extracted from those that are not (the
/// contact models' fixtures are too big to ship; see
/// `tests/data/static_v2/README.md`).
fn fixtures_v2() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for dir in [
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/conformance_v2"
        ))
        .to_path_buf(),
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/static_v2")).to_path_buf(),
    ] {
        let mut here: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        here.sort();
        v.extend(here);
    }
    let names: Vec<String> = v
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "limits_arm",
        "ball_chain",
        "inverted_pendulum",
        "inverted_double_pendulum",
        "reacher",
        "half_cheetah",
        "hopper",
        "walker2d_v5",
        "ant",
        "drop_scene",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "missing fixture {want}: {names:?}"
        );
    }
    v
}

fn u64s(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not an integer: {v}"))
}

/// Quaternions compare up to sign.
fn check_quat(what: &str, got: &[f64; 4], want: &[f64]) {
    let dot: f64 = got.iter().zip(want).map(|(a, b)| a * b).sum();
    let sign = if dot < 0.0 { -1.0 } else { 1.0 };
    let got: Vec<f64> = got.iter().map(|x| sign * x).collect();
    check(what, &got, want, 1.0);
}

fn check_fixture_v2(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let fx: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(fx["format_version"], 2);
    let name = fx["model"].as_str().unwrap();
    let m: Model = load_file(&models_dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let st = &fx["static"];
    let ctx = |s: &str| format!("{name}: {s}");

    assert_eq!(m.nq as u64, u64s(&fx["nq"]), "{name} nq");
    assert_eq!(m.nv as u64, u64s(&fx["nv"]), "{name} nv");
    assert_eq!(m.nu as u64, u64s(&fx["nu"]), "{name} nu");
    assert_eq!(m.nbody as u64, u64s(&fx["nbody"]), "{name} nbody");
    assert_eq!(m.ngeom as u64, u64s(&fx["ngeom"]), "{name} ngeom");

    // ---- option ----
    let o = &fx["option"];
    let opt = &m.opt;
    check(&ctx("timestep"), &[opt.timestep], &[f(&o["timestep"])], 0.0);
    check(&ctx("gravity"), &opt.gravity, &vec_of(&o["gravity"]), 1.0);
    let integrator = match opt.integrator {
        horde_physics::Integrator::Euler => "EULER",
        horde_physics::Integrator::Rk4 => "RK4",
    };
    assert_eq!(integrator, o["integrator"], "{name} integrator");
    let cone = match opt.cone {
        horde_physics::Cone::Pyramidal => "PYRAMIDAL",
        horde_physics::Cone::Elliptic => "ELLIPTIC",
    };
    assert_eq!(cone, o["cone"], "{name} cone");
    assert_eq!(o["solver"], "NEWTON", "{name} solver");
    assert_eq!(opt.iterations as u64, u64s(&o["iterations"]), "{name}");
    assert_eq!(
        opt.ls_iterations as u64,
        u64s(&o["ls_iterations"]),
        "{name}"
    );
    check(
        &ctx("tolerance"),
        &[opt.tolerance],
        &[f(&o["tolerance"])],
        0.0,
    );
    check(
        &ctx("ls_tolerance"),
        &[opt.ls_tolerance],
        &[f(&o["ls_tolerance"])],
        0.0,
    );
    check(&ctx("impratio"), &[opt.impratio], &[f(&o["impratio"])], 0.0);
    check(&ctx("o_margin"), &[opt.o_margin], &[f(&o["o_margin"])], 0.0);
    // MuJoCo's disableflags, eulerdamp (mjDSBL_EULERDAMP = 1 << 15) apart
    let dsbl = u64s(&o["disableflags"]);
    assert_eq!(
        u64::from(opt.disableflags),
        dsbl & !(1 << 15),
        "{name} disableflags"
    );
    assert_eq!(opt.eulerdamp, dsbl & (1 << 15) == 0, "{name} eulerdamp");
    assert_eq!(u64s(&o["enableflags"]), 0, "{name} enableflags");
    assert_eq!(f(&o["density"]), 0.0);
    assert_eq!(f(&o["viscosity"]), 0.0);

    // ---- bodies, dofs, actuators (as format 1) ----
    assert_eq!(st["world_body_included"], Value::Bool(false));
    check_bodies(name, &m, st);
    check_dofs_and_actuators(name, &m, st);
    check(
        &ctx("dof_frictionloss"),
        &m.dof_frictionloss,
        &vec_of(&st["dof_frictionloss"]),
        0.0,
    );
    let q0 = vec_of(&st["qpos0"]);
    check(&ctx("qpos0"), &m.qpos0, &q0, max_abs(&q0));
    let qs = vec_of(&st["qpos_spring"]);
    check(&ctx("qpos_spring"), &m.qpos_spring, &qs, max_abs(&qs));

    // ---- joints ----
    let joints = st["joints"].as_array().unwrap();
    assert_eq!(joints.len(), m.njnt, "{name}: joints");
    for j in joints {
        let id = u64s(&j["id"]) as usize;
        let jn = j["name"].as_str().unwrap();
        let c = |s: &str| format!("{name} joint {jn}: {s}");
        assert_eq!(m.jnt_name[id], jn);
        assert_eq!(m.jnt_type[id].as_str(), j["type"].as_str().unwrap());
        assert_eq!(
            m.jnt_bodyid[id] as u64,
            u64s(&j["bodyid"]),
            "{}",
            c("bodyid")
        );
        assert_eq!(
            m.jnt_qposadr[id] as u64,
            u64s(&j["qposadr"]),
            "{}",
            c("qposadr")
        );
        assert_eq!(
            m.jnt_dofadr[id] as u64,
            u64s(&j["dofadr"]),
            "{}",
            c("dofadr")
        );
        let pos = vec_of(&j["pos"]);
        check(&c("pos"), &m.jnt_pos[id], &pos, max_abs(&pos));
        check(&c("axis"), &m.jnt_axis[id], &vec_of(&j["axis"]), 1.0);
        assert_eq!(
            m.jnt_limited[id],
            j["limited"].as_bool().unwrap(),
            "{}",
            c("limited")
        );
        check(&c("range"), &m.jnt_range[id], &vec_of(&j["range"]), 0.0);
        check(&c("margin"), &[m.jnt_margin[id]], &[f(&j["margin"])], 0.0);
        check(&c("solref"), &m.jnt_solref[id], &vec_of(&j["solref"]), 0.0);
        check(&c("solimp"), &m.jnt_solimp[id], &vec_of(&j["solimp"]), 0.0);
        check(
            &c("stiffness"),
            &[m.jnt_stiffness[id]],
            &[f(&j["stiffness"])],
            0.0,
        );
        // dofs of the joint
        let nv = m.jnt_type[id].nv();
        for d in m.jnt_dofadr[id]..m.jnt_dofadr[id] + nv {
            assert_eq!(m.dof_jntid[d], id, "{}", c("dof_jntid"));
            assert_eq!(m.dof_bodyid[d], m.jnt_bodyid[id], "{}", c("dof_bodyid"));
        }
    }

    // ---- geoms ----
    let geoms = st["geoms"].as_array().unwrap();
    assert_eq!(geoms.len(), m.ngeom, "{name}: geoms");
    for g in geoms {
        let id = u64s(&g["id"]) as usize;
        let gn = g["name"].as_str().unwrap();
        let c = |s: &str| format!("{name} geom {id} {gn:?}: {s}");
        assert_eq!(m.geom_name[id], gn);
        assert_eq!(m.geom_type[id].as_str(), g["type"].as_str().unwrap());
        assert_eq!(
            m.geom_bodyid[id] as u64,
            u64s(&g["bodyid"]),
            "{}",
            c("bodyid")
        );
        let size = vec_of(&g["size"]);
        check(&c("size"), &m.geom_size[id], &size, max_abs(&size));
        let pos = vec_of(&g["pos"]);
        check(&c("pos"), &m.geom_pos[id], &pos, max_abs(&pos));
        check_quat(&c("quat"), &m.geom_quat[id], &vec_of(&g["quat"]));
        assert_eq!(
            m.geom_contype[id] as u64,
            u64s(&g["contype"]),
            "{}",
            c("contype")
        );
        assert_eq!(
            m.geom_conaffinity[id] as u64,
            u64s(&g["conaffinity"]),
            "{}",
            c("conaffinity")
        );
        assert_eq!(
            m.geom_condim[id] as u64,
            u64s(&g["condim"]),
            "{}",
            c("condim")
        );
        assert_eq!(
            i64::from(m.geom_priority[id]),
            g["priority"].as_i64().unwrap(),
            "{}",
            c("priority")
        );
        check(
            &c("friction"),
            &m.geom_friction[id],
            &vec_of(&g["friction"]),
            0.0,
        );
        check(&c("solmix"), &[m.geom_solmix[id]], &[f(&g["solmix"])], 0.0);
        check(&c("solref"), &m.geom_solref[id], &vec_of(&g["solref"]), 0.0);
        check(&c("solimp"), &m.geom_solimp[id], &vec_of(&g["solimp"]), 0.0);
        check(&c("margin"), &[m.geom_margin[id]], &[f(&g["margin"])], 0.0);
        check(&c("gap"), &[m.geom_gap[id]], &[f(&g["gap"])], 0.0);
        check(&c("rbound"), &[m.geom_rbound[id]], &[f(&g["rbound"])], 0.0);
    }
    eprintln!(
        "{name}: option and static sections match ({} bodies, {} joints, {} geoms)",
        m.nbody, m.njnt, m.ngeom
    );
}

#[test]
fn every_v2_fixture_static_and_option_sections_match() {
    for p in fixtures_v2() {
        check_fixture_v2(&p);
    }
}
