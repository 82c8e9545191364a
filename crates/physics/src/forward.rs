//! `mj_forward` and `mj_step` for one block, grouped as MuJoCo's
//! `mj_forward` groups its stages: position, velocity, actuation,
//! acceleration, constraint; then the integrator.

use std::sync::Arc;

use crate::actuation::actuation;
use crate::constraint::{make_constraint, reference_constraint};
use crate::consts::{Consts, RowKind};
use crate::data::Block;
use crate::integrate::{euler, rk4_finish, rk4_prepare_stage, rk4_save_stage};
use crate::model::{Integrator, Model};
use crate::passive::passive;
use crate::real::{Mask, Real};
use crate::smooth::*;
use crate::solver::{fwd_constraint, no_rows_result};

/// (qfrc_passive, qfrc_bias, qfrc_actuator, qLD) => (qfrc_smooth, qacc_smooth)
///
/// mj_fwdAcceleration: `qfrc_smooth = qfrc_passive - qfrc_bias +
/// qfrc_actuator`, `qacc_smooth = M^-1 qfrc_smooth`.
#[inline(always)]
pub fn fwd_acceleration<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for i in 0..c.nv {
        b.qfrc_smooth[i] = (b.qfrc_passive[i] - b.qfrc_bias[i]) + b.qfrc_actuator[i];
    }
    b.qacc_smooth.copy_from_slice(&b.qfrc_smooth);
    solve_ld(c, &b.qLD, &b.qLDiagInv, &mut b.qacc_smooth);
}

// region: stages
/// (qpos) => (xpos ... cdof, qM, qLD, efc rows)
///
/// mj_fwdPosition: kinematics, com_pos, crb, make_m, factor_m, then
/// make_constraint (collision detection joins here with contacts).
#[inline(always)]
pub fn fwd_position<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    kinematics(c, b);
    com_pos(c, b);
    crb(c, b);
    make_m(c, b);
    factor_m(c, b);
    if !c.rows.is_empty() {
        make_constraint(c, b);
    }
}

/// (qvel, cdof) => (cvel, cdof_dot, qfrc_passive, qfrc_bias, efc aref)
///
/// mj_fwdVelocity: com_vel, passive, rne, reference_constraint.
#[inline(always)]
pub fn fwd_velocity<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    com_vel(c, b);
    passive(c, b);
    rne(c, b);
    if !c.rows.is_empty() {
        reference_constraint(c, b);
    }
}

/// (qpos, qvel, ctrl, qacc_warmstart) => (every derived quantity, qacc)
///
/// mj_forward on one block with these model constants: position,
/// velocity, actuation, acceleration, constraint. Without constraint rows
/// `qacc = qacc_smooth`.
#[inline(always)]
pub fn forward_consts<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    b.solver.niter.iter_mut().for_each(|n| *n = 0);
    forward_smooth(c, b);
    constraint_stage(c, b);
}

/// (qpos, qvel, ctrl) => (every derived quantity but qacc and the solver's)
///
/// The stages of [`forward_consts`] before the constraint solver:
/// position, velocity, actuation, acceleration.
#[inline(always)]
pub fn forward_smooth<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    fwd_position(c, b);
    fwd_velocity(c, b);
    actuation(c, b);
    fwd_acceleration(c, b);
}

/// (qacc_smooth, qacc_warmstart, efc rows, qM) => (qacc, qfrc_constraint, efc_force, efc_state)
///
/// The constraint stage: the solver ([`fwd_constraint`]), or in a model
/// without constraint rows `qacc = qacc_smooth`. Adds to the solver's
/// iteration counters (RK4 sums them over its stages).
#[inline(always)]
pub fn constraint_stage<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    if c.rows.is_empty() {
        b.qacc.copy_from_slice(&b.qacc_smooth);
    } else {
        fwd_constraint(c, b);
    }
}
// endregion

