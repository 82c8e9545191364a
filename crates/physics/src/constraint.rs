//! Constraint rows (MuJoCo's `engine_core_constraint.c`): which of the
//! model's possible rows are present in each world, their Jacobians,
//! impedance, regularisation and reference acceleration.
//!
//! # Lanes
//! A model has a fixed list of possible rows ([`crate::consts::RowC`]:
//! friction loss per dof, a lower and an upper limit per limited
//! hinge/slide joint, one row per limited ball joint, in MuJoCo's order).
//! Every lane evaluates every row; `present` masks the rows MuJoCo would
//! instantiate for that world (a limit within its margin; friction rows
//! always). A ball limit's Jacobian depends on the state: it is computed
//! in every lane (finite for every finite quaternion, the identity
//! included) and kept per lane in [`Efc::jac3`]. An absent row has
//! `D = 0` and zero force, and the solver skips it, so a world's numbers
//! never depend on its neighbours. In a lane where a row is absent, its
//! `pos`, `imp`, `R`, `D`, `efc_vel`, `aref` and force are zero (and a
//! contact row's Jacobian). A row absent from every lane of a block (most
//! contact rows, most of the time) is therefore skipped outright by the
//! contact Jacobians, `reference_constraint` and the solver: skipping
//! changes no lane's bits. Read in order, a world's present rows are exactly
//! MuJoCo's `efc_*` arrays of that world.

use crate::consts::{powr, Consts, RowC, RowKind, MINVAL};
use crate::data::Block;
use crate::real::{Mask, Real};
use crate::spatial::{normalize3, normalize4, quat2vel};

/// MuJoCo's `mjtConstraintState` codes, as stored in `Efc::state`.
pub mod state {
    /// mjCNSTRSTATE_SATISFIED: no force.
    pub const SATISFIED: f64 = 0.0;
    /// mjCNSTRSTATE_QUADRATIC: force `-D jar`.
    pub const QUADRATIC: f64 = 1.0;
    /// mjCNSTRSTATE_LINEARNEG: friction force `+frictionloss`.
    pub const LINEARNEG: f64 = 2.0;
    /// mjCNSTRSTATE_LINEARPOS: friction force `-frictionloss`.
    pub const LINEARPOS: f64 = 3.0;
}

/// The per-lane values of the model's possible constraint rows (MuJoCo's
/// `efc_*` arrays; one entry per possible row, each holding all lanes).
#[derive(Clone, Debug)]
#[allow(non_snake_case)]
pub struct Efc<R: Real> {
    /// per row, the lanes in which the row is present
    pub present: Vec<R::Mask>,
    /// efc_pos: constraint violation (limit: distance to the bound,
    /// negative when beyond it; friction: 0)
    pub pos: Vec<R>,
    /// efc_vel: `J qvel`
    pub vel: Vec<R>,
    /// the impedance `imp` (mj_makeImpedance's KBIP[2])
    pub imp: Vec<R>,
    /// efc_R: regulariser `(1 - imp) / imp * diagApprox` (at least mjMINVAL)
    pub R: Vec<R>,
    /// efc_D: `1 / R` for present rows, 0 for absent ones
    pub D: Vec<R>,
    /// efc_aref: reference acceleration `-B vel - K imp (pos - margin)`
    pub aref: Vec<R>,
    /// efc_force: constraint force (0 for absent rows)
    pub force: Vec<R>,
    /// efc_state: [`state`] codes, as MuJoCo leaves them: with islands
    /// (the default) the states at `qacc_smooth` that the warm start last
    /// evaluated (MuJoCo's island solver does not copy its states back),
    /// without islands the solver's final states
    pub state: Vec<R>,
    /// per lane, the lanes with at least one present row
    pub any: R::Mask,
    /// per row, the Jacobian of a ball joint's limit on the joint's 3
    /// dofs (minus the unit rotation axis; unused for other rows)
    pub jac3: Vec<[R; 3]>,
    /// efc_J of the contact rows: row `r`'s entries on its `RowC::chain`
    /// start at `RowC::jadr` (0 in lanes where the row is absent)
    pub jc: Vec<R>,
    /// per contact slot, whether its rows are already all zero (absent
    /// in every lane since they were last zeroed), so that a contact
    /// absent step after step is not cleared again each step
    pub contact_clear: Vec<bool>,
}

