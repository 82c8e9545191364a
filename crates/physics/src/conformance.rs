//! Replaying MuJoCo conformance fixtures (tests/data/conformance, see its
//! README) through the batched engine: all cases of a fixture as one batch.

use serde::{Deserialize, Serialize};

use crate::batch::{forward_batch, step_batch};
use crate::check::PhysicsError;
use crate::data::Data;
use crate::model::Model;
use crate::real::Real;

/// Errors of fixture handling.
#[derive(Debug, thiserror::Error)]
pub enum ConformanceError {
    /// The fixture is not valid JSON of the expected layout.
    #[error("fixture is not in the expected format: {0}")]
    Parse(#[from] serde_json::Error),
    /// The fixture and the model disagree.
    #[error("fixture does not match the model: {0}")]
    Mismatch(String),
    /// The model cannot be simulated.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
}

/// One fixture case (README "cases[]").
#[allow(non_snake_case, missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct Case {
    pub name: String,
    pub qpos0: Vec<f64>,
    pub qvel0: Vec<f64>,
    pub M: Vec<Vec<f64>>,
    pub qfrc_bias: Vec<f64>,
    pub qfrc_passive: Vec<f64>,
    pub qfrc_actuator: Vec<f64>,
    pub actuator_force: Vec<f64>,
    pub qacc_init: Vec<f64>,
    pub xpos: Vec<[f64; 3]>,
    pub xquat: Vec<[f64; 4]>,
    pub xipos: Vec<[f64; 3]>,
    pub ctrl: Vec<Vec<f64>>,
    pub qpos: Vec<Vec<f64>>,
    pub qvel: Vec<Vec<f64>>,
    pub qacc: Vec<Vec<f64>>,
}

/// A conformance fixture (top level of the README's layout; `static` is
/// not needed here).
#[allow(missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct Fixture {
    pub model: String,
    pub timestep: f64,
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    pub nbody: usize,
    pub nsteps: usize,
    pub cases: Vec<Case>,
}

/// Largest scaled errors at the initial state (README metric: |error| /
/// max(1, max |reference|) per quantity and case), max over cases.
#[allow(non_snake_case, missing_docs)]
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Initial {
    pub M: f64,
    pub qfrc_bias: f64,
    pub qfrc_passive: f64,
    pub qfrc_actuator: f64,
    pub actuator_force: f64,
    pub qacc_init: f64,
    pub xpos: f64,
    pub xquat: f64,
    pub xipos: f64,
}

impl Initial {
    /// The largest of all entries.
    pub fn max(&self) -> f64 {
        [
            self.M,
            self.qfrc_bias,
            self.qfrc_passive,
            self.qfrc_actuator,
            self.actuator_force,
            self.qacc_init,
            self.xpos,
            self.xquat,
            self.xipos,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }
}

/// Largest scaled trajectory errors.
#[allow(missing_docs)]
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Traj {
    pub qpos: f64,
    pub qvel: f64,
    pub qacc: f64,
}

impl Traj {
    /// The largest of the three.
    pub fn max(&self) -> f64 {
        self.qpos.max(self.qvel).max(self.qacc)
    }
}

/// The result of [`replay`] (the `horde conformance --json` output).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    /// `"f64"` or `"f32"`
    pub precision: String,
    /// number of cases (worlds in the batch)
    pub cases: usize,
    /// steps per case
    pub steps: usize,
    /// initial-state errors
    pub initial: Initial,
    /// trajectory errors over steps 1-100
    pub max_scaled_error_100: Traj,
    /// trajectory errors over all steps
    pub max_scaled_error: Traj,
}

impl Fixture {
    /// Parses a fixture (serde_json with `float_roundtrip`: exact doubles).
    pub fn parse(text: &str) -> Result<Self, ConformanceError> {
        let f: Fixture = serde_json::from_str(text)?;
        for c in &f.cases {
            let ok = c.qpos0.len() == f.nq
                && c.qvel0.len() == f.nv
                && c.ctrl.len() == f.nsteps
                && c.ctrl.iter().all(|u| u.len() == f.nu)
                && [&c.qpos, &c.qvel, &c.qacc]
                    .iter()
                    .all(|x| x.len() == f.nsteps)
                && c.qpos.iter().all(|x| x.len() == f.nq)
                && c.qvel.iter().chain(&c.qacc).all(|x| x.len() == f.nv)
                && c.M.len() == f.nv
                && c.M.iter().all(|r| r.len() == f.nv)
                && c.xpos.len() + 1 == f.nbody
                && c.xquat.len() + 1 == f.nbody
                && c.xipos.len() + 1 == f.nbody;
            if !ok {
                return Err(ConformanceError::Mismatch(format!(
                    "case {:?} has arrays of the wrong size",
                    c.name
                )));
            }
        }
        if f.cases.is_empty() {
            return Err(ConformanceError::Mismatch(
                "the fixture has no cases".into(),
            ));
        }
        Ok(f)
    }
}