/// Folds `xs` into `acc` so that a lane of `acc` ends up NaN if any of its
/// values is NaN or infinite, and otherwise at least the largest magnitude.
#[inline(always)]
#[allow(clippy::eq_op)] // x - x is NaN exactly for NaN/inf x
fn fold_bad<R: Real>(acc: R, xs: &[R]) -> R {
    let mut acc = acc;
    for &x in xs {
        let a = x.abs();
        acc = a.select_gt(acc, a, acc) + (x - x);
    }
    acc
}

/// Sets the sticky `diverged` flag of every lane that `acc` (from
/// [`fold_bad`]) marks bad (NaN, or above 1e10 like `mju_isBad`).
#[inline(always)]
fn flag_bad<R: Real>(diverged: &mut [bool], acc: R) {
    let bad = acc.bad();
    if bad.any() {
        let m = bad.bits();
        for (l, d) in diverged.iter_mut().enumerate() {
            *d |= (m >> l) & 1 != 0;
        }
    }
}

// region: step
/// (qpos, qvel, ctrl) => (qpos, qvel, time, derived quantities of the pre-step state)
///
/// mj_step with these model constants: check qpos/qvel, forward, check
/// qacc, then the model's integrator: Euler, or RK4 (mj_RungeKutta: three
/// more forward passes from the tableau's intermediate states, see
/// [`rk4_prepare_stage`]). A world whose qpos, qvel or qacc is NaN or
/// beyond 1e10 gets its `diverged` flag set (MuJoCo warns and, unlike
/// here, resets it); its lane keeps being simulated and never affects other
/// lanes (the solver's lanes are masked apart too).
#[inline(always)]
pub fn step_consts<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    step_group_consts(c, core::slice::from_mut(b), None);
}

/// (qpos, qvel, ctrl of every block) => (as [`step_consts`], every block)
///
/// [`step_consts`] on a group of blocks, stage by stage: every block's
/// smooth stages, then the constraint solver for the group
/// ([`constraint_group`]: with a scratch block, the worlds that have rows
/// are packed into as few blocks as they fill), then every block's
/// integrator bookkeeping. Each world gets the bits it gets alone. The
/// forward pass appears once in the loop below, so that it is compiled
/// (inlined) once.
#[inline(always)]
pub fn step_group_consts<R: Real>(
    c: &Consts<R>,
    bs: &mut [Block<R>],
    mut sc: Option<&mut Block<R>>,
) {
    let rk4 = c.integrator == Integrator::Rk4;
    let nstage = if rk4 { 4 } else { 1 };
    for i in 0..nstage {
        for b in bs.iter_mut() {
            if i == 0 {
                // the flags are sticky, so qpos/qvel and qacc (below) can
                // be checked apart
                let acc = fold_bad(R::default(), &b.qpos);
                flag_bad(&mut b.diverged, fold_bad(acc, &b.qvel));
                b.solver.niter.iter_mut().for_each(|n| *n = 0);
            } else {
                rk4_prepare_stage(c, b, i);
            }
            forward_smooth(c, b);
        }
        constraint_group(c, bs, sc.as_deref_mut());
        for b in bs.iter_mut() {
            if i == 0 {
                flag_bad(&mut b.diverged, fold_bad(R::default(), &b.qacc));
            }
            if rk4 {
                rk4_save_stage(c, b, i);
            }
        }
    }
    for b in bs.iter_mut() {
        if rk4 {
            rk4_finish(c, b);
        } else {
            euler(c, b);
        }
    }
}
// endregion

