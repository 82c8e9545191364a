//! MuJoCo's primal Newton constraint solver (`engine_solver.c`,
//! `mj_solPrimal` with `flg_Newton`, and `engine_forward.c`'s `warmstart`
//! and `mj_fwdConstraint`), on SIMD lanes.
//!
//! # The lane rule
//! Every lane runs MuJoCo's algorithm on its own world: its own warm
//! start, its own stopping rule (scaled improvement, gradient and Newton
//! decrement below `tolerance`, at most `iterations`), its own line search
//! (MuJoCo's `PrimalSearch`: a Newton step, then a one-sided search, then
//! bracketing, at most `ls_iterations` evaluations). The lanes of a block
//! advance in lockstep: a lane that has stopped (or whose line search has
//! finished) is frozen by a mask while the others go on, and every update
//! is a masked blend, so a lane's numbers are those it would get alone: a
//! world's bits never depend on the other worlds of its block, on the
//! batch size or on the thread count. That is what lets
//! [`crate::step_batch`] pack the worlds that have rows from several
//! blocks into one scratch block for the solver
//! ([`crate::forward::constraint_group`]): a world gets the same bits in
//! any lane of any block.
//!
//! # Islands
//! With island discovery on (MuJoCo's default), each constraint tree with
//! rows present in a lane is solved on its own dofs and rows, scaled by
//! the inverse of its trace of `M`, as `mj_solNewton_island` does; dofs of
//! trees without rows get `qacc_smooth`. Joint-space rows never couple
//! trees, so every island is one tree.
//!
//! # Rows present, states changed
//! A block's solver works only on the rows present in at least one of its
//! lanes (listed once per solve in `SolverScratch::rows_on`); the others
//! hold zeros in every lane, so skipping them changes no bits. Each Newton
//! iteration narrows that list to the rows present in a lane still
//! iterating (`SolverScratch::rows_act`): a lane that has stopped is
//! frozen by the masks, and to the others such a row is absent. During a
//! solve the Hessian is a function of the rows' states alone (`qM` and
//! `efc_D` are fixed): after a step in which no moving lane's state
//! changed, the factor already held is the one a refactorisation would
//! give, bit for bit, and it is kept.
//!
//! # Differences from MuJoCo
//! The Hessian `M + J' D J` is refactorised after each step where some
//! state changed instead of MuJoCo's rank-one Cholesky updates, and
//! factorised as `L'DL` in the sparsity of `qM` (joint-space rows add
//! nothing outside it) instead of as a dense Cholesky, scaling by each
//! pivot's reciprocal: the same matrix, different round-off. In `f32`
//! lanes only, the line search also stops where the derivative is below
//! its own round-off (see [`Real::LS_ROUNDOFF`]): measured on `limits_arm`
//! with random controls, 7% of the `f32` lanes' line searches spent all 50
//! of `ls_iterations` on noise before this (none in `f64`), and a block
//! runs as long as its slowest lane.

use crate::constraint::{j_add, j_dot, j_hess, state};
use crate::consts::{Consts, RowKind, MINVAL};
use crate::data::Block;
use crate::real::{Mask, Real};
use crate::simd::{dispatch, Kernel};
use crate::smooth::{factor_i_range, mul_m_range, solve_ld_range};

/// The solver's preallocated scratch (one per block).
#[derive(Clone, Debug)]
#[allow(non_snake_case)]
pub struct SolverScratch<R: Real> {
    /// M qacc (nv)
    pub Ma: Vec<R>,
    /// M search (nv)
    pub Mv: Vec<R>,
    /// gradient `M qacc - qfrc_smooth - qfrc_constraint` (nv)
    pub grad: Vec<R>,
    /// preconditioned gradient `H^-1 grad` (nv)
    pub Mgrad: Vec<R>,
    /// search direction (nv)
    pub search: Vec<R>,
    /// `J qacc - aref` per row
    pub Jaref: Vec<R>,
    /// `J search` per row
    pub Jv: Vec<R>,
    /// the line search's rows other than friction loss, packed in row
    /// order (capacity: every row, so filling it never allocates)
    pub ls_rows: Vec<LsRow<R>>,
    /// the Hessian `M + J' D J`, factorised (nM, qM's layout)
    pub H: Vec<R>,
    /// 1 / diag of the Hessian factor (nv)
    pub Hdiaginv: Vec<R>,
    /// per constraint tree, the lanes in which it has rows (an island)
    pub island: Vec<R::Mask>,
    /// solver iterations of the last step or forward pass, per lane
    /// (summed over islands and RK4 stages)
    pub niter: Vec<u32>,
    /// the rows present in at least one lane, in row order (capacity:
    /// every row, so filling it never allocates)
    pub rows_on: Vec<usize>,
    /// the same rows grouped by constraint tree (each tree's in its
    /// order), the islands' row lists
    pub rows_isl: Vec<usize>,
    /// of an island's rows, those present in a lane still iterating (a
    /// Newton iteration's row list; capacity: every row)
    pub rows_act: Vec<usize>,
    /// per row, its state at `qacc_smooth` (the warm start's evaluation),
    /// which `efc_state` receives with islands on
    pub state_smooth: Vec<R>,
}