impl<R: Real> Efc<R> {
    /// Zeroed rows for the model.
    pub fn new(c: &Consts<R>) -> Self {
        let n = c.rows.len();
        let z = R::default();
        Efc {
            present: vec![R::Mask::NONE; n],
            pos: vec![z; n],
            vel: vec![z; n],
            imp: vec![z; n],
            R: vec![z; n],
            D: vec![z; n],
            aref: vec![z; n],
            force: vec![z; n],
            state: vec![z; n],
            any: R::Mask::NONE,
            jac3: vec![[z; 3]; n],
            jc: vec![z; c.njc],
            contact_clear: vec![true; c.contacts.len()],
        }
    }
}

/// getimpedance: the impedance at violation `pos` with margin `margin`
/// (the sigmoid of solimp: `dmin` at 0, `dmax` beyond `width`).
#[inline(always)]
fn impedance<R: Real>(row: &crate::consts::RowC<R>, pos: R, margin: R) -> R {
    if row.imp_is_flat {
        return row.imp_flat;
    }
    let s = &row.solimp;
    let one = R::splat(1.0);
    let z = R::default();
    let x = ((pos - margin) / s[2]).abs();
    let p = row.power;
    let y = if p == 1.0 {
        x
    } else {
        // below the midpoint: a x^p, above: 1 - b (1-x)^p
        let y_lo = row.imp_a * powr(x, p);
        let y_hi = one - row.imp_b * powr(one - x, p);
        R::blend(x.le_mask(s[3]), y_lo, y_hi)
    };
    let imp = s[0] + y * (s[1] - s[0]);
    // saturated: x >= 1 gives dmax, x <= 0 gives dmin
    let imp = R::blend(x.ge_mask(one), s[1], imp);
    R::blend(x.le_mask(z), s[0], imp)
}

/// (qpos, geom_xpos, geom_xmat, cdof) => (contacts, efc present, pos, imp, R, D, contact efc_J)
///
/// mj_collision (the candidate pairs' contacts, [`crate::collision`]),
/// then mj_makeConstraint without the Jacobian assembly (the rows' Jacobians
/// are the constants of `Consts::rows`, except a ball limit's, see
/// [`ball_angle_jac`]), then mj_diagApprox and mj_makeImpedance: a limit
/// row is present where the distance to its bound is below its margin
/// (`dist = qpos - lo` for the lower side, `hi - qpos` for the upper,
/// `max(range) - angle` for a ball joint), a friction loss row always; `R = max(mjMINVAL,
/// (1 - imp) diagApprox / imp)`, `D = 1 / R`.
#[inline(always)]
pub fn make_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    if !c.pairs.is_empty() {
        crate::collision::collision(c, b);
    }
    let z = R::default();
    let one = R::splat(1.0);
    let minval = R::splat(MINVAL);
    let e = &mut b.efc;
    e.any = R::Mask::NONE;
    for (r, row) in c.rows.iter().enumerate() {
        let (pos, present) = match row.kind {
            RowKind::ContactFrictionless | RowKind::ContactPyramidal => continue,
            RowKind::FrictionDof => (z, R::Mask::ALL),
            RowKind::LimitLower => {
                let d = b.qpos[row.qposadr] - row.bound;
                (d, d.lt_mask(row.margin))
            }
            RowKind::LimitUpper => {
                let d = row.bound - b.qpos[row.qposadr];
                (d, d.lt_mask(row.margin))
            }
            RowKind::LimitBall => {
                let (angle, jac) = ball_angle_jac(&b.qpos, row.qposadr);
                e.jac3[r] = jac;
                let d = row.bound - angle;
                (d, d.lt_mask(row.margin))
            }
        };
        e.present[r] = present;
        if present.none() {
            // absent in every lane: the values the blends below give
            e.pos[r] = z;
            e.imp[r] = z;
            e.R[r] = z;
            e.D[r] = z;
            continue;
        }
        let imp = impedance(row, pos, row.margin);
        // mju_max(mjMINVAL, (1 - imp) diagApprox / imp)
        let rr = (one - imp) * row.diag_a / imp;
        let rr = R::blend(minval.ge_mask(rr), minval, rr);
        e.any |= present;
        e.pos[r] = R::blend(present, pos, z);
        e.imp[r] = R::blend(present, imp, z);
        e.R[r] = R::blend(present, rr, z);
        e.D[r] = R::blend(present, one / rr, z);
    }
    make_contact_rows(c, b);
}