/// (every block's qacc_smooth, qacc_warmstart, efc rows, qM) => (their qacc, qfrc_constraint, efc_force, efc_state)
///
/// [`fwd_constraint`] on every block of a group. Where the worlds with
/// rows (`efc.any`) would fill fewer blocks than they occupy (rows are
/// rare: a cart at its slider's limit), and a scratch block `sc` of the
/// same model is given, they are copied lane by lane into `sc`
/// ([`gather_lane`]), solved there a block at a time and copied back
/// ([`scatter_lane`]); the other worlds get the solver's result for a
/// world without rows (`qacc = qacc_smooth`, no forces). A world's solve
/// depends on its own lane alone (the solver's lane rule), so every world
/// gets the same bits as in place, whichever worlds share its block.
#[inline(always)]
pub fn constraint_group<R: Real>(c: &Consts<R>, bs: &mut [Block<R>], sc: Option<&mut Block<R>>) {
    let (lanes, solving) = lanes_with_rows(bs);
    let sc = match sc {
        Some(sc) if lanes.div_ceil(R::LANES) < solving => sc,
        _ => {
            for b in bs.iter_mut() {
                constraint_stage(c, b);
            }
            return;
        }
    };
    for b in bs.iter_mut() {
        no_rows_result(c, b);
    }
    // scratch lane k holds world (block, lane) src[k]
    let mut src = [(0usize, 0usize); 64];
    let mut k = 0;
    for bi in 0..bs.len() {
        let mut m = bs[bi].efc.any.bits();
        while m != 0 {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            gather_lane(c, sc, k, &bs[bi], l);
            src[k] = (bi, l);
            k += 1;
            if k == R::LANES {
                solve_scratch(c, sc, k);
                for (kk, &(bj, lj)) in src[..k].iter().enumerate() {
                    scatter_lane(&mut bs[bj], lj, sc, kk);
                }
                k = 0;
            }
        }
    }
    if k > 0 {
        solve_scratch(c, sc, k);
        for (kk, &(bj, lj)) in src[..k].iter().enumerate() {
            scatter_lane(&mut bs[bj], lj, sc, kk);
        }
    }
}

/// The worlds of the blocks `bs` that have constraint rows (`efc.any`),
/// and the blocks with at least one of them.
#[inline(always)]
pub(crate) fn lanes_with_rows<R: Real>(bs: &[Block<R>]) -> (usize, usize) {
    bs.iter().fold((0, 0), |(lanes, solving), b| {
        let n = b.efc.any.bits().count_ones() as usize;
        (lanes + n, solving + (n > 0) as usize)
    })
}

/// Sets lane `k` of mask `m` to lane `l` of `from`.
#[inline(always)]
fn copy_mask_lane<M: Mask>(m: &mut M, k: usize, from: M, l: usize) {
    let bit = (from.bits() >> l) & 1;
    *m = M::from_bits((m.bits() & !(1u64 << k)) | (bit << k));
}

/// Lane `k` of `dst[i]` = lane `l` of `src[i]`, every `i`.
#[inline(always)]
fn copy_lane<R: Real>(dst: &mut [R], k: usize, src: &[R], l: usize) {
    for (d, s) in dst.iter_mut().zip(src) {
        d.set_lane(k, s.lane(l));
    }
}

/// Copies into lane `k` of the scratch `sc` all that [`fwd_constraint`]
/// reads of world `l` of `b`: `qfrc_smooth`, `qacc_smooth`,
/// `qacc_warmstart`, `qM` and its factor, the rows (presence, `efc_D`,
/// `efc_R`, `efc_aref`, Jacobians); and zeroes its iteration count.
#[inline(always)]
fn gather_lane<R: Real>(c: &Consts<R>, sc: &mut Block<R>, k: usize, b: &Block<R>, l: usize) {
    copy_lane(&mut sc.qfrc_smooth, k, &b.qfrc_smooth, l);
    copy_lane(&mut sc.qacc_smooth, k, &b.qacc_smooth, l);
    copy_lane(&mut sc.qacc_warmstart, k, &b.qacc_warmstart, l);
    copy_lane(&mut sc.qM, k, &b.qM, l);
    copy_lane(&mut sc.qLD, k, &b.qLD, l);
    copy_lane(&mut sc.qLDiagInv, k, &b.qLDiagInv, l);
    let (e, se) = (&b.efc, &mut sc.efc);
    for (r, row) in c.rows.iter().enumerate() {
        copy_mask_lane(&mut se.present[r], k, e.present[r], l);
        // only a ball limit's row reads its Jacobian from `jac3`
        if row.kind == RowKind::LimitBall {
            for j in 0..3 {
                se.jac3[r][j].set_lane(k, e.jac3[r][j].lane(l));
            }
        }
    }
    copy_mask_lane(&mut se.any, k, e.any, l);
    copy_lane(&mut se.D, k, &e.D, l);
    copy_lane(&mut se.R, k, &e.R, l);
    copy_lane(&mut se.aref, k, &e.aref, l);
    copy_lane(&mut se.jc, k, &e.jc, l);
    sc.solver.niter[k] = 0;
}

