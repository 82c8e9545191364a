//! The smooth-dynamics stages of `mj_forward` (MuJoCo's
//! `engine_core_smooth.c`): kinematics, com_pos, crb, make_m, factor_m
//! (and the solves), com_vel, rne. Each takes the model constants and one
//! block, `#[inline(always)]`; the first doc line is the data contract.

use crate::consts::{Consts, MINVAL};
use crate::data::Block;
use crate::real::Real;
use crate::spatial::*;

/// (qpos) => (xpos, xquat, xmat, xipos, ximat, xanchor, xaxis)
///
/// Forward kinematics (mj_kinematics): each body's frame from its parent's
/// and its `body_pos`/`body_quat` offset, then its joints in order (hinge:
/// rotation `qpos - qpos0` about the axis through the anchor; slide:
/// translation along the axis), the quaternion renormalised, then the
/// inertial frame (`body_ipos`, `body_iquat`).
#[inline(always)]
pub fn kinematics<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let one = R::splat(1.0);
    b.xpos[0] = [z; 3];
    b.xquat[0] = [one, z, z, z];
    b.xmat[0] = [one, z, z, z, one, z, z, z, one];
    b.xipos[0] = [z; 3];
    b.ximat[0] = b.xmat[0];
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let p = bc.parent;
        let mut xpos = if bc.pos_zero {
            b.xpos[p]
        } else {
            add3(mat_vec3(&b.xmat[p], bc.pos), b.xpos[p])
        };
        let mut xquat = if bc.quat_identity {
            b.xquat[p]
        } else {
            quat_mul(b.xquat[p], bc.quat)
        };
        for j in bc.dofadr..bc.dofadr + bc.dofnum {
            let jc = &c.jnt[j];
            let xanchor = if jc.pos_zero {
                xpos
            } else {
                add3(rot_vec_quat(jc.pos, xquat), xpos)
            };
            let xaxis = rot_vec_quat(jc.axis, xquat);
            let q = if jc.qpos0_zero {
                b.qpos[j]
            } else {
                b.qpos[j] - jc.qpos0
            };
            if jc.hinge {
                let qloc = axis_angle_quat(jc.axis, q);
                xquat = quat_mul(xquat, qloc);
                xpos = if jc.pos_zero {
                    xanchor
                } else {
                    sub3(xanchor, rot_vec_quat(jc.pos, xquat))
                };
            } else {
                xpos = add3(xpos, scl3(xaxis, q));
            }
            b.xanchor[j] = xanchor;
            b.xaxis[j] = xaxis;
        }
        if bc.dofnum > 0 {
            xquat = normalize4(xquat);
        }
        let xmat = quat2mat(xquat);
        b.xipos[i] = add3(xpos, mat_vec3(&xmat, bc.ipos));
        b.ximat[i] = if bc.iquat_identity {
            xmat
        } else {
            quat2mat(quat_mul(xquat, bc.iquat))
        };
        b.xpos[i] = xpos;
        b.xquat[i] = xquat;
        b.xmat[i] = xmat;
    }
}

/// (xipos, ximat, xanchor, xaxis) => (subtree_com, cinert, cdof)
///
/// mj_comPos: subtree centres of mass, body inertias and dof motion axes in
/// the frame at the subtree COM of each body's root, world orientation.
#[inline(always)]
pub fn com_pos<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for i in 0..c.nbody {
        b.subtree_com[i] = scl3(b.xipos[i], c.body[i].mass);
    }
    for i in (1..c.nbody).rev() {
        let p = c.body[i].parent;
        b.subtree_com[p] = add3(b.subtree_com[p], b.subtree_com[i]);
    }
    for i in 0..c.nbody {
        let bc = &c.body[i];
        b.subtree_com[i] = if bc.has_subtreemass {
            scl3(b.subtree_com[i], bc.inv_subtreemass)
        } else {
            b.xipos[i]
        };
    }
    b.cinert[0] = [R::default(); 10];
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let dif = sub3(b.xipos[i], b.subtree_com[bc.root]);
        b.cinert[i] = inert_com(bc.inertia, &b.ximat[i], dif, bc.mass);
    }
    let z = R::default();
    for j in 0..c.nv {
        let root = c.body[c.dof_bodyid[j]].root;
        let axis = b.xaxis[j];
        b.cdof[j] = if c.jnt[j].hinge {
            let off = sub3(b.subtree_com[root], b.xanchor[j]);
            let l = cross3(axis, off);
            [axis[0], axis[1], axis[2], l[0], l[1], l[2]]
        } else {
            [z, z, z, axis[0], axis[1], axis[2]]
        };
    }
}

/// (cinert) => (crb)
///
/// mj_crb, first half: composite rigid-body inertias, children added to
/// their parents (bottom-up).
#[inline(always)]
pub fn crb<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    b.crb.copy_from_slice(&b.cinert);
    for i in (1..c.nbody).rev() {
        let p = c.body[i].parent;
        if p > 0 {
            let child = b.crb[i];
            let par = &mut b.crb[p];
            for k in 0..10 {
                par[k] += child[k];
            }
        }
    }
}

