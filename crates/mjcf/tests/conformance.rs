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

    // every dof of these models is the single dof of its joint
    for d in 0..m.nv {
        assert_eq!(m.dof_jntid[d], d);
        assert_eq!(m.dof_bodyid[d], m.jnt_bodyid[d]);
    }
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