fn scaled_max(err: &mut f64, got: impl IntoIterator<Item = f64>, want: &[f64]) {
    let scale = want.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    for (g, w) in got.into_iter().zip(want) {
        let e = (g - w).abs() / scale;
        // a NaN error counts as infinitely bad
        *err = if e.is_nan() {
            f64::INFINITY
        } else {
            err.max(e)
        };
    }
}

/// Replays every case of `f` as one batch of `f.cases.len()` worlds in
/// precision `R` (`f64`/`F64x8` or `f32`/`F32x16`): initial state with
/// `ctrl[0]` and `forward`, then the trajectory with `step_batch` one step
/// at a time, setting every world's control before each step.
pub fn replay<R: Real>(m: &Model, f: &Fixture) -> Result<Report, ConformanceError> {
    if (m.nq, m.nv, m.nu, m.nbody) != (f.nq, f.nv, f.nu, f.nbody) {
        return Err(ConformanceError::Mismatch(format!(
            "model has nq/nv/nu/nbody = {}/{}/{}/{}, fixture {}/{}/{}/{}",
            m.nq, m.nv, m.nu, m.nbody, f.nq, f.nv, f.nu, f.nbody
        )));
    }
    if m.opt.timestep != f.timestep {
        return Err(ConformanceError::Mismatch(format!(
            "model timestep {} vs fixture {}",
            m.opt.timestep, f.timestep
        )));
    }
    let n = f.cases.len();
    let mut d = Data::<R>::new(m, n)?;
    for (w, c) in f.cases.iter().enumerate() {
        d.set_world(w, &c.qpos0, &c.qvel0);
        if f.nsteps > 0 {
            d.set_ctrl(w, &c.ctrl[0]);
        }
    }
    forward_batch(m, &mut d);
    let mut ini = Initial::default();
    for (w, c) in f.cases.iter().enumerate() {
        let flat_m: Vec<f64> = c.M.iter().flatten().copied().collect();
        scaled_max(&mut ini.M, d.full_m(w).into_iter().flatten(), &flat_m);
        scaled_max(&mut ini.qfrc_bias, d.qfrc_bias(w), &c.qfrc_bias);
        scaled_max(&mut ini.qfrc_passive, d.qfrc_passive(w), &c.qfrc_passive);
        scaled_max(&mut ini.qfrc_actuator, d.qfrc_actuator(w), &c.qfrc_actuator);
        scaled_max(
            &mut ini.actuator_force,
            d.actuator_force(w),
            &c.actuator_force,
        );
        scaled_max(&mut ini.qacc_init, d.qacc(w), &c.qacc_init);
        let skip_world = |v: Vec<[f64; 3]>| v.into_iter().skip(1).flatten().collect::<Vec<_>>();
        let flat3 = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
        scaled_max(&mut ini.xpos, skip_world(d.xpos(w)), &flat3(&c.xpos));
        scaled_max(&mut ini.xipos, skip_world(d.xipos(w)), &flat3(&c.xipos));
        let xq: Vec<f64> = d.xquat(w).into_iter().skip(1).flatten().collect();
        let rq: Vec<f64> = c.xquat.iter().flatten().copied().collect();
        scaled_max(&mut ini.xquat, xq, &rq);
    }
    for (w, c) in f.cases.iter().enumerate() {
        d.set_world(w, &c.qpos0, &c.qvel0);
    }
    let scales: Vec<[f64; 3]> = f
        .cases
        .iter()
        .map(|c| {
            let s = |x: &Vec<Vec<f64>>| x.iter().flatten().fold(1.0f64, |a, v| a.max(v.abs()));
            [s(&c.qpos), s(&c.qvel), s(&c.qacc)]
        })
        .collect();
    let (mut e100, mut eall) = ([0.0f64; 3], [0.0f64; 3]);
    for t in 0..f.nsteps {
        for (w, c) in f.cases.iter().enumerate() {
            d.set_ctrl(w, &c.ctrl[t]);
        }
        step_batch(m, &mut d, 1);
        for (w, c) in f.cases.iter().enumerate() {
            let got = [d.qpos(w), d.qvel(w), d.qacc(w)];
            let want = [&c.qpos[t], &c.qvel[t], &c.qacc[t]];
            for q in 0..3 {
                for (g, r) in got[q].iter().zip(want[q].iter()) {
                    let e = (g - r).abs() / scales[w][q];
                    let e = if e.is_nan() { f64::INFINITY } else { e };
                    eall[q] = eall[q].max(e);
                    if t < 100 {
                        e100[q] = e100[q].max(e);
                    }
                }
            }
        }
    }
    let traj = |e: [f64; 3]| Traj {
        qpos: e[0],
        qvel: e[1],
        qacc: e[2],
    };
    let precision = if core::mem::size_of::<R::Scalar>() == 4 {
        "f32"
    } else {
        "f64"
    };
    Ok(Report {
        precision: precision.into(),
        cases: n,
        steps: f.nsteps,
        initial: ini,
        max_scaled_error_100: traj(e100),
        max_scaled_error: traj(eall),
    })
}