impl<R: Real> SolverScratch<R> {
    /// Zeroed scratch for the model.
    pub fn new(c: &Consts<R>) -> Self {
        let (nv, nr) = (c.nv, c.rows.len());
        let z = R::default();
        let nm = if nr > 0 { c.nm } else { 0 };
        SolverScratch {
            Ma: vec![z; nv],
            Mv: vec![z; nv],
            grad: vec![z; nv],
            Mgrad: vec![z; nv],
            search: vec![z; nv],
            Jaref: vec![z; nr],
            Jv: vec![z; nr],
            ls_rows: Vec::with_capacity(nr),
            H: vec![z; nm],
            Hdiaginv: vec![z; if nr > 0 { nv } else { 0 }],
            niter: vec![0; R::LANES],
            island: vec![R::Mask::NONE; c.trees.len()],
            rows_on: Vec::with_capacity(nr),
            rows_isl: Vec::with_capacity(nr),
            rows_act: Vec::with_capacity(nr),
            state_smooth: vec![z; nr],
        }
    }
}

/// A line-search point (MuJoCo's `mjPrimalPnt`), all lanes.
#[derive(Clone, Copy, Debug)]
struct Pnt<R: Real> {
    alpha: R,
    cost: R,
    d0: R,
    d1: R,
}

impl<R: Real> Pnt<R> {
    #[inline(always)]
    fn blend(mask: R::Mask, a: Pnt<R>, b: Pnt<R>) -> Pnt<R> {
        Pnt {
            alpha: R::blend(mask, a.alpha, b.alpha),
            cost: R::blend(mask, a.cost, b.cost),
            d0: R::blend(mask, a.d0, b.d0),
            d1: R::blend(mask, a.d1, b.d1),
        }
    }
}

/// One quadratic row (a limit or contact row) as the line search reads it
/// at every point: `Jaref` and `J search` at the start of the search and
/// PrimalPrepare's quadratic coefficients. Where the row is absent in a
/// lane, `a0`, `q1`, `q2` and `cost0` hold `+0` there, so that the lane adds
/// exactly the `+0` it would add with the presence mask applied.
#[derive(Clone, Copy, Debug)]
pub struct LsRow<R: Real> {
    /// `Jaref` at `alpha = 0`
    start: R,
    /// `J search`
    dir: R,
    /// `q0 - cost0`: what the constant coefficient gains where the row is active
    a0: R,
    /// the linear coefficient `Jv D Jaref`
    q1: R,
    /// the quadratic coefficient `0.5 Jv D Jv`
    q2: R,
    /// the row's cost at `alpha = 0` (`q0` where `Jaref < 0`, else 0)
    cost0: R,
}

/// The dofs and rows one solve works on, and its scale.
struct Island<'a, R: Real> {
    d0: usize,
    d1: usize,
    rows: &'a [usize],
    scale: R,
}

/// Huber cost of one friction row at `x` (frictionCost).
#[inline(always)]
fn friction_cost<R: Real>(x: R, f: R, rf: R, d: R) -> R {
    let half = R::splat(0.5);
    let quad = half * d * x * x;
    let neg = f * (-half * rf - x);
    let pos = f * (-half * rf + x);
    // -Rf < x < Rf: quadratic; x <= -Rf: negative; else positive
    let inside = (-rf).lt_mask(x) & x.lt_mask(rf);
    R::blend(inside, quad, R::blend(x.le_mask(-rf), neg, pos))
}

/// `cost(x) - cost(start)` of one friction row (frictionCostDif).
#[inline(always)]
fn friction_cost_dif<R: Real>(start: R, x: R, f: R, rf: R, d: R) -> R {
    let half = R::splat(0.5);
    let in_s = (-rf).lt_mask(start) & start.lt_mask(rf);
    let neg_s = !in_s & start.le_mask(-rf);
    let pos_s = !in_s & !neg_s;
    let in_x = (-rf).lt_mask(x) & x.lt_mask(rf);
    let neg_x = !in_x & x.le_mask(-rf);
    let pos_x = !in_x & !neg_x;
    let general = friction_cost(x, f, rf, d) - friction_cost(start, f, rf, d);
    let r = R::blend(pos_s & pos_x, f * (x - start), general);
    let r = R::blend(neg_s & neg_x, f * (start - x), r);
    R::blend(in_s & in_x, half * d * (x - start) * (x + start), r)
}

/// Σ a_i b_i over `d0..d1`.
#[inline(always)]
fn dot<R: Real>(a: &[R], b: &[R], d0: usize, d1: usize) -> R {
    let mut s = R::default();
    for i in d0..d1 {
        s += a[i] * b[i];
    }
    s
}