/// (contacts, cdof, subtree_com) => (the contact rows' present, pos, efc_J, imp, R, D)
///
/// mj_instantiateContact, mj_diagApprox and mj_makeImpedance for the
/// contact slots: a contact's rows are present where it exists and `dist
/// < includemargin`; its Jacobian difference `J(body 2) - J(body 1)` at
/// `contact.pos` (translation, and rotation for condim 4 and 6) turned
/// into the contact frame, then the pyramid's edges `J_n +- mu_k J_k`
/// (condim 1: `J_n` alone). All rows of a contact share `pos = dist` and
/// the impedance; pyramidal rows all get MuJoCo's `R = 2 mu^2 R_0` with
/// `mu = friction[0] sqrt(R_1 / R_0)`, `R_1 = R_0 / impratio`.
#[inline(always)]
fn make_contact_rows<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let one = R::splat(1.0);
    let two = R::splat(2.0);
    let minval = R::splat(MINVAL);
    for (s, cc) in c.contacts.iter().enumerate() {
        let dist = b.contact.dist[s];
        let on = b.contact.present[s] & dist.lt_mask(cc.includemargin);
        if on.none() {
            // no lane has this contact's rows: all their values are zero,
            // as they are in the absent lanes of a present row (already
            // so if they were absent at the last step too)
            let e = &mut b.efc;
            if e.contact_clear[s] {
                continue;
            }
            e.contact_clear[s] = true;
            for r in cc.row0..cc.row0 + cc.nrow {
                let row = &c.rows[r];
                e.jc[row.jadr..row.jadr + row.chain.len()].fill(z);
                e.present[r] = R::Mask::NONE;
                e.pos[r] = z;
                e.imp[r] = z;
                e.R[r] = z;
                e.D[r] = z;
            }
            continue;
        }
        let fr = b.contact.frame[s];
        let off = crate::spatial::sub3(b.contact.pos[s], b.subtree_com[c.body[cc.body].root]);
        let e = &mut b.efc;
        e.contact_clear[s] = false;
        let dot = |a: &[R], v: [R; 3]| a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
        for (k, &d) in cc.chain.iter().enumerate() {
            let cd = &b.cdof[d];
            let ang = [cd[0], cd[1], cd[2]];
            let t = crate::spatial::cross3(ang, off);
            let jp = [
                (cd[3] + t[0]) * cc.sign,
                (cd[4] + t[1]) * cc.sign,
                (cd[5] + t[2]) * cc.sign,
            ];
            let jn = dot(&fr[0..3], jp);
            if cc.dim == 1 {
                let row = &c.rows[cc.row0];
                e.jc[row.jadr + k] = R::blend(on, jn, z);
                continue;
            }
            let jr = [ang[0] * cc.sign, ang[1] * cc.sign, ang[2] * cc.sign];
            for j in 0..cc.dim - 1 {
                let jt = if j < 2 {
                    dot(&fr[3 * (j + 1)..3 * (j + 2)], jp)
                } else {
                    dot(&fr[3 * (j - 2)..3 * (j - 1)], jr)
                };
                let f = R::splat(cc.friction[j]);
                let rp = &c.rows[cc.row0 + 2 * j];
                let rm = &c.rows[cc.row0 + 2 * j + 1];
                e.jc[rp.jadr + k] = R::blend(on, jn + f * jt, z);
                e.jc[rm.jadr + k] = R::blend(on, jn + -f * jt, z);
            }
        }
        let row0 = &c.rows[cc.row0];
        let imp = impedance(row0, dist, row0.margin);
        let r0 = (one - imp) * row0.diag_a / imp;
        let r0 = R::blend(minval.ge_mask(r0), minval, r0);
        let rr = if cc.dim == 1 {
            r0
        } else {
            let r1 = r0 / cc.impratio;
            let mu = cc.mu0 * (r1 / r0).sqrt();
            two * mu * mu * r0
        };
        let d = R::blend(on, one / rr, z);
        e.any |= on;
        let (pos, imp, rr) = (
            R::blend(on, dist, z),
            R::blend(on, imp, z),
            R::blend(on, rr, z),
        );
        for r in cc.row0..cc.row0 + cc.nrow {
            e.present[r] = on;
            e.pos[r] = pos;
            e.imp[r] = imp;
            e.R[r] = rr;
            e.D[r] = d;
        }
    }
}

