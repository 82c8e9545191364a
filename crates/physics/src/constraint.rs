//! Constraint rows (MuJoCo's `engine_core_constraint.c`): which of the
//! model's possible rows are present in each world, their Jacobians,
//! impedance, regularisation and reference acceleration.
//!
//! # Lanes
//! A model has a fixed list of possible rows ([`crate::consts::RowC`]:
//! friction loss per dof, a lower and an upper limit per limited
//! hinge/slide joint, in MuJoCo's order). Every lane evaluates every
//! row; `present` masks the rows MuJoCo would instantiate for that world
//! (a limit within its margin; friction rows always). An absent row has
//! `D = 0` and zero force, and the solver skips it, so a world's numbers
//! never depend on its neighbours. Read in order, a world's present rows
//! are exactly MuJoCo's `efc_*` arrays of that world.

use crate::consts::{Consts, RowKind, MINVAL};
use crate::data::Block;
use crate::real::{Mask, Real};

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
/// are the constants of `Consts::rows`), then mj_diagApprox and
/// mj_makeImpedance: a limit row is present where the distance to its
/// bound is below its margin (`dist = qpos - lo` for the lower side, `hi -
/// qpos` for the upper), a friction loss row always; `R = max(mjMINVAL,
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
        let vel = row.jac * b.qvel[row.dof];
        e.vel[r] = vel;
        e.aref[r] = -row.b * vel - row.k * e.imp[r] * (e.pos[r] - row.margin);
    }
}