/// One row's force, state and cost at `jar = J qacc - aref`
/// (mj_constraintUpdate's cases): friction loss rows are linear beyond
/// `+-R frictionloss` and quadratic inside; limit rows are satisfied (no
/// force) for `jar >= 0`, quadratic below.
#[inline(always)]
fn row_update<R: Real>(kind: RowKind, jar: R, d: R, r: R, f: R) -> (R, R, R) {
    let z = R::default();
    let half = R::splat(0.5);
    let quad_force = -d * jar;
    match kind {
        RowKind::FrictionDof => {
            let rf = r * f;
            let neg = jar.le_mask(-rf);
            let pos = !neg & jar.ge_mask(rf);
            let lin_cost_neg = -half * r * f * f - f * jar;
            let lin_cost_pos = -half * r * f * f + f * jar;
            let qc = half * d * jar * jar;
            let force = R::blend(neg, f, R::blend(pos, -f, quad_force));
            let st = R::blend(
                neg,
                R::splat(state::LINEARNEG),
                R::blend(pos, R::splat(state::LINEARPOS), R::splat(state::QUADRATIC)),
            );
            let cost = R::blend(neg, lin_cost_neg, R::blend(pos, lin_cost_pos, qc));
            (force, st, cost)
        }
        _ => {
            let sat = jar.ge_mask(z);
            let force = R::blend(sat, z, quad_force);
            let st = R::blend(sat, R::splat(state::SATISFIED), R::splat(state::QUADRATIC));
            let cost = R::blend(sat, z, half * d * jar * jar);
            (force, st, cost)
        }
    }
}

/// mj_constraintUpdate on the island's rows for the lanes in `mask`:
/// states and forces from `Jaref`, `qfrc_constraint` on the island's dofs,
/// and the cost (constraint + Gauss, as PrimalUpdateConstraint adds it).
/// Returns the cost and the lanes of `mask` in which some row's state
/// changed (where none did, the Hessian `M + J' D J` is unchanged).
#[inline(always)]
fn update_constraint<R: Real>(
    c: &Consts<R>,
    b: &mut Block<R>,
    isl: &Island<R>,
    mask: R::Mask,
) -> (R, R::Mask) {
    let z = R::default();
    let half = R::splat(0.5);
    let mut s = z;
    let mut changed = R::Mask::NONE;
    // qfrc_constraint = J' force on the island's dofs, rows in order
    for i in isl.d0..isl.d1 {
        b.qfrc_constraint[i] = R::blend(mask, z, b.qfrc_constraint[i]);
    }
    let e = &mut b.efc;
    let sv = &b.solver;
    for &r in isl.rows {
        let row = &c.rows[r];
        let pm = e.present[r] & mask;
        if pm.none() {
            continue;
        }
        let (force, st, cost) = row_update(row.kind, sv.Jaref[r], e.D[r], e.R[r], row.frictionloss);
        changed |= pm & !st.eq_mask(e.state[r]);
        e.force[r] = R::blend(pm, force, e.force[r]);
        e.state[r] = R::blend(pm, st, e.state[r]);
        s += R::blend(pm, cost, z);
        j_add(row, e, r, pm, e.force[r], &mut b.qfrc_constraint);
    }
    // Gauss: 0.5 (Ma - qfrc_smooth)' (qacc - qacc_smooth)
    let mut g = z;
    for i in isl.d0..isl.d1 {
        g += half * (sv.Ma[i] - b.qfrc_smooth[i]) * (b.qacc[i] - b.qacc_smooth[i]);
    }
    (s + g, changed)
}

/// grad = Ma - qfrc_smooth - qfrc_constraint on the island (lanes in `mask`).
#[inline(always)]
fn update_grad<R: Real>(b: &mut Block<R>, isl: &Island<R>, mask: R::Mask) {
    for i in isl.d0..isl.d1 {
        let g = b.solver.Ma[i] - b.qfrc_smooth[i] - b.qfrc_constraint[i];
        b.solver.grad[i] = R::blend(mask, g, b.solver.grad[i]);
    }
}

/// H = M + J' D J (D of quadratic rows only), factorised (MakeHessian +
/// FactorizeHessian), for the lanes in `mask`.
#[inline(always)]
fn make_hessian<R: Real>(c: &Consts<R>, b: &mut Block<R>, isl: &Island<R>, mask: R::Mask) {
    let z = R::default();
    let quad = R::splat(state::QUADRATIC);
    let sv = &mut b.solver;
    // `+ 0` turns a -0 of qM into +0: no entry of H is then -0, so adding
    // a row's `J' 0 J` (a lane where the row is not quadratic) is an exact
    // no-op, and skipping a row quadratic in no lane changes no lane's bits
    for i in isl.d0..isl.d1 {
        let adr = c.m_adr[i];
        for k in 0..c.m_num[i] {
            sv.H[adr + k] = b.qM[adr + k] + z;
        }
    }
    for &r in isl.rows {
        let pm = b.efc.present[r] & mask;
        if pm.none() {
            continue;
        }
        let on = pm & b.efc.state[r].eq_mask(quad);
        if on.none() {
            continue;
        }
        let row = &c.rows[r];
        let d = R::blend(on, b.efc.D[r], z);
        j_hess(c, row, &b.efc, r, d, &mut sv.H);
    }
    // lanes outside `mask` keep a valid (if unused) factor
    // (scaling by the pivots' reciprocals, see `factor_i_range`)
    factor_i_range::<R, true>(c, &mut sv.H, &mut sv.Hdiaginv, isl.d0, isl.d1);
}

/// Mgrad = H^-1 grad (lanes in `mask`).
#[inline(always)]
fn update_mgrad<R: Real>(c: &Consts<R>, b: &mut Block<R>, isl: &Island<R>, mask: R::Mask) {
    let sv = &mut b.solver;
    let (d0, d1) = (isl.d0, isl.d1);
    // solve into `Mv` as scratch, then blend (Mv is recomputed by the line search)
    sv.Mv[d0..d1].copy_from_slice(&sv.grad[d0..d1]);
    solve_ld_range(c, &sv.H, &sv.Hdiaginv, &mut sv.Mv, d0, d1);
    for i in d0..d1 {
        sv.Mgrad[i] = R::blend(mask, sv.Mv[i], sv.Mgrad[i]);
    }
}

