//! Test and bench support (not a stable API; panics on malformed input):
//! hand-built models for the unit tests and benches (the MJCF compiler lives
//! in a crate that depends on this one), including models rebuilt from the
//! `static` section of the MuJoCo conformance fixtures.
#![allow(missing_docs)]

use crate::model::{GeomType, JointType, Model, Opt, SOLIMP, SOLREF};
use serde_json::Value;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The system allocator, counting allocations (and reallocations) while
/// switched on: the no-allocation tests install it with
/// `#[global_allocator] static A: CountingAlloc = CountingAlloc::new();`
/// (the count is global to the process: one counting test per binary).
pub struct CountingAlloc {
    counting: AtomicBool,
    allocs: AtomicUsize,
}

impl CountingAlloc {
    pub const fn new() -> Self {
        CountingAlloc {
            counting: AtomicBool::new(false),
            allocs: AtomicUsize::new(0),
        }
    }

    /// Zeroes the count and starts counting.
    pub fn start(&self) {
        self.allocs.store(0, Ordering::SeqCst);
        self.counting.store(true, Ordering::SeqCst);
    }

    /// Stops counting; the allocations since [`CountingAlloc::start`].
    pub fn stop(&self) -> usize {
        self.counting.store(false, Ordering::SeqCst);
        self.allocs.load(Ordering::SeqCst)
    }

