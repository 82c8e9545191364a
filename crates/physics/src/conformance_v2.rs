//! Replaying MuJoCo conformance fixtures of format 2
//! (tests/data/conformance_v2, see its README): per-step states with the
//! solver's warm start, and constraint snapshots.

use serde::{Deserialize, Serialize};

use crate::batch::{forward_batch, step_batch};
use crate::conformance::ConformanceError;
use crate::data::Data;
use crate::model::{JointType, Model};
use crate::real::{Mask, Real};

/// One fixture case (README "cases[]").
#[allow(missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct CaseV2 {
    pub name: String,
    pub qpos0: Vec<f64>,
    pub qvel0: Vec<f64>,
    pub ctrl: Vec<Vec<f64>>,
    pub qpos: Vec<Vec<f64>>,
    pub qvel: Vec<Vec<f64>>,
    pub qacc: Vec<Vec<f64>>,
    pub qacc_warmstart: Vec<Vec<f64>>,
    pub ncon: Vec<usize>,
    pub nefc: Vec<usize>,
}

/// One constraint snapshot (README "snapshots[]"); fields horde compares.
#[allow(non_snake_case, missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct Snapshot {
    pub case: usize,
    pub step: usize,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub qacc_warmstart: Vec<f64>,
    pub ctrl: Vec<f64>,
    pub qacc_smooth: Vec<f64>,
    pub ncon: usize,
    pub nefc: usize,
    pub efc_type: Vec<String>,
    pub efc_id: Vec<usize>,
    pub efc_pos: Vec<f64>,
    pub efc_margin: Vec<f64>,
    pub efc_D: Vec<f64>,
    pub efc_R: Vec<f64>,
    pub efc_aref: Vec<f64>,
    pub efc_force: Vec<f64>,
    pub efc_state: Vec<i64>,
    pub qfrc_constraint: Vec<f64>,
    pub qacc: Vec<f64>,
    #[serde(default)]
    pub contacts: Vec<ContactV2>,
    #[serde(default)]
    pub geom_xpos: Vec<[f64; 3]>,
    #[serde(default)]
    pub geom_xmat: Vec<[f64; 9]>,
}

/// One `mjContact` of a snapshot (the fields horde compares).
#[allow(missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct ContactV2 {
    pub geom: [usize; 2],
    pub dist: f64,
    pub pos: [f64; 3],
    pub frame: [f64; 9],
    pub dim: usize,
    pub efc_address: i64,
}

/// The fixture's `option` section (what horde checks against the model).
#[allow(missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct OptionV2 {
    pub timestep: f64,
    pub integrator: String,
    pub iterations: usize,
    pub tolerance: f64,
}

/// A format-2 conformance fixture.
#[allow(missing_docs)]
#[derive(Clone, Debug, Deserialize)]
pub struct FixtureV2 {
    pub format_version: u32,
    pub model: String,
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    pub nbody: usize,
    pub nsteps: usize,
    pub option: OptionV2,
    pub cases: Vec<CaseV2>,
    pub snapshots: Vec<Snapshot>,
}

/// Largest scaled errors of qpos / qvel / qacc.
#[allow(missing_docs)]
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Errs {
    pub qpos: f64,
    pub qvel: f64,
    pub qacc: f64,
}

/// The free rollout's errors.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct TrajV2 {
    /// steps 1-50 of every case, from the case's initial state
    pub max_scaled_error_50: Errs,
}