/// What PrimalPrepare computes once per line search: the Gauss term's
/// quadratic coefficients and the magnitude of the addends of the linear
/// one (for the round-off floor of [`Real::LS_ROUNDOFF`]).
#[derive(Clone, Copy)]
struct Prep<R: Real> {
    quad_gauss: [R; 3],
    g1_mag: R,
    /// the island's leading friction loss rows (the rest are in `ls_rows`)
    nfric: usize,
}

/// PrimalEval at per-lane step `alpha`; with `MAG` also the sum of the
/// magnitudes of the derivative's addends (0 otherwise).
#[inline(always)]
fn eval<R: Real, const MAG: bool>(
    c: &Consts<R>,
    b: &Block<R>,
    isl: &Island<R>,
    prep: &Prep<R>,
    alpha: R,
) -> (Pnt<R>, R) {
    let quad_gauss = prep.quad_gauss;
    let z = R::default();
    let two = R::splat(2.0);
    let mut cost = z;
    let mut d0 = z;
    let mut d1 = z;
    let mut qt = [z, quad_gauss[1], quad_gauss[2]];
    // magnitude of d0's addends (only used where R::LS_ROUNDOFF > 0)
    let floor_on = MAG && R::LS_ROUNDOFF > 0.0;
    let mut mag = prep.g1_mag;
    let e = &b.efc;
    let sv = &b.solver;
    // friction loss rows lead the island's rows (MuJoCo's row order)
    for &r in &isl.rows[..prep.nfric] {
        let pm = e.present[r];
        let row = &c.rows[r];
        let start = sv.Jaref[r];
        let dir = sv.Jv[r];
        let x = start + alpha * dir;
        let f = row.frictionloss;
        let d = e.D[r];
        let rf = e.R[r] * f;
        let dc = friction_cost_dif(start, x, f, rf, d);
        let inside = (-rf).lt_mask(x) & x.lt_mask(rf);
        let neg = !inside & x.le_mask(-rf);
        let dd0 = R::blend(inside, d * x * dir, R::blend(neg, -f * dir, f * dir));
        let dd1 = R::blend(inside, d * dir * dir, z);
        if floor_on {
            let m_in = (d * dir).abs() * (start.abs() + (alpha * dir).abs());
            mag += R::blend(pm, R::blend(inside, m_in, (f * dir).abs()), z);
        }
        cost += R::blend(pm, dc, z);
        d0 += R::blend(pm, dd0, z);
        d1 += R::blend(pm, dd1, z);
    }
    // then the quadratic rows, packed (absent lanes hold +0)
    for q in &sv.ls_rows {
        let x = q.start + alpha * q.dir;
        let act = x.lt_mask(z);
        qt[0] += R::blend(act, q.a0, z);
        qt[1] += R::blend(act, q.q1, z);
        if floor_on {
            mag += R::blend(act, q.q1.abs(), z);
        }
        qt[2] += R::blend(act, q.q2, z);
        cost -= R::blend(!act, q.cost0, z);
    }
    cost += alpha * alpha * qt[2] + alpha * qt[1] + qt[0];
    d0 += two * alpha * qt[2] + qt[1];
    d1 += two * qt[2];
    // convexity safeguard (SHOULD NOT OCCUR)
    let d1 = R::blend(d1.le_mask(z), R::splat(MINVAL), d1);
    if floor_on {
        mag += (two * alpha * qt[2]).abs();
    }
    (
        Pnt {
            alpha,
            cost,
            d0,
            d1,
        },
        mag,
    )
}

/// Ends the line search of the lanes in `mask` (not yet done) at point `p`.
#[inline(always)]
fn finish<R: Real>(
    mask: R::Mask,
    p: &Pnt<R>,
    alpha_out: &mut R,
    impr_out: &mut R,
    done: &mut R::Mask,
) {
    let m = mask & !*done;
    *alpha_out = R::blend(m, p.alpha, *alpha_out);
    *impr_out = R::blend(m, -p.cost, *impr_out);
    *done |= m;
}

/// Adds one evaluation to the per-lane counters `it` for the lanes of
/// `mask` (counts are small integers, exact in any precision).
#[inline(always)]
fn count<R: Real>(it: &mut R, mask: R::Mask) {
    *it += R::blend(mask, R::splat(1.0), R::default());
}

/// Lanes whose count `it` is below `n`.
#[inline(always)]
fn below<R: Real>(it: R, n: usize) -> R::Mask {
    it.lt_mask(R::splat(n as f64))
}