/// (crb, cdof) => (qM)
///
/// mj_makeM: `M(i, j) = cdof_j . (crb_body(i) cdof_i)` for j = i and its
/// ancestor dofs, with `dof_armature` on the diagonal.
#[inline(always)]
pub fn make_m<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let nv = c.nv;
    for i in 0..nv {
        let buf = mul_inert_vec(&b.crb[c.dof_bodyid[i]], &b.cdof[i]);
        for (k, &j) in c.dof_chain[i].iter().enumerate() {
            let d = dot6(&b.cdof[j], &buf);
            b.qM[i * nv + j] = if k == 0 { c.dof_armature[i] + d } else { d };
        }
    }
}

/// L'DL factorisation of a tree-sparse symmetric matrix (mj_factorI): `a`
/// (nv x nv, pattern of qM) is overwritten with unit-L below the diagonal
/// and D on it; `diag_inv` = 1/D. Diagonal entries below mjMINVAL are
/// raised to mjMINVAL, as MuJoCo does.
#[inline(always)]
pub fn factor_i<R: Real>(c: &Consts<R>, a: &mut [R], diag_inv: &mut [R]) {
    let nv = c.nv;
    let minval = R::splat(MINVAL);
    for k in (0..nv).rev() {
        let dk = a[k * nv + k];
        let dk = dk.select_lt(minval, minval, dk);
        a[k * nv + k] = dk;
        let chain = &c.dof_chain[k];
        for (ci, &i) in chain.iter().enumerate().skip(1) {
            let tmp = a[k * nv + i] / dk;
            // M(i, j) -= M(k, j) * tmp for j = i and its ancestors
            for &j in &chain[ci..] {
                a[i * nv + j] -= a[k * nv + j] * tmp;
            }
            a[k * nv + i] = tmp;
        }
    }
    let one = R::splat(1.0);
    for i in 0..nv {
        diag_inv[i] = one / a[i * nv + i];
    }
}

/// Solves `(L'DL) x = x` in place with a factor from [`factor_i`]
/// (mj_solveLD).
#[inline(always)]
pub fn solve_ld<R: Real>(c: &Consts<R>, ld: &[R], diag_inv: &[R], x: &mut [R]) {
    let nv = c.nv;
    // x <- L^-T x
    for i in (0..nv).rev() {
        let xi = x[i];
        for &j in &c.dof_chain[i][1..] {
            x[j] -= ld[i * nv + j] * xi;
        }
    }
    // x <- D^-1 x
    for i in 0..nv {
        x[i] *= diag_inv[i];
    }
    // x <- L^-1 x
    for i in 0..nv {
        let mut xi = x[i];
        for &j in &c.dof_chain[i][1..] {
            xi -= ld[i * nv + j] * x[j];
        }
        x[i] = xi;
    }
}

/// (qM) => (qLD, qLDiagInv)
///
/// mj_factorM: L'DL factorisation of the inertia matrix.
#[inline(always)]
pub fn factor_m<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    b.qLD.copy_from_slice(&b.qM);
    factor_i(c, &mut b.qLD, &mut b.qLDiagInv);
}

/// (qvel, cdof) => (cvel, cdof_dot)
///
/// mj_comVel: body spatial velocities, top-down, and `cdof_dot = cvel x
/// cdof` (with the velocity before the dof's own contribution).
#[inline(always)]
pub fn com_vel<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    b.cvel[0] = [R::default(); 6];
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let mut cv = b.cvel[bc.parent];
        for j in bc.dofadr..bc.dofadr + bc.dofnum {
            let cd = b.cdof[j];
            b.cdof_dot[j] = cross_motion(&cv, &cd);
            let v = b.qvel[j];
            for k in 0..6 {
                cv[k] += cd[k] * v;
            }
        }
        b.cvel[i] = cv;
    }
}

/// (cinert, cvel, cdof, cdof_dot, qvel) => (cacc, cfrc_body, qfrc_bias)
///
/// mj_rne with zero acceleration: Coriolis, centrifugal and gravity forces
/// (gravity as a world acceleration of `-gravity`).
#[inline(always)]
pub fn rne<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    let g = c.neg_gravity;
    b.cacc[0] = [z, z, z, g[0], g[1], g[2]];
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let mut a = b.cacc[bc.parent];
        if bc.dofnum > 0 {
            let mut tmp = [z; 6];
            for j in bc.dofadr..bc.dofadr + bc.dofnum {
                let v = b.qvel[j];
                let cd = b.cdof_dot[j];
                for k in 0..6 {
                    tmp[k] += cd[k] * v;
                }
            }
            for k in 0..6 {
                a[k] += tmp[k];
            }
        }
        b.cacc[i] = a;
        let ci = b.cinert[i];
        let cv = b.cvel[i];
        let f = mul_inert_vec(&ci, &a);
        let mom = mul_inert_vec(&ci, &cv);
        let cf = cross_force(&cv, &mom);
        let mut out = [R::default(); 6];
        for k in 0..6 {
            out[k] = f[k] + cf[k];
        }
        b.cfrc_body[i] = out;
    }
    for i in (1..c.nbody).rev() {
        let p = c.body[i].parent;
        if p > 0 {
            let child = b.cfrc_body[i];
            let par = &mut b.cfrc_body[p];
            for k in 0..6 {
                par[k] += child[k];
            }
        }
    }
    for j in 0..c.nv {
        b.qfrc_bias[j] = dot6(&b.cdof[j], &b.cfrc_body[c.dof_bodyid[j]]);
    }
}