/// Snapshot comparison: every snapshot state run through `forward`.
#[allow(non_snake_case)]
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct SnapReport {
    /// number of snapshots
    pub count: usize,
    /// snapshots whose number of constraint rows differs from MuJoCo's
    pub nefc_mismatch: usize,
    /// snapshots whose number of contacts differs from MuJoCo's
    pub ncon_mismatch: usize,
    /// snapshots whose row types/ids (in order) differ from MuJoCo's
    pub efc_id_mismatch: usize,
    /// largest scaled error of efc_force (snapshots with matching rows)
    pub max_efc_force_error: f64,
    /// largest scaled error of qacc
    pub max_qacc_error: f64,
    /// largest scaled error of qacc_smooth
    pub max_qacc_smooth_error: f64,
    /// largest scaled error of efc_pos
    pub max_efc_pos_error: f64,
    /// largest relative error of efc_D
    pub max_efc_D_error: f64,
    /// largest relative error of efc_R
    pub max_efc_R_error: f64,
    /// largest scaled error of efc_aref
    pub max_efc_aref_error: f64,
    /// snapshots whose efc_state differs from MuJoCo's somewhere
    pub efc_state_mismatch: usize,
    /// largest scaled error of qfrc_constraint
    pub max_qfrc_constraint_error: f64,
    /// MuJoCo contacts without a contact of the same geom pair here (in
    /// snapshots with matching ncon)
    pub contact_unmatched: usize,
    /// largest error of contact.dist (contacts matched by geom pair, the
    /// nearest point)
    pub max_contact_dist_error: f64,
    /// largest error of contact.pos
    pub max_contact_pos_error: f64,
    /// largest error of the contact normal (contact.frame[0..3])
    pub max_contact_normal_error: f64,
    /// largest error of the contact frame's tangents (contact.frame[3..9])
    pub max_contact_tangent_error: f64,
    /// largest error of geom_xpos and geom_xmat
    pub max_geom_frame_error: f64,
}

/// Solver iterations per world and step over the one-step replay.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Iters {
    /// mean
    pub mean: f64,
    /// max
    pub max: u32,
}

/// The result of [`replay_v2`] (the `horde conformance --json` output for
/// format 2).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ReportV2 {
    /// 2
    pub format_version: u32,
    /// `"f64"` or `"f32"`
    pub precision: String,
    /// number of cases
    pub cases: usize,
    /// recorded steps per case
    pub steps: usize,
    /// every recorded state stepped once, compared with the next
    pub one_step: Errs,
    /// free rollouts
    pub trajectory: TrajV2,
    /// constraint snapshots
    pub snapshots: SnapReport,
    /// solver iterations in the one-step replay
    pub solver_iterations: Iters,
}

impl FixtureV2 {
    /// Parses a format-2 fixture (exact doubles) and checks its sizes.
    pub fn parse(text: &str) -> Result<Self, ConformanceError> {
        let f: FixtureV2 = serde_json::from_str(text)?;
        if f.format_version != 2 {
            return Err(ConformanceError::Mismatch(format!(
                "format_version {} (expected 2)",
                f.format_version
            )));
        }
        if f.cases.is_empty() {
            return Err(ConformanceError::Mismatch(
                "the fixture has no cases".into(),
            ));
        }
        for c in &f.cases {
            let ok = c.qpos0.len() == f.nq
                && c.qvel0.len() == f.nv
                && c.ctrl.len() == f.nsteps
                && c.ctrl.iter().all(|u| u.len() == f.nu)
                && [
                    c.qpos.len(),
                    c.qvel.len(),
                    c.qacc.len(),
                    c.qacc_warmstart.len(),
                ]
                .iter()
                .all(|&n| n == f.nsteps)
                && c.qpos.iter().all(|x| x.len() == f.nq)
                && c.qvel
                    .iter()
                    .chain(&c.qacc)
                    .chain(&c.qacc_warmstart)
                    .all(|x| x.len() == f.nv);
            if !ok {
                return Err(ConformanceError::Mismatch(format!(
                    "case {:?} has arrays of the wrong size",
                    c.name
                )));
            }
        }
        for s in &f.snapshots {
            let ok = s.case < f.cases.len()
                && s.qpos.len() == f.nq
                && s.qvel.len() == f.nv
                && s.qacc_warmstart.len() == f.nv
                && s.ctrl.len() == f.nu
                && [
                    s.efc_type.len(),
                    s.efc_id.len(),
                    s.efc_pos.len(),
                    s.efc_D.len(),
                    s.efc_R.len(),
                    s.efc_aref.len(),
                    s.efc_force.len(),
                    s.efc_state.len(),
                ]
                .iter()
                .all(|&n| n == s.nefc);
            if !ok {
                return Err(ConformanceError::Mismatch(format!(
                    "snapshot of case {} step {} has arrays of the wrong size",
                    s.case, s.step
                )));
            }
        }
        Ok(f)
    }
}