    fn count(&self) {
        if self.counting.load(Ordering::Relaxed) {
            self.allocs.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Default for CountingAlloc {
    fn default() -> Self {
        Self::new()
    }
}

// SAFETY: forwards every call to the system allocator, only counting.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.count();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        self.count();
        System.realloc(ptr, layout, new_size)
    }
}

pub struct JointSpec {
    pub hinge: bool,
    pub pos: [f64; 3],
    pub axis: [f64; 3],
    pub damping: f64,
    pub armature: f64,
    pub stiffness: f64,
}

pub struct BodySpec {
    pub parent: usize,
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    pub mass: f64,
    pub ipos: [f64; 3],
    pub iquat: [f64; 4],
    pub inertia: [f64; 3],
    pub joints: Vec<JointSpec>,
}

/// Builds a Model; `bodies` excludes the world; actuators are
/// (joint, gear, ctrlrange if limited).
pub fn build(bodies: Vec<BodySpec>, acts: Vec<(usize, f64, Option<[f64; 2]>)>, opt: Opt) -> Model {
    let nbody = bodies.len() + 1;
    let mut m = Model {
        name: "test".into(),
        nq: 0,
        nv: 0,
        nu: acts.len(),
        nbody,
        njnt: 0,
        ngeom: 0,
        opt,
        body_name: vec![String::new(); nbody],
        body_parentid: vec![0],
        body_rootid: vec![0],
        body_weldid: vec![0],
        body_jntnum: vec![0],
        body_jntadr: vec![0],
        body_dofnum: vec![0],
        body_dofadr: vec![0],
        body_pos: vec![[0.0; 3]],
        body_quat: vec![[1.0, 0.0, 0.0, 0.0]],
        body_ipos: vec![[0.0; 3]],
        body_iquat: vec![[1.0, 0.0, 0.0, 0.0]],
        body_mass: vec![0.0],
        body_inertia: vec![[0.0; 3]],
        jnt_name: vec![],
        jnt_type: vec![],
        jnt_bodyid: vec![],
        jnt_qposadr: vec![],
        jnt_dofadr: vec![],
        jnt_pos: vec![],
        jnt_axis: vec![],
        jnt_stiffness: vec![],
        jnt_limited: vec![],
        jnt_range: vec![],
        jnt_margin: vec![],
        jnt_solref: vec![],
        jnt_solimp: vec![],
        qpos0: vec![],
        qpos_spring: vec![],
        dof_bodyid: vec![],
        dof_jntid: vec![],
        dof_parentid: vec![],
        dof_damping: vec![],
        dof_armature: vec![],
        dof_frictionloss: vec![],
        dof_solref: vec![],
        dof_solimp: vec![],
        geom_name: vec![],
        geom_type: vec![],
        geom_bodyid: vec![],
        geom_size: vec![],
        geom_pos: vec![],
        geom_quat: vec![],
        geom_contype: vec![],
        geom_conaffinity: vec![],
        geom_condim: vec![],
        geom_priority: vec![],
        geom_friction: vec![],
        geom_solmix: vec![],
        geom_solref: vec![],
        geom_solimp: vec![],
        geom_margin: vec![],
        geom_gap: vec![],
        geom_rbound: vec![],
        geom_rgba: vec![],
        actuator_name: vec![String::new(); acts.len()],
        actuator_trnid: acts.iter().map(|a| a.0).collect(),
        actuator_gear: acts.iter().map(|a| a.1).collect(),
        actuator_ctrllimited: acts.iter().map(|a| a.2.is_some()).collect(),
        actuator_ctrlrange: acts.iter().map(|a| a.2.unwrap_or([0.0, 0.0])).collect(),
    };
    // last dof of each body (None if no dofs) for dof_parentid
    let mut last_dof: Vec<Option<usize>> = vec![None];
    for (k, b) in bodies.into_iter().enumerate() {
        let i = k + 1;
        let p = b.parent;
        m.body_parentid.push(p);
        m.body_rootid
            .push(if p == 0 { i } else { m.body_rootid[p] });
        m.body_weldid.push(if b.joints.is_empty() {
            m.body_weldid[p]
        } else {
            i
        });
        m.body_jntnum.push(b.joints.len());
        m.body_jntadr.push(m.njnt);
        m.body_dofnum.push(b.joints.len());
        m.body_dofadr.push(m.nv);
        m.body_pos.push(b.pos);
        m.body_quat.push(b.quat);
        m.body_ipos.push(b.ipos);
        m.body_iquat.push(b.iquat);
        m.body_mass.push(b.mass);
        m.body_inertia.push(b.inertia);
        let mut parent_dof = {
            let mut q = p;
            loop {
                if let Some(d) = last_dof[q] {
                    break Some(d);
                }
                if q == 0 {
                    break None;
                }
                q = m.body_parentid[q];
            }
        };
        for j in b.joints {
            let id = m.njnt;
            m.jnt_name.push(format!("j{id}"));
            m.jnt_type.push(if j.hinge {
                JointType::Hinge
            } else {
                JointType::Slide
            });
            m.jnt_bodyid.push(i);
            m.jnt_qposadr.push(id);
            m.jnt_dofadr.push(id);
            m.jnt_pos.push(j.pos);
            m.jnt_axis.push(j.axis);
            m.jnt_stiffness.push(j.stiffness);
            m.jnt_limited.push(false);
            m.jnt_range.push([0.0, 0.0]);
            m.jnt_margin.push(0.0);
            m.jnt_solref.push(SOLREF);
            m.jnt_solimp.push(SOLIMP);
            m.qpos0.push(0.0);
            m.qpos_spring.push(0.0);
            m.dof_bodyid.push(i);
            m.dof_jntid.push(id);
            m.dof_parentid.push(parent_dof);
            m.dof_damping.push(j.damping);
            m.dof_armature.push(j.armature);
            m.dof_frictionloss.push(0.0);
            m.dof_solref.push(SOLREF);
            m.dof_solimp.push(SOLIMP);
            parent_dof = Some(id);
            m.njnt += 1;
            m.nv += 1;
            m.nq += 1;
        }
        last_dof.push(parent_dof.filter(|_| m.body_dofnum[i] > 0));
        // one geom per body, contacts off
        m.geom_name.push(String::new());
        m.geom_type.push(GeomType::Sphere);
        m.geom_bodyid.push(i);
        m.geom_size.push([0.1, 0.0, 0.0]);
        m.geom_pos.push([0.0; 3]);
        m.geom_quat.push([1.0, 0.0, 0.0, 0.0]);
        m.geom_contype.push(0);
        m.geom_conaffinity.push(0);
        m.geom_condim.push(3);
        m.geom_priority.push(0);
        m.geom_friction.push([1.0, 0.005, 0.0001]);
        m.geom_solmix.push(1.0);
        m.geom_solref.push(SOLREF);
        m.geom_solimp.push(SOLIMP);
        m.geom_margin.push(0.0);
        m.geom_gap.push(0.0);
        m.geom_rbound.push(0.1);
        m.geom_rgba.push([0.5, 0.5, 0.5, 1.0]);
        m.ngeom += 1;
    }
    m
}

pub fn hinge(axis: [f64; 3], damping: f64) -> JointSpec {
    JointSpec {
        hinge: true,
        pos: [0.0; 3],
        axis,
        damping,
        armature: 0.0,
        stiffness: 0.0,
    }
}

/// A single damped hinge pendulum with armature and a geared clamped motor.
pub fn pendulum_like() -> Model {
    let mut j = hinge([0.0, 1.0, 0.0], 0.1);
    j.armature = 0.01;
    build(
        vec![BodySpec {
            parent: 0,
            pos: [0.0, 0.0, 2.0],
            quat: [1.0, 0.0, 0.0, 0.0],
            mass: 1.0,
            ipos: [0.0, 0.0, -0.5],
            iquat: [1.0, 0.0, 0.0, 0.0],
            inertia: [0.1, 0.1, 0.01],
            joints: vec![j],
        }],
        vec![(0, 2.0, Some([-1.0, 1.0]))],
        Opt {
            timestep: 0.02,
            ..Opt::default()
        },
    )
}

fn arr<const N: usize>(v: &Value) -> [f64; N] {
    core::array::from_fn(|k| v[k].as_f64().unwrap())
}

/// Rebuilds a fixture's model from its `static` section.
pub fn from_fixture(f: &Value) -> Model {
    let s = &f["static"];
    let damping: Vec<f64> = s["dof_damping"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let armature: Vec<f64> = s["dof_armature"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let joints = s["joints"].as_array().unwrap();
    let bodies = s["bodies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| {
            let id = b["id"].as_u64().unwrap() as usize;
            BodySpec {
                parent: b["parentid"].as_u64().unwrap() as usize,
                pos: arr(&b["pos"]),
                quat: arr(&b["quat"]),
                mass: b["mass"].as_f64().unwrap(),
                ipos: arr(&b["ipos"]),
                iquat: arr(&b["iquat"]),
                inertia: arr(&b["inertia"]),
                joints: joints
                    .iter()
                    .filter(|j| j["bodyid"].as_u64().unwrap() as usize == id)
                    .map(|j| {
                        let d = j["dofadr"].as_u64().unwrap() as usize;
                        JointSpec {
                            hinge: j["type"] == "hinge",
                            pos: arr(&j["pos"]),
                            axis: arr(&j["axis"]),
                            damping: damping[d],
                            armature: armature[d],
                            stiffness: 0.0,
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    let nu = f["nu"].as_u64().unwrap() as usize;
    let acts = (0..nu)
        .map(|a| {
            let lim = s["actuator_ctrllimited"][a].as_bool().unwrap();
            (
                s["actuator_trnid"][a].as_u64().unwrap() as usize,
                s["actuator_gear"][a].as_f64().unwrap(),
                lim.then(|| arr(&s["actuator_ctrlrange"][a])),
            )
        })
        .collect();
    let opt = Opt {
        timestep: f["timestep"].as_f64().unwrap(),
        gravity: arr(&f["gravity"]),
        integrator: crate::model::Integrator::Euler,
        eulerdamp: f["eulerdamp"].as_bool().unwrap(),
        ..Opt::default()
    };
    build(bodies, acts, opt)
}

/// Loads `tests/data/{dir}/{name}.json` from the workspace root.
pub fn data_fixture(dir: &str, name: &str) -> Value {
    let path = format!(
        "{}/../../tests/data/{dir}/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Loads a fixture from tests/data/conformance.
pub fn fixture(name: &str) -> Value {
    data_fixture("conformance", name)
}

/// A JSON array of numbers as `f64`s.
pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Rebuilds a format-2 fixture's model from its `static` and `option`
/// sections (any joint types, limits, friction loss, geoms), independent
/// of the MJCF compiler.
pub fn from_fixture_v2(f: &Value) -> Model {
    use crate::model::{Integrator, SOLIMP, SOLREF};
    let s = &f["static"];
    let o = &f["option"];
    let bodies = s["bodies"].as_array().unwrap();
    let joints = s["joints"].as_array().unwrap();
    let geoms = s["geoms"].as_array().unwrap();
    let nbody = bodies.len() + 1;
    let (nq, nv, nu) = (
        f["nq"].as_u64().unwrap() as usize,
        f["nv"].as_u64().unwrap() as usize,
        f["nu"].as_u64().unwrap() as usize,
    );
    let mut m = build(vec![], vec![], Opt::default());
    m.name = f["model"].as_str().unwrap_or("fixture").to_string();
    m.nbody = nbody;
    m.nq = nq;
    m.nv = nv;
    m.nu = nu;
    m.njnt = joints.len();
    m.ngeom = geoms.len();
    m.body_name = vec!["world".into()];
    m.geom_name.clear();
    m.geom_type.clear();
    m.geom_bodyid.clear();
    m.geom_size.clear();
    m.geom_pos.clear();
    m.geom_quat.clear();
    m.geom_contype.clear();
    m.geom_conaffinity.clear();
    m.geom_condim.clear();
    m.geom_priority.clear();
    m.geom_friction.clear();
    m.geom_solmix.clear();
    m.geom_solref.clear();
    m.geom_solimp.clear();
    m.geom_margin.clear();
    m.geom_gap.clear();
    m.geom_rbound.clear();
    let jt = |t: &str| match t {
        "free" => JointType::Free,
        "ball" => JointType::Ball,
        "slide" => JointType::Slide,
        _ => JointType::Hinge,
    };
    let mut last_dof: Vec<Option<usize>> = vec![None];
    for (k, b) in bodies.iter().enumerate() {
        let i = k + 1;
        let p = b["parentid"].as_u64().unwrap() as usize;
        let bj: Vec<&Value> = joints
            .iter()
            .filter(|j| j["bodyid"].as_u64().unwrap() as usize == i)
            .collect();
        m.body_name
            .push(b["name"].as_str().unwrap_or("").to_string());
        m.body_parentid.push(p);
        m.body_rootid
            .push(if p == 0 { i } else { m.body_rootid[p] });
        m.body_weldid
            .push(if bj.is_empty() { m.body_weldid[p] } else { i });
        m.body_jntnum.push(bj.len());
        m.body_jntadr.push(m.jnt_type.len());
        let dofnum: usize = bj
            .iter()
            .map(|j| jt(j["type"].as_str().unwrap()).nv())
            .sum();
        m.body_dofnum.push(dofnum);
        m.body_dofadr.push(m.dof_bodyid.len());
        m.body_pos.push(arr(&b["pos"]));
        m.body_quat.push(arr(&b["quat"]));
        m.body_ipos.push(arr(&b["ipos"]));
        m.body_iquat.push(arr(&b["iquat"]));
        m.body_mass.push(b["mass"].as_f64().unwrap());
        m.body_inertia.push(arr(&b["inertia"]));
        let mut parent_dof = {
            let mut q = p;
            loop {
                if let Some(d) = last_dof[q] {
                    break Some(d);
                }
                if q == 0 {
                    break None;
                }
                q = m.body_parentid[q];
            }
        };
        for j in bj {
            let id = m.jnt_type.len();
            let t = jt(j["type"].as_str().unwrap());
            m.jnt_name
                .push(j["name"].as_str().unwrap_or("").to_string());
            m.jnt_type.push(t);
            m.jnt_bodyid.push(i);
            m.jnt_qposadr.push(j["qposadr"].as_u64().unwrap() as usize);
            let da = j["dofadr"].as_u64().unwrap() as usize;
            m.jnt_dofadr.push(da);
            m.jnt_pos.push(arr(&j["pos"]));
            m.jnt_axis.push(arr(&j["axis"]));
            m.jnt_stiffness.push(j["stiffness"].as_f64().unwrap());
            m.jnt_limited.push(j["limited"].as_bool().unwrap());
            m.jnt_range.push(arr(&j["range"]));
            m.jnt_margin.push(j["margin"].as_f64().unwrap());
            m.jnt_solref.push(arr(&j["solref"]));
            m.jnt_solimp.push(arr(&j["solimp"]));
            for d in da..da + t.nv() {
                m.dof_bodyid.push(i);
                m.dof_jntid.push(id);
                m.dof_parentid.push(parent_dof);
                parent_dof = Some(d);
            }
        }
        last_dof.push(parent_dof.filter(|_| dofnum > 0));
    }
    m.qpos0 = f64s(&s["qpos0"]);
    m.qpos_spring = f64s(&s["qpos_spring"]);
    m.dof_damping = f64s(&s["dof_damping"]);
    m.dof_armature = f64s(&s["dof_armature"]);
    m.dof_frictionloss = f64s(&s["dof_frictionloss"]);
    m.dof_solref = vec![SOLREF; nv];
    m.dof_solimp = vec![SOLIMP; nv];
    for g in geoms {
        let t = match g["type"].as_str().unwrap() {
            "plane" => GeomType::Plane,
            "sphere" => GeomType::Sphere,
            "capsule" => GeomType::Capsule,
            "ellipsoid" => GeomType::Ellipsoid,
            "cylinder" => GeomType::Cylinder,
            _ => GeomType::Box,
        };
        m.geom_name.push(String::new());
        m.geom_type.push(t);
        m.geom_bodyid.push(g["bodyid"].as_u64().unwrap() as usize);
        m.geom_size.push(arr(&g["size"]));
        m.geom_pos.push(arr(&g["pos"]));
        m.geom_quat.push(arr(&g["quat"]));
        m.geom_contype.push(g["contype"].as_u64().unwrap() as u32);
        m.geom_conaffinity
            .push(g["conaffinity"].as_u64().unwrap() as u32);
        m.geom_condim.push(g["condim"].as_u64().unwrap() as u32);
        m.geom_priority.push(g["priority"].as_i64().unwrap() as i32);
        m.geom_friction.push(arr(&g["friction"]));
        m.geom_solmix.push(g["solmix"].as_f64().unwrap());
        m.geom_solref.push(arr(&g["solref"]));
        m.geom_solimp.push(arr(&g["solimp"]));
        m.geom_margin.push(g["margin"].as_f64().unwrap());
        m.geom_gap.push(g["gap"].as_f64().unwrap());
        m.geom_rbound.push(g["rbound"].as_f64().unwrap());
        m.geom_rgba.push([0.5, 0.5, 0.5, 1.0]);
    }
    m.actuator_name = vec![String::new(); nu];
    m.actuator_trnid = (0..nu)
        .map(|a| s["actuator_trnid"][a].as_u64().unwrap() as usize)
        .collect();
    m.actuator_gear = f64s(&s["actuator_gear"]);
    m.actuator_ctrllimited = (0..nu)
        .map(|a| s["actuator_ctrllimited"][a].as_bool().unwrap())
        .collect();
    m.actuator_ctrlrange = (0..nu).map(|a| arr(&s["actuator_ctrlrange"][a])).collect();
    m.opt = Opt {
        timestep: o["timestep"].as_f64().unwrap(),
        gravity: arr(&o["gravity"]),
        integrator: if o["integrator"] == "RK4" {
            Integrator::Rk4
        } else {
            Integrator::Euler
        },
        iterations: o["iterations"].as_u64().unwrap() as usize,
        tolerance: o["tolerance"].as_f64().unwrap(),
        ls_iterations: o["ls_iterations"].as_u64().unwrap() as usize,
        ls_tolerance: o["ls_tolerance"].as_f64().unwrap(),
        impratio: o["impratio"].as_f64().unwrap(),
        o_margin: o["o_margin"].as_f64().unwrap(),
        disableflags: o["disableflags"].as_u64().unwrap() as u32,
        ..Opt::default()
    };
    m
}

/// Loads `tests/data/conformance_v2/{name}.json`.
pub fn fixture_v2(name: &str) -> Value {
    data_fixture("conformance_v2", name)
}