/// Solves the scratch block whose lanes `0..n` hold worlds (the others are
/// marked as having no rows).
#[inline(always)]
fn solve_scratch<R: Real>(c: &Consts<R>, sc: &mut Block<R>, n: usize) {
    if n < R::LANES {
        let keep = (1u64 << n) - 1;
        for p in sc.efc.present.iter_mut() {
            *p = R::Mask::from_bits(p.bits() & keep);
        }
        sc.efc.any = R::Mask::from_bits(sc.efc.any.bits() & keep);
    }
    fwd_constraint(c, sc);
}

/// Copies the solver's results for lane `k` of the scratch `sc` back to
/// world `l` of `b`: `qacc`, `qfrc_constraint`, `efc_force`, `efc_state`,
/// and adds its iterations.
#[inline(always)]
fn scatter_lane<R: Real>(b: &mut Block<R>, l: usize, sc: &Block<R>, k: usize) {
    copy_lane(&mut b.qacc, l, &sc.qacc, k);
    copy_lane(&mut b.qfrc_constraint, l, &sc.qfrc_constraint, k);
    copy_lane(&mut b.efc.force, l, &sc.efc.force, k);
    copy_lane(&mut b.efc.state, l, &sc.efc.state, k);
    b.solver.niter[l] += sc.solver.niter[k];
}

/// mj_forward on one block (no integration). The block carries its model
/// constants (built by [`crate::Data::new`] from `m`); `m` is only checked
/// for matching sizes in debug builds. Compiled once per number type and
/// instruction set, in this crate (see [`Real::step_group_isa`]), so that
/// callers' kernels stay small and their crates do not compile the
/// pipeline again.
#[inline]
pub fn forward<R: Real>(m: &Model, b: &mut Block<R>) {
    debug_assert!(m.nv == b.qvel.len() && m.nq == b.qpos.len());
    forward_block(b);
}

/// mj_step on the `R::LANES` worlds of one block, compiled for the CPU's
/// best instruction set. The block carries its model constants (built by
/// [`crate::Data::new`] from `m`); `m` is only checked for matching sizes
/// in debug builds. Compiled once (see [`forward`]).
#[inline]
pub fn step<R: Real>(m: &Model, b: &mut Block<R>) {
    debug_assert!(m.nv == b.qvel.len() && m.nq == b.qpos.len());
    step_block(b);
}

/// mj_rnePostConstraint on one block ([`crate::smooth::rne_post_constraint`]:
/// `cfrc_ext` from the contacts and constraint forces the block holds).
#[inline]
pub fn rne_post_constraint<R: Real>(b: &mut Block<R>) {
    let c = b.consts.clone();
    crate::smooth::rne_post_constraint(&c, b);
}

/// [`forward`] without the model argument.
#[inline]
pub fn forward_block<R: Real>(b: &mut Block<R>) {
    R::forward_block_isa(b, crate::simd::detect());
}