/// Whether `text` is a format-2 fixture (has `"format_version": 2`).
pub fn is_v2(text: &str) -> bool {
    #[derive(Deserialize)]
    struct Probe {
        format_version: Option<u32>,
    }
    serde_json::from_str::<Probe>(text)
        .ok()
        .and_then(|p| p.format_version)
        == Some(2)
}

/// The qpos addresses where a quaternion starts (ball joints, the rotation
/// of free joints).
fn quat_starts(m: &Model) -> Vec<usize> {
    (0..m.njnt)
        .filter_map(|j| match m.jnt_type[j] {
            JointType::Ball => Some(m.jnt_qposadr[j]),
            JointType::Free => Some(m.jnt_qposadr[j] + 3),
            _ => None,
        })
        .collect()
}

/// `got` with each quaternion's sign flipped where that brings it closer
/// to `want` (quaternions are compared up to sign).
fn align_quats(got: &mut [f64], want: &[f64], starts: &[usize]) {
    for &a in starts {
        let d: f64 = (0..4).map(|k| got[a + k] * want[a + k]).sum();
        if d < 0.0 {
            got[a..a + 4].iter_mut().for_each(|x| *x = -*x);
        }
    }
}

fn upd(err: &mut f64, got: &[f64], want: &[f64], scale: f64) {
    for (g, w) in got.iter().zip(want) {
        let e = (g - w).abs() / scale;
        *err = if e.is_nan() {
            f64::INFINITY
        } else {
            err.max(e)
        };
    }
}

fn scale_of<'a>(xs: impl IntoIterator<Item = &'a f64>) -> f64 {
    xs.into_iter().fold(1.0f64, |a, x| a.max(x.abs()))
}

