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
//! never depend on its neighbours. Read in order, a world's present rows
//! are exactly MuJoCo's `efc_*` arrays of that world.

use crate::consts::{Consts, RowC, RowKind, MINVAL};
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
        }
    }
}

/// getimpedance's `power(a, e)`: `a` for e = 1, `a * a` for e = 2, other
/// (integer) powers by repeated multiplication (`Model::check_supported`
/// refuses non-integer `solimp` powers).
#[inline(always)]
fn powr<R: Real>(a: R, e: f64) -> R {
    if e == 1.0 {
        a
    } else if e == 2.0 {
        a * a
    } else {
        let n = e as i64;
        if n <= 0 {
            return R::splat(1.0);
        }
        let mut r = a;
        for _ in 1..n {
            r *= a;
        }
        r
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
        // below the midpoint: a x^p with a = 1 / mid^(p-1)
        let a = one / powr(s[3], p - 1.0);
        let y_lo = a * powr(x, p);
        // above: 1 - b (1-x)^p with b = 1 / (1-mid)^(p-1)
        let b = one / powr(one - s[3], p - 1.0);
        let y_hi = one - b * powr(one - x, p);
        R::blend(x.le_mask(s[3]), y_lo, y_hi)
    };
    let imp = s[0] + y * (s[1] - s[0]);
    // saturated: x >= 1 gives dmax, x <= 0 gives dmin
    let imp = R::blend(x.ge_mask(one), s[1], imp);
    R::blend(x.le_mask(z), s[0], imp)
}

/// (qpos) => (efc present, pos, imp, R, D)
///
/// mj_makeConstraint without the Jacobian assembly (the rows' Jacobians
/// are the constants of `Consts::rows`, except a ball limit's, see
/// [`ball_angle_jac`]), then mj_diagApprox and mj_makeImpedance: a limit
/// row is present where the distance to its bound is below its margin
/// (`dist = qpos - lo` for the lower side, `hi - qpos` for the upper,
/// `max(range) - angle` for a ball joint), a friction loss row always; `R = max(mjMINVAL,
/// (1 - imp) diagApprox / imp)`, `D = 1 / R`.
#[inline(always)]
pub fn make_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let one = R::splat(1.0);
    let minval = R::splat(MINVAL);
    let e = &mut b.efc;
    e.any = R::Mask::NONE;
    for (r, row) in c.rows.iter().enumerate() {
        let (pos, present) = match row.kind {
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
        let imp = impedance(row, pos, row.margin);
        // mju_max(mjMINVAL, (1 - imp) diagApprox / imp)
        let rr = (one - imp) * row.diag_a / imp;
        let rr = R::blend(minval.ge_mask(rr), minval, rr);
        e.present[r] = present;
        e.any |= present;
        e.pos[r] = pos;
        e.imp[r] = imp;
        e.R[r] = rr;
        e.D[r] = R::blend(present, one / rr, z);
    }
}

/// (qvel, efc pos, imp) => (efc vel, aref)
///
/// mj_referenceConstraint: `efc_vel = J qvel`, `aref = -B vel - K imp
/// (pos - margin)`.
#[inline(always)]
pub fn reference_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let e = &mut b.efc;
    for (r, row) in c.rows.iter().enumerate() {
        let vel = j_dot(row, &e.jac3[r], &b.qvel);
        e.vel[r] = vel;
        e.aref[r] = -row.b * vel - row.k * e.imp[r] * (e.pos[r] - row.margin);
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

/// `J x` for row `row` (its per-lane Jacobian `j3` for a ball limit).
#[inline(always)]
pub fn j_dot<R: Real>(row: &RowC<R>, j3: &[R; 3], x: &[R]) -> R {
    if row.kind == RowKind::LimitBall {
        let d = row.dof;
        j3[0] * x[d] + j3[1] * x[d + 1] + j3[2] * x[d + 2]
    } else {
        row.jac * x[row.dof]
    }
}

/// `out += J' f` for row `row` in the lanes of `pm` (`J' f` blended with
/// zero, so lanes outside `pm` add `+0`).
#[inline(always)]
pub fn j_add<R: Real>(row: &RowC<R>, j3: &[R; 3], pm: R::Mask, f: R, out: &mut [R]) {
    let z = R::default();
    if row.kind == RowKind::LimitBall {
        let d = row.dof;
        for k in 0..3 {
            out[d + k] += R::blend(pm, j3[k] * f, z);
        }
    } else {
        out[row.dof] += R::blend(pm, row.jac * f, z);
    }
}

/// `H += J' d J` for row `row`, `H` in `qM`'s sparse layout (a ball
/// joint's dofs are a chain, `dof + i`'s parent is `dof + i - 1`, so its
/// 3x3 block lies inside that sparsity: entry `(dof + i, dof + k)`, `k <=
/// i`, at `m_adr[dof + i] + i - k`).
#[inline(always)]
pub fn j_hess<R: Real>(c: &Consts<R>, row: &RowC<R>, j3: &[R; 3], d: R, h: &mut [R]) {
    if row.kind == RowKind::LimitBall {
        let dof = row.dof;
        for i in 0..3 {
            let adr = c.m_adr[dof + i];
            for k in 0..=i {
                h[adr + i - k] += j3[i] * d * j3[k];
            }
        }
    } else {
        h[c.m_adr[row.dof]] += row.jac * d * row.jac;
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
