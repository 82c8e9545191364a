//! `mj_forward` and `mj_step` for one block, grouped as MuJoCo's
//! `mj_forward` groups its stages: position, velocity, actuation,
//! acceleration, constraint; then the integrator.

use crate::actuation::actuation;
use crate::constraint::{make_constraint, reference_constraint};
use crate::consts::Consts;
use crate::data::Block;
use crate::integrate::{euler, rk4_finish, rk4_prepare_stage, rk4_save_stage};
use crate::model::{Integrator, Model};
use crate::passive::passive;
use crate::real::{Mask, Real};
use crate::smooth::*;
use crate::solver::fwd_constraint;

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
    forward_stages(c, b);
}

/// The stages of [`forward_consts`] without resetting the solver's
/// iteration counters (RK4 sums them over its stages).
#[inline(always)]
pub fn forward_stages<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    fwd_position(c, b);
    fwd_velocity(c, b);
    actuation(c, b);
    fwd_acceleration(c, b);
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
/// lanes (the solver's lanes are masked apart too). The forward pass
/// appears once in the loop below, so that it is compiled (inlined) once.
#[inline(always)]
pub fn step_consts<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let rk4 = c.integrator == Integrator::Rk4;
    let nstage = if rk4 { 4 } else { 1 };
    let acc = fold_bad(R::default(), &b.qpos);
    let mut acc = fold_bad(acc, &b.qvel);
    b.solver.niter.iter_mut().for_each(|n| *n = 0);
    for i in 0..nstage {
        if i > 0 {
            rk4_prepare_stage(c, b, i);
        }
        forward_stages(c, b);
        if i == 0 {
            acc = fold_bad(acc, &b.qacc);
            flag_bad(&mut b.diverged, acc);
        }
        if rk4 {
            rk4_save_stage(c, b, i);
        }
    }
    if rk4 {
        rk4_finish(c, b);
    } else {
        euler(c, b);
    }
}
// endregion

/// mj_forward on one block (no integration). The block carries its model
/// constants (built by [`crate::Data::new`] from `m`); `m` is only checked
/// for matching sizes in debug builds. Compiled once per number type and
/// instruction set, in this crate (see [`Real::step_block_isa`]), so that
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
    R::step_block_isa(b, crate::simd::detect());
}

/// [`step_block`] compiled for `isa` (or the best instruction set below
/// it that this CPU has): the same bits for every `isa`.
#[inline]
pub fn step_block_with<R: Real>(isa: crate::simd::Isa, b: &mut Block<R>) {
    R::step_block_isa(b, isa);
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
    crate::simd::dispatch_with(isa, BlockKernel { c, b, step: false });
}

/// The body of [`Real::step_block_isa`] (see [`forward_block_compiled`]).
#[inline(always)]
pub(crate) fn step_block_compiled<R: Real>(b: &mut Block<R>, isa: crate::simd::Isa) {
    let c: *const Consts<R> = &*b.consts;
    // SAFETY: as in `forward_block_compiled`.
    let c = unsafe { &*c };
    crate::simd::dispatch_with(isa, BlockKernel { c, b, step: true });
}

/// [`step_block_compiled`] for the baseline instruction set only.
#[inline(always)]
pub(crate) fn step_block_baseline<R: Real>(b: &mut Block<R>) {
    let c: *const Consts<R> = &*b.consts;
    // SAFETY: as in `forward_block_compiled`.
    let c = unsafe { &*c };
    step_consts(c, b);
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
    step: bool,
}

impl<R: Real> crate::simd::Kernel for BlockKernel<'_, R> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        if self.step {
            step_consts(self.c, self.b);
        } else {
            forward_consts(self.c, self.b);
        }
    }
}