/// Replays a format-2 fixture in precision `R` (one batch per part):
/// one-step errors from every recorded state (with its warm start), a free
/// rollout of the first 50 steps of every case, and `forward` at every
/// snapshot state.
pub fn replay_v2<R: Real>(m: &Model, f: &FixtureV2) -> Result<ReportV2, ConformanceError> {
    if (m.nq, m.nv, m.nu, m.nbody) != (f.nq, f.nv, f.nu, f.nbody) {
        return Err(ConformanceError::Mismatch(format!(
            "model has nq/nv/nu/nbody = {}/{}/{}/{}, fixture {}/{}/{}/{}",
            m.nq, m.nv, m.nu, m.nbody, f.nq, f.nv, f.nu, f.nbody
        )));
    }
    if m.opt.timestep != f.option.timestep
        || !m
            .opt
            .integrator
            .as_str()
            .eq_ignore_ascii_case(&f.option.integrator)
        || m.opt.iterations != f.option.iterations
        || m.opt.tolerance != f.option.tolerance
    {
        return Err(ConformanceError::Mismatch(format!(
            "model options (timestep {}, {}, iterations {}, tolerance {}) differ from the fixture's ({}, {}, {}, {})",
            m.opt.timestep,
            m.opt.integrator.as_str(),
            m.opt.iterations,
            m.opt.tolerance,
            f.option.timestep,
            f.option.integrator,
            f.option.iterations,
            f.option.tolerance
        )));
    }
    let qs = quat_starts(m);
    let scales: Vec<[f64; 3]> = f
        .cases
        .iter()
        .map(|c| {
            [
                scale_of(c.qpos.iter().flatten()),
                scale_of(c.qvel.iter().flatten()),
                scale_of(c.qacc.iter().flatten()),
            ]
        })
        .collect();

    // ---- one step from every recorded state ----
    let n = f.cases.len() * f.nsteps;
    let mut d = Data::<R>::new(m, n)?;
    let mut w = 0;
    for c in &f.cases {
        for t in 0..f.nsteps {
            let (q, v) = if t == 0 {
                (&c.qpos0, &c.qvel0)
            } else {
                (&c.qpos[t - 1], &c.qvel[t - 1])
            };
            d.set_world(w, q, v);
            d.set_qacc_warmstart(w, &c.qacc_warmstart[t]);
            d.set_ctrl(w, &c.ctrl[t]);
            w += 1;
        }
    }
    step_batch(m, &mut d, 1);
    let mut one = [0.0f64; 3];
    let (mut it_sum, mut it_max) = (0u64, 0u32);
    let mut w = 0;
    for (k, c) in f.cases.iter().enumerate() {
        for t in 0..f.nsteps {
            let mut q = d.qpos(w);
            align_quats(&mut q, &c.qpos[t], &qs);
            upd(&mut one[0], &q, &c.qpos[t], scales[k][0]);
            upd(&mut one[1], &d.qvel(w), &c.qvel[t], scales[k][1]);
            upd(&mut one[2], &d.qacc(w), &c.qacc[t], scales[k][2]);
            let it = d.solver_iterations(w);
            it_sum += it as u64;
            it_max = it_max.max(it);
            w += 1;
        }
    }

    // ---- free rollouts, 50 steps ----
    let nc = f.cases.len();
    let mut d = Data::<R>::new(m, nc)?;
    for (k, c) in f.cases.iter().enumerate() {
        d.set_world(k, &c.qpos0, &c.qvel0);
        d.set_qacc_warmstart(k, &c.qacc_warmstart[0]);
    }
    let mut traj = [0.0f64; 3];
    for t in 0..f.nsteps.min(50) {
        for (k, c) in f.cases.iter().enumerate() {
            d.set_ctrl(k, &c.ctrl[t]);
        }
        step_batch(m, &mut d, 1);
        for (k, c) in f.cases.iter().enumerate() {
            let mut q = d.qpos(k);
            align_quats(&mut q, &c.qpos[t], &qs);
            upd(&mut traj[0], &q, &c.qpos[t], scales[k][0]);
            upd(&mut traj[1], &d.qvel(k), &c.qvel[t], scales[k][1]);
            upd(&mut traj[2], &d.qacc(k), &c.qacc[t], scales[k][2]);
        }
    }

    // ---- snapshots ----
    let mut sr = SnapReport {
        count: f.snapshots.len(),
        ..SnapReport::default()
    };
    if !f.snapshots.is_empty() {
        let mut d = Data::<R>::new(m, f.snapshots.len())?;
        for (k, s) in f.snapshots.iter().enumerate() {
            d.set_world(k, &s.qpos, &s.qvel);
            d.set_qacc_warmstart(k, &s.qacc_warmstart);
            d.set_ctrl(k, &s.ctrl);
        }
        forward_batch(m, &mut d);
        for (k, s) in f.snapshots.iter().enumerate() {
            let mut rows = d.efc_rows(k);
            let cons = d.contacts(k);
            if !s.geom_xpos.is_empty() {
                let gx = d.geom_xpos(k);
                let gm = d.geom_xmat(k);
                for (g, (wp, wm)) in s.geom_xpos.iter().zip(&s.geom_xmat).enumerate() {
                    upd(&mut sr.max_geom_frame_error, &gx[g], wp, 1.0);
                    upd(&mut sr.max_geom_frame_error, &gm[g], wm, 1.0);
                }
            }
            if cons.len() != s.ncon {
                sr.ncon_mismatch += 1;
            } else if s.ncon > 0 {
                // match contacts by geom pair (the nearest point among
                // those of the pair), then list the rows in MuJoCo's order
                let mut used = vec![false; cons.len()];
                let mut order: Vec<Option<usize>> = Vec::new();
                for wc in &s.contacts {
                    let best = cons
                        .iter()
                        .enumerate()
                        .filter(|(i, c)| !used[*i] && c.geom == wc.geom)
                        .map(|(i, c)| {
                            let d2: f64 = (0..3).map(|j| (c.pos[j] - wc.pos[j]).powi(2)).sum();
                            (i, d2)
                        })
                        .min_by(|a, b| a.1.total_cmp(&b.1));
                    let Some((i, _)) = best else {
                        sr.contact_unmatched += 1;
                        order.push(None);
                        continue;
                    };
                    used[i] = true;
                    order.push(Some(i));
                    let c = &cons[i];
                    upd(&mut sr.max_contact_dist_error, &[c.dist], &[wc.dist], 1.0);
                    upd(&mut sr.max_contact_pos_error, &c.pos, &wc.pos, 1.0);
                    upd(
                        &mut sr.max_contact_normal_error,
                        &c.frame[..3],
                        &wc.frame[..3],
                        1.0,
                    );
                    upd(
                        &mut sr.max_contact_tangent_error,
                        &c.frame[3..],
                        &wc.frame[3..],
                        1.0,
                    );
                }
                // rows: the non-contact rows in order, then each matched
                // contact's rows with MuJoCo's contact index as efc_id
                let mut re: Vec<EfcRow> = rows
                    .iter()
                    .filter(|r| r.contact.is_none())
                    .cloned()
                    .collect();
                let mut tail: Vec<(i64, Vec<EfcRow>)> = Vec::new();
                for (wi, (wc, o)) in s.contacts.iter().zip(&order).enumerate() {
                    if let Some(i) = *o {
                        let mut rs: Vec<EfcRow> = rows
                            .iter()
                            .filter(|r| r.contact == Some(i))
                            .cloned()
                            .collect();
                        rs.iter_mut().for_each(|r| r.efc_id = wi);
                        tail.push((wc.efc_address, rs));
                    }
                }
                tail.sort_by_key(|t| t.0);
                re.extend(tail.into_iter().flat_map(|t| t.1));
                rows = re;
            }
            let sc = scale_of(&s.qacc);
            upd(&mut sr.max_qacc_error, &d.qacc(k), &s.qacc, sc);
            let sc = scale_of(&s.qacc_smooth);
            upd(
                &mut sr.max_qacc_smooth_error,
                &d.qacc_smooth(k),
                &s.qacc_smooth,
                sc,
            );
            let sc = scale_of(&s.qfrc_constraint);
            upd(
                &mut sr.max_qfrc_constraint_error,
                &d.qfrc_constraint(k),
                &s.qfrc_constraint,
                sc,
            );
            if rows.len() != s.nefc {
                sr.nefc_mismatch += 1;
                continue;
            }
            let same_ids = rows
                .iter()
                .zip(s.efc_type.iter().zip(&s.efc_id))
                .all(|(r, (t, &id))| r.efc_type == t.as_str() && r.efc_id == id);
            if !same_ids {
                sr.efc_id_mismatch += 1;
                continue;
            }
            let col = |g: fn(&EfcRow) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
            upd(
                &mut sr.max_efc_force_error,
                &col(|r| r.force),
                &s.efc_force,
                scale_of(&s.efc_force),
            );
            upd(
                &mut sr.max_efc_pos_error,
                &col(|r| r.pos),
                &s.efc_pos,
                scale_of(&s.efc_pos),
            );
            upd(
                &mut sr.max_efc_aref_error,
                &col(|r| r.aref),
                &s.efc_aref,
                scale_of(&s.efc_aref),
            );
            for (r, (&dd, &rr)) in rows.iter().zip(s.efc_D.iter().zip(&s.efc_R)) {
                let rel = |a: f64, b: f64| {
                    let e = (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
                    if e.is_nan() {
                        f64::INFINITY
                    } else {
                        e
                    }
                };
                sr.max_efc_D_error = sr.max_efc_D_error.max(rel(r.d, dd));
                sr.max_efc_R_error = sr.max_efc_R_error.max(rel(r.r, rr));
            }
            if rows
                .iter()
                .zip(&s.efc_state)
                .any(|(r, &st)| r.state as i64 != st)
            {
                sr.efc_state_mismatch += 1;
            }
        }
    }
    let precision = if core::mem::size_of::<R::Scalar>() == 4 {
        "f32"
    } else {
        "f64"
    };
    let e = |x: [f64; 3]| Errs {
        qpos: x[0],
        qvel: x[1],
        qacc: x[2],
    };
    Ok(ReportV2 {
        format_version: 2,
        precision: precision.into(),
        cases: nc,
        steps: f.nsteps,
        one_step: e(one),
        trajectory: TrajV2 {
            max_scaled_error_50: e(traj),
        },
        snapshots: sr,
        solver_iterations: Iters {
            mean: if n > 0 { it_sum as f64 / n as f64 } else { 0.0 },
            max: it_max,
        },
    })
}

/// One present constraint row of a world, as MuJoCo lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct EfcRow {
    /// the world's contact (index into [`Data::contacts`]) a contact row
    /// belongs to
    pub contact: Option<usize>,
    /// efc_type (`"friction_dof"`, `"limit_joint"`)
    pub efc_type: &'static str,
    /// efc_id (a contact row: the world's contact index)
    pub efc_id: usize,
    /// efc_pos
    pub pos: f64,
    /// efc_D
    pub d: f64,
    /// efc_R
    pub r: f64,
    /// efc_aref
    pub aref: f64,
    /// efc_force
    pub force: f64,
    /// efc_state code
    pub state: f64,
}