/// (qvel, efc pos, imp) => (efc vel, aref)
///
/// mj_referenceConstraint: `efc_vel = J qvel`, `aref = -B vel - K imp
/// (pos - margin)`; both zero where the row is absent.
#[inline(always)]
pub fn reference_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let e = &mut b.efc;
    for (r, row) in c.rows.iter().enumerate() {
        let on = e.present[r];
        if on.none() {
            e.vel[r] = z;
            e.aref[r] = z;
            continue;
        }
        let vel = j_dot(row, e, r, &b.qvel);
        let aref = -row.b * vel - row.k * e.imp[r] * (e.pos[r] - row.margin);
        e.vel[r] = R::blend(on, vel, z);
        e.aref[r] = R::blend(on, aref, z);
    }
}

/// A ball joint's rotation angle and limit Jacobian at the quaternion
/// `qpos[adr..adr + 4]` (mj_instantiateLimit): the quaternion normalised
/// (mju_normalize4), turned into a rotation vector (mju_quat2Vel, angle in
/// `(-pi, pi]`), whose norm is the angle (in `[0, pi]`) and whose
/// direction, negated, is the Jacobian. At the identity (a rotation
/// vector below mjMINVAL) the direction is mju_normalize3's `(1, 0, 0)`,
/// as in MuJoCo: the Jacobian stays a finite unit vector in every lane.
#[inline(always)]
pub fn ball_angle_jac<R: Real>(qpos: &[R], adr: usize) -> (R, [R; 3]) {
    let q = normalize4([qpos[adr], qpos[adr + 1], qpos[adr + 2], qpos[adr + 3]]);
    let (axis, angle) = normalize3(quat2vel(q));
    (angle, [-axis[0], -axis[1], -axis[2]])
}

/// `J x` for row `r` (`row`; a ball limit's Jacobian is `e.jac3[r]`, a
/// contact row's `e.jc` on its chain).
#[inline(always)]
pub fn j_dot<R: Real>(row: &RowC<R>, e: &Efc<R>, r: usize, x: &[R]) -> R {
    match row.kind {
        RowKind::LimitBall => {
            let (j3, d) = (&e.jac3[r], row.dof);
            j3[0] * x[d] + j3[1] * x[d + 1] + j3[2] * x[d + 2]
        }
        RowKind::ContactFrictionless | RowKind::ContactPyramidal => {
            let j = &e.jc[row.jadr..row.jadr + row.chain.len()];
            let mut s = R::default();
            for (k, &d) in row.chain.iter().enumerate() {
                s += j[k] * x[d];
            }
            s
        }
        _ => row.jac * x[row.dof],
    }
}

/// `out += J' f` for row `r` in the lanes of `pm` (`J' f` blended with
/// zero, so lanes outside `pm` add `+0`).
#[inline(always)]
pub fn j_add<R: Real>(row: &RowC<R>, e: &Efc<R>, r: usize, pm: R::Mask, f: R, out: &mut [R]) {
    let z = R::default();
    match row.kind {
        RowKind::LimitBall => {
            let (j3, d) = (&e.jac3[r], row.dof);
            for k in 0..3 {
                out[d + k] += R::blend(pm, j3[k] * f, z);
            }
        }
        RowKind::ContactFrictionless | RowKind::ContactPyramidal => {
            let j = &e.jc[row.jadr..row.jadr + row.chain.len()];
            for (k, &d) in row.chain.iter().enumerate() {
                out[d] += R::blend(pm, j[k] * f, z);
            }
        }
        _ => out[row.dof] += R::blend(pm, row.jac * f, z),
    }
}