/// [`step`] without the model argument.
#[inline]
pub fn step_block<R: Real>(b: &mut Block<R>) {
    R::step_group_isa(core::slice::from_mut(b), None, crate::simd::detect());
}

/// [`step_block`] compiled for `isa` (or the best instruction set below
/// it that this CPU has): the same bits for every `isa`.
#[inline]
pub fn step_block_with<R: Real>(isa: crate::simd::Isa, b: &mut Block<R>) {
    R::step_group_isa(core::slice::from_mut(b), None, isa);
}

/// mj_step on every world of the blocks `bs` (of one [`crate::Data`]),
/// stage by stage over the group ([`step_group_consts`]), with `sc` (a
/// block of the same model) as the scratch into which the worlds that
/// have constraint rows are packed for the solver. Each world gets the
/// bits [`step_block`] gives it. Compiled once (see [`forward`]).
#[inline]
pub fn step_group<R: Real>(bs: &mut [Block<R>], sc: Option<&mut Block<R>>) {
    if !bs.is_empty() {
        R::step_group_isa(bs, sc, crate::simd::detect());
    }
}

/// The body of [`Real::forward_block_isa`]: instantiated only by the
/// number types' implementations, in this crate.
#[inline(always)]
pub(crate) fn forward_block_compiled<R: Real>(b: &mut Block<R>, isa: crate::simd::Isa) {
    let c: *const Consts<R> = &*b.consts;
    // SAFETY: `c` points into the heap allocation of the `Arc` held by
    // `b.consts`, which nothing below replaces or drops (the stages never
    // touch `b.consts`), so it stays valid and unaliased by mutation.
    let c = unsafe { &*c };
    crate::simd::dispatch_with(isa, BlockKernel { c, b });
}

/// The body of [`Real::step_group_isa`] (see [`forward_block_compiled`]).
#[inline(always)]
pub(crate) fn step_group_compiled<R: Real>(
    bs: &mut [Block<R>],
    sc: Option<&mut Block<R>>,
    isa: crate::simd::Isa,
) {
    let c: *const Consts<R> = &*bs[0].consts;
    debug_assert!(bs.iter().all(|b| Arc::ptr_eq(&b.consts, &bs[0].consts)));
    debug_assert!(sc
        .as_ref()
        .is_none_or(|s| Arc::ptr_eq(&s.consts, &bs[0].consts)));
    // SAFETY: as in `forward_block_compiled` (no stage touches any
    // block's `consts`).
    let c = unsafe { &*c };
    crate::simd::dispatch_with(isa, GroupKernel { c, bs, sc });
}

/// [`step_group_compiled`] for the baseline instruction set only.
#[inline(always)]
pub(crate) fn step_group_baseline<R: Real>(bs: &mut [Block<R>], sc: Option<&mut Block<R>>) {
    let c: *const Consts<R> = &*bs[0].consts;
    // SAFETY: as in `step_group_compiled`.
    let c = unsafe { &*c };
    step_group_consts(c, bs, sc);
}

/// [`forward_block_compiled`] for the baseline instruction set only.
#[inline(always)]
pub(crate) fn forward_block_baseline<R: Real>(b: &mut Block<R>) {
    let c: *const Consts<R> = &*b.consts;
    // SAFETY: as in `forward_block_compiled`.
    let c = unsafe { &*c };
    forward_consts(c, b);
}

struct BlockKernel<'a, R: Real> {
    c: &'a Consts<R>,
    b: &'a mut Block<R>,
}

impl<R: Real> crate::simd::Kernel for BlockKernel<'_, R> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        forward_consts(self.c, self.b);
    }
}

struct GroupKernel<'a, 'b, R: Real> {
    c: &'a Consts<R>,
    bs: &'a mut [Block<R>],
    sc: Option<&'b mut Block<R>>,
}

impl<R: Real> crate::simd::Kernel for GroupKernel<'_, '_, R> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        step_group_consts(self.c, self.bs, self.sc);
    }
}