/// MuJoCo's `PrimalSearch` for the lanes in `on`, in lockstep: returns
/// the step `alpha` (0 where no improvement was found or for lanes not in
/// `on`) and the improvement `-cost(alpha)`. Needs `search` set.
#[inline(always)]
fn line_search<R: Real>(c: &Consts<R>, b: &mut Block<R>, isl: &Island<R>, on: R::Mask) -> (R, R) {
    let z = R::default();
    let half = R::splat(0.5);
    let minval = R::splat(MINVAL);
    let (dd0, dd1) = (isl.d0, isl.d1);
    let mut alpha_out = z;
    let mut impr_out = z;
    let mut it = R::default();
    let lsn = c.ls_iterations;

    // search vector length
    let snorm = dot(&b.solver.search, &b.solver.search, dd0, dd1).sqrt();
    let on = on & !snorm.lt_mask(minval);
    if on.none() {
        return (alpha_out, impr_out);
    }
    let gtol = c.ls_tolerance * snorm / isl.scale;

    // Mv = M search, Jv = J search
    {
        let sv = &mut b.solver;
        mul_m_range(c, &b.qM, &sv.search, &mut sv.Mv, dd0, dd1);
        for &r in isl.rows {
            let row = &c.rows[r];
            sv.Jv[r] = j_dot(row, &b.efc, r, &sv.search);
        }
    }
    // PrimalPrepare
    let prep = {
        let sv = &b.solver;
        let g1 = dot(&sv.search, &sv.Ma, dd0, dd1) - dot(&b.qfrc_smooth, &sv.search, dd0, dd1);
        let g2 = half * dot(&sv.search, &sv.Mv, dd0, dd1);
        let mut g1_mag = z;
        if R::LS_ROUNDOFF > 0.0 {
            for i in dd0..dd1 {
                g1_mag += (sv.search[i] * sv.Ma[i]).abs() + (b.qfrc_smooth[i] * sv.search[i]).abs();
            }
        }
        Prep {
            quad_gauss: [z, g1, g2],
            g1_mag,
            nfric: 0,
        }
    };
    {
        let sv = &mut b.solver;
        sv.ls_rows.clear();
        for &r in isl.rows {
            if c.rows[r].kind == RowKind::FrictionDof {
                debug_assert!(sv.ls_rows.is_empty(), "friction rows lead");
                continue;
            }
            let d = b.efc.D[r];
            let pm = b.efc.present[r];
            let (jaref, jv) = (sv.Jaref[r], sv.Jv[r]);
            let dj0 = d * jaref;
            let q0 = half * (jaref * dj0);
            let q1 = jv * dj0;
            let q2 = half * (jv * d * jv);
            let cost0 = R::blend(jaref.lt_mask(z), q0, z);
            sv.ls_rows.push(LsRow {
                start: jaref,
                dir: jv,
                a0: R::blend(pm, q0 - cost0, z),
                q1: R::blend(pm, q1, z),
                q2: R::blend(pm, q2, z),
                cost0: R::blend(pm, cost0, z),
            });
        }
    }
    let prep = Prep {
        nfric: isl.rows.len() - b.solver.ls_rows.len(),
        ..prep
    };

    let mut done = !on;

    let (p0, mag0) = eval::<R, true>(c, b, isl, &prep, z);
    count(&mut it, on);
    let a1 = p0.alpha - p0.d0 / p0.d1;
    let (mut p1, mag1) = eval::<R, true>(c, b, isl, &prep, a1);
    // MuJoCo's tolerance, floored at the derivative's round-off over the
    // first two points (f32 only, see Real::LS_ROUNDOFF)
    let gtol = if R::LS_ROUNDOFF > 0.0 {
        gtol.max(R::splat(R::LS_ROUNDOFF) * mag0.max(mag1))
    } else {
        gtol
    };
    count(&mut it, on);
    let conv = p1.d0.abs().lt_mask(gtol) & (p1.alpha.eq_mask(z) | p1.cost.lt_mask(z));
    finish(conv & on, &p1, &mut alpha_out, &mut impr_out, &mut done);
    let one = R::splat(1.0);
    let dir = R::blend(p1.d0.lt_mask(z), one, -one);
    let mut p2 = p0;
    let mut p1next = p1;
    let mut p2next = p1;
    let mut phase1 = on & !done;
    let mut phase2 = R::Mask::NONE;
    while ((phase1 | phase2) & !done).any() {
        phase1 &= !done;
        phase2 &= !done;
        // one-sided search: continue, or leave for bracketing / failure
        let cond = (p1.d0 * dir).le_mask(-gtol) & below(it, lsn);
        let step = phase1 & cond;
        let leave = phase1 & !cond;
        let fail = leave & !below(it, lsn);
        finish(fail, &p1, &mut alpha_out, &mut impr_out, &mut done);
        let enter2 = leave & !fail;
        // bracketed search: the evaluation budget
        let cont2 = phase2 & below(it, lsn);
        let exhausted = phase2 & !cont2;
        if exhausted.any() {
            let c1 = p1.cost.le_mask(p2.cost) & p1.cost.lt_mask(z);
            let c2 = !c1 & p2.cost.le_mask(p1.cost) & p2.cost.lt_mask(z);
            finish(
                exhausted & c1,
                &p1,
                &mut alpha_out,
                &mut impr_out,
                &mut done,
            );
            finish(
                exhausted & c2,
                &p2,
                &mut alpha_out,
                &mut impr_out,
                &mut done,
            );
            let none = Pnt {
                alpha: z,
                cost: z,
                d0: z,
                d1: z,
            };
            finish(
                exhausted & !c1 & !c2,
                &none,
                &mut alpha_out,
                &mut impr_out,
                &mut done,
            );
        }
        // first evaluation of the round: the new p1 (step), p1next (enter2)
        // or the midpoint (bracketing)
        let newton = p1.alpha - p1.d0 / p1.d1;
        let mid = half * (p1.alpha + p2.alpha);
        let m1 = step | enter2 | cont2;
        if m1.none() {
            phase1 = R::Mask::NONE;
            phase2 &= !exhausted;
            continue;
        }
        let alpha = R::blend(step | enter2, newton, mid);
        let (e1, _) = eval::<R, false>(c, b, isl, &prep, alpha);
        count(&mut it, m1);
        // one-sided step
        p2 = Pnt::blend(step, p1, p2);
        let p1_old = p1;
        p1 = Pnt::blend(step, e1, p1);
        let conv = step & p1.d0.abs().lt_mask(gtol) & p1.cost.lt_mask(z);
        finish(conv, &p1, &mut alpha_out, &mut impr_out, &mut done);
        // entering the bracketed search
        p2next = Pnt::blend(enter2, p1_old, p2next);
        p1next = Pnt::blend(enter2, e1, p1next);
        // bracketing round
        if cont2.any() {
            let pmid = e1;
            let cands = [p1next, p2next, pmid];
            let mut found = R::Mask::NONE;
            let mut best = pmid;
            for cd in &cands {
                let m = cd.d0.abs().lt_mask(gtol) & (!found | cd.cost.lt_mask(best.cost));
                best = Pnt::blend(m, *cd, best);
                found |= m;
            }
            finish(
                cont2 & found,
                &best,
                &mut alpha_out,
                &mut impr_out,
                &mut done,
            );
            let upd = cont2 & !found;
            // updateBracket for p1, then for p2, over the same candidates
            let mut flags = [R::Mask::NONE; 2];
            for (k, p) in [&mut p1, &mut p2].into_iter().enumerate() {
                let mut fl = R::Mask::NONE;
                for cd in &cands {
                    let neg = p.d0.lt_mask(z) & cd.d0.lt_mask(z) & p.d0.lt_mask(cd.d0);
                    let pos = !neg & p.d0.gt_mask(z) & cd.d0.gt_mask(z) & p.d0.gt_mask(cd.d0);
                    let m = upd & (neg | pos);
                    *p = Pnt::blend(m, *cd, *p);
                    fl |= m;
                }
                flags[k] = fl;
            }
            if flags[0].any() {
                let (e2, _) = eval::<R, false>(c, b, isl, &prep, p1.alpha - p1.d0 / p1.d1);
                count(&mut it, flags[0]);
                p1next = Pnt::blend(flags[0], e2, p1next);
            }
            if flags[1].any() {
                let (e3, _) = eval::<R, false>(c, b, isl, &prep, p2.alpha - p2.d0 / p2.d1);
                count(&mut it, flags[1]);
                p2next = Pnt::blend(flags[1], e3, p2next);
            }
            // no update possible: the midpoint
            let stuck = upd & !flags[0] & !flags[1];
            finish(stuck, &pmid, &mut alpha_out, &mut impr_out, &mut done);
        }
        phase1 = step & !done;
        phase2 = (phase2 | enter2) & !done;
    }
    (alpha_out, impr_out)
}