/// One contact of a world (MuJoCo's `mjContact` fields).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactOut {
    /// contact.geom
    pub geom: [usize; 2],
    /// contact.dist
    pub dist: f64,
    /// contact.pos
    pub pos: [f64; 3],
    /// contact.frame (normal first)
    pub frame: [f64; 9],
    /// contact.dim
    pub dim: usize,
    /// whether it has constraint rows (`dist < includemargin`)
    pub rows: bool,
}

impl<R: Real> Data<R> {
    /// The constraint rows present in world `w` after the last forward
    /// pass, in MuJoCo's order (its `efc_*` arrays).
    pub fn efc_rows(&self, w: usize) -> Vec<EfcRow> {
        let (b, l) = self.locate(w);
        let blk = &self.blocks[b];
        let e = &blk.efc;
        let on = |m: R::Mask| (m.bits() >> l) & 1 != 0;
        // a slot's index among the world's present contacts
        let mut index = vec![usize::MAX; self.consts.contacts.len()];
        let mut n = 0;
        for (sl, i) in index.iter_mut().enumerate() {
            if on(blk.contact.present[sl]) {
                *i = n;
                n += 1;
            }
        }
        self.consts
            .rows
            .iter()
            .enumerate()
            .filter(|(r, _)| on(e.present[*r]))
            .map(|(r, row)| EfcRow {
                contact: row.kind.is_contact().then(|| index[row.contact]),
                efc_type: row.kind.efc_type(),
                efc_id: if row.kind.is_contact() {
                    index[row.contact]
                } else {
                    row.id
                },
                pos: e.pos[r].lane(l).into(),
                d: e.D[r].lane(l).into(),
                r: e.R[r].lane(l).into(),
                aref: e.aref[r].lane(l).into(),
                force: e.force[r].lane(l).into(),
                state: e.state[r].lane(l).into(),
            })
            .collect()
    }

    /// The contacts of world `w` after the last forward pass (MuJoCo's
    /// `d->contact`, in slot order: pair by pair).
    pub fn contacts(&self, w: usize) -> Vec<ContactOut> {
        let (b, l) = self.locate(w);
        let blk = &self.blocks[b];
        let cn = &blk.contact;
        self.consts
            .contacts
            .iter()
            .enumerate()
            .filter(|(s, _)| (cn.present[*s].bits() >> l) & 1 != 0)
            .map(|(s, cc)| ContactOut {
                geom: cc.geom,
                dist: cn.dist[s].lane(l).into(),
                pos: cn.pos[s].map(|x| x.lane(l).into()),
                frame: cn.frame[s].map(|x| x.lane(l).into()),
                dim: cc.dim,
                rows: (blk.efc.present[cc.row0].bits() >> l) & 1 != 0,
            })
            .collect()
    }

    /// Newton iterations world `w` took in the last step (summed over its
    /// islands; 0 without constraint rows).
    pub fn solver_iterations(&self, w: usize) -> u32 {
        let (b, l) = self.locate(w);
        self.blocks[b].solver.niter[l]
    }
}
