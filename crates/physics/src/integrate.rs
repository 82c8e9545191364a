//! The Euler integrator (MuJoCo's `mj_Euler` and `mj_advance`).

use crate::consts::Consts;
use crate::data::Block;
use crate::real::Real;
use crate::smooth::{factor_i, solve_ld};

/// (qpos, qvel, qacc, qfrc_smooth, qM) => (qpos, qvel, time; qH, qacc_euler)
///
/// With eulerdamp on and some `dof_damping > 0`, damping is integrated
/// implicitly: `a = (M + h diag(dof_damping))^-1 qfrc_smooth` (armature is
/// already in M); otherwise `a = qacc`. Then `qvel' = qvel + a h` and
/// `qpos' = qpos + qvel' h` (a plain multiply and add), `time += h`.
/// `qacc` keeps the explicit acceleration, as MuJoCo reports it.
#[inline(always)]
pub fn euler<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let nv = c.nv;
    let h = c.timestep;
    if c.implicit_damping {
        b.qH.copy_from_slice(&b.qM);
        for i in 0..nv {
            b.qH[i * nv + i] += c.h_damping[i];
        }
        factor_i(c, &mut b.qH, &mut b.qHDiagInv);
        b.qacc_euler.copy_from_slice(&b.qfrc_smooth);
        solve_ld(c, &b.qH, &b.qHDiagInv, &mut b.qacc_euler);
    } else {
        b.qacc_euler.copy_from_slice(&b.qacc);
    }
    for i in 0..nv {
        b.qvel[i] += b.qacc_euler[i] * h;
    }
    for i in 0..c.nq {
        b.qpos[i] += b.qvel[i] * h;
    }
    for t in b.time.iter_mut() {
        *t += c.timestep_f64;
    }
}