/// mj_solPrimal (Newton) on one island for the lanes in `on`; `qacc` holds
/// the start (the warm start) and receives the solution. With the warm
/// start on, `Jaref` already holds `J qacc - aref` on the island's rows in
/// the lanes of `on` (the warm start's, see [`fwd_constraint`]).
#[inline(always)]
fn solve_island<R: Real>(c: &Consts<R>, b: &mut Block<R>, isl: &Island<R>, on: R::Mask) {
    let z = R::default();
    let half = R::splat(0.5);
    let tol = c.tolerance;
    let (d0, d1) = (isl.d0, isl.d1);
    // Ma = M qacc, Jaref = J qacc - aref
    {
        let sv = &mut b.solver;
        mul_m_range(c, &b.qM, &b.qacc, &mut sv.Ma, d0, d1);
        if !c.warmstart {
            for &r in isl.rows {
                let row = &c.rows[r];
                sv.Jaref[r] = j_dot(row, &b.efc, r, &b.qacc) - b.efc.aref[r];
            }
        }
    }
    update_constraint(c, b, isl, on);
    update_grad(b, isl, on);
    // CG's preconditioned gradient M^-1 grad: the certificate
    {
        let sv = &mut b.solver;
        sv.Mv[d0..d1].copy_from_slice(&sv.grad[d0..d1]);
        solve_ld_range(c, &b.qLD, &b.qLDiagInv, &mut sv.Mv, d0, d1);
    }
    let gap = (half * isl.scale * dot(&b.solver.grad, &b.solver.Mv, d0, d1)).max(z);
    let gnorm = isl.scale * dot(&b.solver.grad, &b.solver.grad, d0, d1).sqrt();
    let flg_gradient = gnorm.lt_mask(tol);
    let mut done = !on | (gap.lt_mask(tol) & flg_gradient);
    if (on & !done).any() {
        let m = on & !done;
        make_hessian(c, b, isl, m);
        update_mgrad(c, b, isl, m);
        let dec = (half * isl.scale * dot(&b.solver.grad, &b.solver.Mgrad, d0, d1)).max(z);
        done |= m & flg_gradient & dec.lt_mask(tol);
    }
    for i in d0..d1 {
        b.solver.search[i] = -b.solver.Mgrad[i];
    }
    // Each iteration works on the island's rows present in a lane still
    // iterating: a row present only in lanes that have stopped is frozen
    // there by the masks, and adds `+0` to the others (as a row absent
    // from every lane does, see the module doc), so skipping it changes
    // no lane's bits. The list is filtered again when a lane stops.
    let mut rows_act = std::mem::take(&mut b.solver.rows_act);
    let mut act_bits = None;
    let mut iter = 0;
    while (on & !done).any() && iter < c.iterations {
        let act = on & !done;
        if act_bits != Some(act.bits()) {
            let present = &b.efc.present;
            if act_bits.is_none() {
                rows_act.clear();
                rows_act.extend(
                    isl.rows
                        .iter()
                        .copied()
                        .filter(|&r| (present[r] & act).any()),
                );
            } else {
                // lanes only stop: the rows of the lanes left are among
                // the last list's, in the same order
                rows_act.retain(|&r| (present[r] & act).any());
            }
            act_bits = Some(act.bits());
        }
        let isl = &Island {
            d0,
            d1,
            rows: &rows_act,
            scale: isl.scale,
        };
        let (alpha, ls_impr) = line_search(c, b, isl, act);
        // no improvement: done
        let stop = act & alpha.eq_mask(z);
        done |= stop;
        let mv = act & !stop;
        if mv.none() {
            break;
        }
        {
            let sv = &mut b.solver;
            for i in d0..d1 {
                b.qacc[i] = R::blend(mv, b.qacc[i] + alpha * sv.search[i], b.qacc[i]);
                sv.Ma[i] = R::blend(mv, sv.Ma[i] + alpha * sv.Mv[i], sv.Ma[i]);
            }
            for &r in isl.rows {
                sv.Jaref[r] = R::blend(mv, sv.Jaref[r] + alpha * sv.Jv[r], sv.Jaref[r]);
            }
        }
        let (_, changed) = update_constraint(c, b, isl, mv);
        // no state changed in any moving lane: H (a function of the
        // states alone during a solve) is the one already factorised
        if changed.any() {
            make_hessian(c, b, isl, mv);
        }
        update_grad(b, isl, mv);
        update_mgrad(c, b, isl, mv);
        let improvement = isl.scale * ls_impr;
        let gradient = isl.scale * dot(&b.solver.grad, &b.solver.grad, d0, d1).sqrt();
        let dec = (half * isl.scale * dot(&b.solver.grad, &b.solver.Mgrad, d0, d1)).max(z);
        let mut l = mv.bits();
        while l != 0 {
            let k = l.trailing_zeros() as usize;
            b.solver.niter[k] += 1;
            l &= l - 1;
        }
        iter += 1;
        let term = (improvement.gt_mask(z) & improvement.lt_mask(tol))
            | gradient.lt_mask(tol)
            | dec.lt_mask(tol);
        done |= mv & term;
        let cont = mv & !term;
        for i in d0..d1 {
            b.solver.search[i] = R::blend(cont, -b.solver.Mgrad[i], b.solver.search[i]);
        }
    }
    b.solver.rows_act = rows_act;
}