/// `H += J' d J` for row `r`, `H` in `qM`'s sparse layout (a ball
/// joint's dofs are a chain, `dof + i`'s parent is `dof + i - 1`, so its
/// 3x3 block lies inside that sparsity: entry `(dof + i, dof + k)`, `k <=
/// i`, at `m_adr[dof + i] + i - k`; a contact row's chain likewise, entry
/// `(chain[i], chain[k])` at `m_adr[chain[i]] + i - k`).
#[inline(always)]
pub fn j_hess<R: Real>(c: &Consts<R>, row: &RowC<R>, e: &Efc<R>, r: usize, d: R, h: &mut [R]) {
    match row.kind {
        RowKind::LimitBall => {
            let (j3, dof) = (&e.jac3[r], row.dof);
            for i in 0..3 {
                let adr = c.m_adr[dof + i];
                for k in 0..=i {
                    h[adr + i - k] += j3[i] * d * j3[k];
                }
            }
        }
        RowKind::ContactFrictionless | RowKind::ContactPyramidal => {
            let j = &e.jc[row.jadr..row.jadr + row.chain.len()];
            for (i, &di) in row.chain.iter().enumerate() {
                let adr = c.m_adr[di];
                let jd = j[i] * d;
                // entry adr + i - k with j[k], k = 0..=i
                for (hk, &jk) in h[adr..=adr + i].iter_mut().rev().zip(&j[..=i]) {
                    *hk += jd * jk;
                }
            }
        }
        _ => h[c.m_adr[row.dof]] += row.jac * d * row.jac,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::F64x8;
    use crate::spatial::axis_angle_quat;
    use std::f64::consts::PI;

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn ball_angle_and_jacobian_edge_cases() {
        // identity: angle 0, mju_normalize3's axis (1, 0, 0), negated
        assert_eq!(
            ball_angle_jac(&[1.0f64, 0.0, 0.0, 0.0], 0),
            (0.0, [-1.0, 0.0, 0.0])
        );
        // an unnormalised quaternion is normalised first; a zero one is
        // the identity (mju_normalize4)
        let (a, j) = ball_angle_jac(&[0.0f64, 0.0, 0.0, 0.0], 0);
        assert_eq!((a, j), (0.0, [-1.0, 0.0, 0.0]));
        let n = [0.48f64, -0.6, 0.64];
        for t in [1e-12, 0.7, 2.0, PI - 1e-6] {
            let q = axis_angle_quat(n, t);
            for s in [1.0, -1.0, 3.0] {
                let (a, j) = ball_angle_jac(&q.map(|x| s * x), 0);
                assert!((a - t).abs() < 1e-15 * t.max(1.0) * 4.0, "t {t} s {s}: {a}");
                for k in 0..3 {
                    assert!((j[k] + n[k]).abs() < 1e-12, "t {t} s {s}: {j:?}");
                }
            }
        }
        // beyond half a turn: the angle of the short way, axis flipped
        let (a, j) = ball_angle_jac(&axis_angle_quat(n, PI + 0.25), 0);
        assert!((a - (PI - 0.25)).abs() < 1e-15);
        for k in 0..3 {
            assert!((j[k] - n[k]).abs() < 1e-15, "{j:?}");
        }
        // the Jacobian is the angle's gradient along the body-frame rotation
        let q = crate::spatial::normalize4([0.8f64, 0.1, -0.4, 0.3]);
        let (_, j) = ball_angle_jac(&q, 0);
        let h = 1e-6;
        for k in 0..3 {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            let ang = |eps: f64| {
                ball_angle_jac(&crate::spatial::quat_mul(q, axis_angle_quat(e, eps)), 0).0
            };
            // -J is d(angle)/d(rotation)
            let fd = (ang(h) - ang(-h)) / (2.0 * h);
            assert!((-j[k] - fd).abs() < 1e-8, "{k}: {} vs {fd}", -j[k]);
        }
        // lanes: every lane its own quaternion, the same bits as alone
        let qs: [[f64; 4]; 8] = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            axis_angle_quat(n, 0.5),
            axis_angle_quat(n, PI + 0.25),
            [f64::NAN, 0.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.5, 0.5, -0.5, 0.5],
        ];
        let lanes: Vec<F64x8> = (0..4)
            .map(|i| F64x8::from_f64_lanes(|l| qs[l][i]))
            .collect();
        let (al, jl) = ball_angle_jac(&lanes, 0);
        for (l, q) in qs.iter().enumerate() {
            let (a, j) = ball_angle_jac(q, 0);
            assert_eq!(al.lane(l).to_bits(), a.to_bits(), "lane {l}");
            for k in 0..3 {
                assert_eq!(jl[k].lane(l).to_bits(), j[k].to_bits(), "lane {l}");
            }
            if l != 4 {
                assert!(a.is_finite() && j.iter().all(|x| x.is_finite()), "lane {l}");
            }
        }
    }
}