/// The constraint cost of `jar` over `rows` (those present in some lane;
/// mj_constraintUpdate's cost), all lanes; with `states`, each row's state
/// there too.
#[inline(always)]
fn constraint_cost<R: Real>(
    c: &Consts<R>,
    b: &Block<R>,
    rows: &[usize],
    mut states: Option<&mut [R]>,
    jar: impl Fn(usize) -> R,
) -> R {
    let z = R::default();
    let e = &b.efc;
    let mut s = z;
    for &r in rows {
        let row = &c.rows[r];
        let pm = e.present[r];
        let (_, st, cost) = row_update(row.kind, jar(r), e.D[r], e.R[r], row.frictionloss);
        if let Some(states) = states.as_deref_mut() {
            states[r] = st;
        }
        s += R::blend(pm, cost, z);
    }
    s
}

/// (qacc_smooth, qacc_warmstart, efc rows, qM) => (qacc, qfrc_constraint, efc_force, efc_state)
///
/// mj_fwdConstraint: lanes without rows get `qacc = qacc_smooth`; the
/// others start from the better (by total cost) of `qacc_warmstart` and
/// `qacc_smooth` (`warmstart`), then the Newton solver runs per island
/// (or once over all dofs with islands disabled).
///
/// Not inlined into the step: the solver is compiled once per number type
/// (for each instruction set, through its own [`dispatch`]), which keeps
/// the step's compile time and code size bounded.
#[inline(never)]
pub fn fwd_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    dispatch(ConstraintKernel { c, b });
}

struct ConstraintKernel<'a, R: Real> {
    c: &'a Consts<R>,
    b: &'a mut Block<R>,
}

impl<R: Real> Kernel for ConstraintKernel<'_, R> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        fwd_constraint_impl(self.c, self.b);
    }
}

/// Zeroes what the solver writes besides `qacc`: `qfrc_constraint`,
/// `efc_force`, `efc_state` (what a lane without rows keeps).
#[inline(always)]
fn clear_constraint_result<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    b.qfrc_constraint.iter_mut().for_each(|x| *x = z);
    for r in 0..c.rows.len() {
        b.efc.force[r] = z;
        b.efc.state[r] = z;
    }
}

/// What [`fwd_constraint`] gives every lane of a block without rows:
/// `qacc = qacc_smooth` and no forces ([`clear_constraint_result`]).
#[inline(always)]
pub(crate) fn no_rows_result<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    clear_constraint_result(c, b);
    b.qacc.copy_from_slice(&b.qacc_smooth);
}

#[inline(always)]
fn fwd_constraint_impl<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let half = R::splat(0.5);
    let nv = c.nv;
    let any = b.efc.any;
    if any.none() {
        no_rows_result(c, b);
        return;
    }
    clear_constraint_result(c, b);
    // the rows present in some lane (skipping the others changes no bits:
    // they hold D = 0, no force, no cost in every lane); taken out of the
    // scratch while the solver borrows the block, put back at the end
    let mut rows_on = std::mem::take(&mut b.solver.rows_on);
    let mut state_smooth = std::mem::take(&mut b.solver.state_smooth);
    rows_on.clear();
    rows_on.extend((0..c.rows.len()).filter(|&r| b.efc.present[r].any()));
    // warm start: the better of qacc_warmstart and qacc_smooth
    if c.warmstart {
        // J qacc - aref at both starts: at qacc_warmstart in `Jaref`, at
        // qacc_smooth in `Jv` (the solver's scratch, set before it is read)
        {
            let sv = &mut b.solver;
            for &r in &rows_on {
                let (row, aref) = (&c.rows[r], b.efc.aref[r]);
                sv.Jaref[r] = j_dot(row, &b.efc, r, &b.qacc_warmstart) - aref;
                sv.Jv[r] = j_dot(row, &b.efc, r, &b.qacc_smooth) - aref;
            }
        }
        let mut cost_w = constraint_cost(c, b, &rows_on, None, |r| b.solver.Jaref[r]);
        {
            let sv = &mut b.solver;
            mul_m_range(c, &b.qM, &b.qacc_warmstart, &mut sv.Ma, 0, nv);
        }
        for i in 0..nv {
            cost_w += half
                * (b.solver.Ma[i] - b.qfrc_smooth[i])
                * (b.qacc_warmstart[i] - b.qacc_smooth[i]);
        }
        let jar_s = std::mem::take(&mut b.solver.Jv);
        let cost_s = constraint_cost(c, b, &rows_on, Some(&mut state_smooth), |r| jar_s[r]);
        let use_smooth = cost_w.gt_mask(cost_s) | !any;
        for i in 0..nv {
            b.qacc[i] = R::blend(use_smooth, b.qacc_smooth[i], b.qacc_warmstart[i]);
        }
        // the solver's start `J qacc - aref`, lane by lane the same
        // arithmetic on the start it picked (in a lane outside a row's
        // island, below, the row is absent and its value unused)
        for &r in &rows_on {
            let sv = &mut b.solver;
            sv.Jaref[r] = R::blend(use_smooth, jar_s[r], sv.Jaref[r]);
        }
        b.solver.Jv = jar_s;
    } else {
        b.qacc.copy_from_slice(&b.qacc_smooth);
    }
    if c.islands {
        // dofs outside every island (per lane): qacc_smooth
        // a tree's lanes: the OR of its rows' presence (a row absent from
        // every lane, not in `rows_on`, adds none)
        b.solver.island.fill(R::Mask::NONE);
        for &r in &rows_on {
            let t = c.rows[r].tree;
            b.solver.island[t] |= b.efc.present[r];
        }
        for i in 0..nv {
            let t = c.dof_tree[i];
            let m = if t == usize::MAX {
                R::Mask::NONE
            } else {
                b.solver.island[t]
            };
            b.qacc[i] = R::blend(m, b.qacc[i], b.qacc_smooth[i]);
        }
        // each island's rows: its tree's rows present in some lane, those
        // of `rows_on` in the tree (all of them where there is one tree)
        let mut rows_isl = std::mem::take(&mut b.solver.rows_isl);
        for (t, tree) in c.trees.iter().enumerate() {
            let on = b.solver.island[t];
            if on.none() {
                continue;
            }
            let rows = if c.trees.len() == 1 {
                &rows_on[..]
            } else {
                rows_isl.clear();
                rows_isl.extend(rows_on.iter().copied().filter(|&r| c.rows[r].tree == t));
                &rows_isl[..]
            };
            let mut tr = z;
            for i in tree.dof0..tree.dof1 {
                tr += b.qM[c.m_adr[i]];
            }
            let isl = Island {
                d0: tree.dof0,
                d1: tree.dof1,
                rows,
                scale: R::splat(1.0) / tr,
            };
            solve_island(c, b, &isl, on);
        }
        // MuJoCo's island solver copies the forces back to efc_force but
        // not the states: efc_state keeps what the warm start's last
        // constraint update left there, the states at qacc_smooth
        b.solver.rows_isl = rows_isl;
        if c.warmstart {
            for &r in &rows_on {
                b.efc.state[r] = R::blend(b.efc.present[r], state_smooth[r], z);
            }
        }
    } else {
        let isl = Island {
            d0: 0,
            d1: nv,
            rows: &rows_on,
            scale: c.solver_scale,
        };
        solve_island(c, b, &isl, any);
    }
    b.solver.rows_on = rows_on;
    b.solver.state_smooth = state_smooth;
}
