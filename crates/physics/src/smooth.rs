//! The smooth-dynamics stages of `mj_forward` (MuJoCo's
//! `engine_core_smooth.c`): kinematics, com_pos, crb, make_m, factor_m
//! (and the solves), com_vel, rne, and rne_post_constraint's `cfrc_ext`. Each takes the model constants and one
//! block, `#[inline(always)]`; the first doc line is the data contract.

use crate::consts::{Consts, MINVAL};
use crate::data::Block;
use crate::model::JointType;
use crate::real::{Mask, Real};
use crate::spatial::*;

/// (qpos) => (xpos, xquat, xmat, xipos, ximat, xanchor, xaxis, geom_xpos, geom_xmat)
///
/// Forward kinematics (mj_kinematics): each body's frame from its parent's
/// and its `body_pos`/`body_quat` offset, then its joints in order (hinge:
/// rotation `qpos - qpos0` about the axis through the anchor; slide:
/// translation along the axis), the quaternion renormalised, then the
/// inertial frame (`body_ipos`, `body_iquat`). A joint axis that is a unit
/// vector `e_k` skips the products by its zeros ([`quat_mul_unit`],
/// [`rot_unit_quat`]): the same values, an exact zero's sign aside. A
/// child of the world body turned by no joint takes its constant rotation
/// (`BodyC::rot_static`, the same bits).
#[inline(always)]
pub fn kinematics<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    world_body_frame(b);
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let p = bc.parent;
        let (xpos, (xquat, xmat, ximat));
        if bc.free {
            // free joint: the body frame is qpos itself (body_pos/quat only
            // set qpos0)
            let j = bc.jntadr;
            let q = c.jnt[j].qposadr;
            xpos = [b.qpos[q], b.qpos[q + 1], b.qpos[q + 2]];
            let xq = normalize4([b.qpos[q + 3], b.qpos[q + 4], b.qpos[q + 5], b.qpos[q + 6]]);
            (xquat, xmat, ximat) = body_rotation(xq, bc.iquat, bc.iquat_identity);
            b.xanchor[j] = xpos;
            b.xaxis[j] = c.jnt[j].axis;
        } else {
            let mut xp = if bc.pos_zero {
                b.xpos[p]
            } else {
                add3(mat_vec3(&b.xmat[p], bc.pos), b.xpos[p])
            };
            let mut xq = if bc.quat_identity {
                b.xquat[p]
            } else {
                quat_mul(b.xquat[p], bc.quat)
            };
            for j in bc.jntadr..bc.jntadr + bc.jntnum {
                let jc = &c.jnt[j];
                let xanchor = if jc.pos_zero {
                    xp
                } else {
                    add3(rot_vec_quat(jc.pos, xq), xp)
                };
                let xaxis = match (jc.xaxis_static, jc.axis_unit) {
                    (Some(a), _) => a,
                    (None, Some(k)) => rot_unit_quat(k, xq),
                    (None, None) => rot_vec_quat(jc.axis, xq),
                };
                match jc.jtype {
                    JointType::Slide => {
                        let q = if jc.qpos0_zero {
                            b.qpos[jc.qposadr]
                        } else {
                            b.qpos[jc.qposadr] - jc.qpos0
                        };
                        xp = add3(xp, scl3(xaxis, q));
                    }
                    JointType::Hinge | JointType::Ball => {
                        if jc.jtype == JointType::Ball {
                            let a = jc.qposadr;
                            let qloc = normalize4([
                                b.qpos[a],
                                b.qpos[a + 1],
                                b.qpos[a + 2],
                                b.qpos[a + 3],
                            ]);
                            xq = quat_mul(xq, qloc);
                        } else {
                            let q = if jc.qpos0_zero {
                                b.qpos[jc.qposadr]
                            } else {
                                b.qpos[jc.qposadr] - jc.qpos0
                            };
                            xq = match jc.axis_unit {
                                Some(k) => {
                                    let (s, c) = (q * R::splat(0.5)).sin_cos();
                                    quat_mul_unit(xq, k, c, s)
                                }
                                None => quat_mul(xq, axis_angle_quat(jc.axis, q)),
                            };
                        }
                        xp = if jc.pos_zero {
                            xanchor
                        } else {
                            sub3(xanchor, rot_vec_quat(jc.pos, xq))
                        };
                    }
                    JointType::Free => unreachable!("free joints are alone in their body"),
                }
                b.xanchor[j] = xanchor;
                b.xaxis[j] = xaxis;
            }
            xpos = xp;
            (xquat, xmat, ximat) = match bc.rot_static {
                // a child of the world body turned by no joint
                Some(f) => f,
                None => {
                    let xq = if bc.jntnum > 0 { normalize4(xq) } else { xq };
                    body_rotation(xq, bc.iquat, bc.iquat_identity)
                }
            };
        }
        b.xipos[i] = add3(xpos, mat_vec3(&xmat, bc.ipos));
        b.ximat[i] = ximat;
        b.xpos[i] = xpos;
        b.xquat[i] = xquat;
        b.xmat[i] = xmat;
    }
    // the world body's geoms never move: their frames were set once, by
    // [`world_geom_frames`] when the block was built
    for (g, gc) in c.geom.iter().enumerate() {
        if gc.body == 0 {
            continue;
        }
        let (pos, mat) = geom_frame(gc, b);
        b.geom_xpos[g] = pos;
        b.geom_xmat[g] = mat;
    }
}

/// The world body's frame (the identity), as [`kinematics`] and
/// [`world_geom_frames`] both write it.
#[inline(always)]
fn world_body_frame<R: Real>(b: &mut Block<R>) {
    let z = R::default();
    let one = R::splat(1.0);
    b.xpos[0] = [z; 3];
    b.xquat[0] = [one, z, z, z];
    b.xmat[0] = [one, z, z, z, one, z, z, z, one];
    b.xipos[0] = [z; 3];
    b.ximat[0] = b.xmat[0];
}

/// A geom's `geom_xpos` and `geom_xmat` from its body's frames (those of
/// [`kinematics`]). A geom in its body's inertial frame (one geom, inertia
/// from it) takes `xipos` and `ximat`, computed by the same expressions.
#[inline(always)]
fn geom_frame<R: Real>(gc: &crate::collision::GeomC<R>, b: &Block<R>) -> ([R; 3], [R; 9]) {
    let bi = gc.body;
    let pos = if gc.pos_zero {
        b.xpos[bi]
    } else if gc.pos_inertial {
        b.xipos[bi]
    } else {
        add3(mat_vec3(&b.xmat[bi], gc.pos), b.xpos[bi])
    };
    let mat = if gc.quat_identity {
        b.xmat[bi]
    } else if gc.quat_inertial {
        b.ximat[bi]
    } else {
        quat2mat(quat_mul(b.xquat[bi], gc.quat))
    };
    (pos, mat)
}

/// The frames of the world body's geoms, which [`kinematics`] leaves as
/// they are: set once for a new block (the world body's frame is the
/// identity, as [`kinematics`] writes it, so these are its bits).
pub(crate) fn world_geom_frames<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    world_body_frame(b);
    for (g, gc) in c.geom.iter().enumerate() {
        if gc.body == 0 {
            let (pos, mat) = geom_frame(gc, b);
            b.geom_xpos[g] = pos;
            b.geom_xmat[g] = mat;
        }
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
    let one = R::splat(1.0);
    for i in 1..c.nbody {
        let bc = &c.body[i];
        let com = b.subtree_com[bc.root];
        for j in bc.jntadr..bc.jntadr + bc.jntnum {
            let jc = &c.jnt[j];
            let da = jc.dofadr;
            let off = sub3(com, b.xanchor[j]);
            let rot = |b: &mut Block<R>, d: usize| {
                let xm = b.xmat[i];
                for k in 0..3 {
                    let axis = [xm[k], xm[k + 3], xm[k + 6]];
                    let l = cross3(axis, off);
                    b.cdof[d + k] = [axis[0], axis[1], axis[2], l[0], l[1], l[2]];
                }
            };
            match jc.jtype {
                JointType::Free => {
                    for k in 0..3 {
                        let mut e = [z; 6];
                        e[3 + k] = one;
                        b.cdof[da + k] = e;
                    }
                    rot(b, da + 3);
                }
                JointType::Ball => rot(b, da),
                JointType::Slide => {
                    let axis = b.xaxis[j];
                    b.cdof[da] = [z, z, z, axis[0], axis[1], axis[2]];
                }
                JointType::Hinge => {
                    let axis = b.xaxis[j];
                    let l = cross3(axis, off);
                    b.cdof[da] = [axis[0], axis[1], axis[2], l[0], l[1], l[2]];
                }
            }
        }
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
    for i in 0..c.nv {
        let buf = mul_inert_vec(&b.crb[c.dof_bodyid[i]], &b.cdof[i]);
        let adr = c.m_adr[i];
        for k in 0..c.m_num[i] {
            let j = c.m_col[adr + k];
            let d = dot6(&b.cdof[j], &buf);
            b.qM[adr + k] = if k == 0 { c.dof_armature[i] + d } else { d };
        }
    }
}

/// L'DL factorisation of a tree-sparse symmetric matrix (mj_factorI): `a`
/// (nM entries, the layout of qM) is overwritten with unit-L below the
/// diagonal and D on it; `diag_inv` = 1/D. Diagonal entries below
/// mjMINVAL are raised to mjMINVAL, as MuJoCo does.
#[inline(always)]
pub fn factor_i<R: Real>(c: &Consts<R>, a: &mut [R], diag_inv: &mut [R]) {
    factor_i_range::<R, false>(c, a, diag_inv, 0, c.nv);
}

/// [`factor_i`] on the dofs `d0..d1` only (a block of the tree-sparse
/// matrix closed under ancestors, e.g. one kinematic tree). With `RECIP`,
/// each row of `L` is scaled by the pivot's reciprocal (its `diag_inv`
/// entry) instead of divided by the pivot (MuJoCo's way): one division
/// per dof instead of one per entry, at most one rounding of difference
/// per entry (the solver's Hessian; `qLD` keeps MuJoCo's division).
#[inline(always)]
pub fn factor_i_range<R: Real, const RECIP: bool>(
    c: &Consts<R>,
    a: &mut [R],
    diag_inv: &mut [R],
    d0: usize,
    d1: usize,
) {
    let minval = R::splat(MINVAL);
    let one = R::splat(1.0);
    for k in (d0..d1).rev() {
        let ak = c.m_adr[k];
        let nk = c.m_num[k];
        // the rows of k's ancestors lie before row k (rows in dof order,
        // an ancestor's dof below its descendants'): two disjoint slices
        let (before, rest) = a.split_at_mut(ak);
        let row_k = &mut rest[..nk];
        let dk = row_k[0];
        let dk = dk.select_lt(minval, minval, dk);
        row_k[0] = dk;
        // final: only the rows of k's descendants (done before) update it
        let dinv = one / dk;
        diag_inv[k] = dinv;
        // row k's entries: (k, chain[1]), (k, chain[2]), ... ; the row of
        // chain[t] holds chain[t..] of the same chain
        for t in 1..nk {
            let i = c.m_col[ak + t];
            let ai = c.m_adr[i];
            let tmp = if RECIP {
                row_k[t] * dinv
            } else {
                row_k[t] / dk
            };
            // M(i, j) -= M(k, j) * tmp for j = i and its ancestors
            for (x, &y) in before[ai..ai + nk - t].iter_mut().zip(&row_k[t..]) {
                *x -= y * tmp;
            }
            row_k[t] = tmp;
        }
    }
}

/// Solves `(L'DL) x = x` in place with a factor from [`factor_i`]
/// (mj_solveLD).
#[inline(always)]
pub fn solve_ld<R: Real>(c: &Consts<R>, ld: &[R], diag_inv: &[R], x: &mut [R]) {
    solve_ld_range(c, ld, diag_inv, x, 0, c.nv);
}

/// [`solve_ld`] on the dofs `d0..d1` only (see [`factor_i_range`]).
#[inline(always)]
pub fn solve_ld_range<R: Real>(
    c: &Consts<R>,
    ld: &[R],
    diag_inv: &[R],
    x: &mut [R],
    d0: usize,
    d1: usize,
) {
    // x <- L^-T x
    for i in (d0..d1).rev() {
        let xi = x[i];
        let (a0, a1) = (c.m_adr[i] + 1, c.m_adr[i] + c.m_num[i]);
        for (&j, &l) in c.m_col[a0..a1].iter().zip(&ld[a0..a1]) {
            x[j] -= l * xi;
        }
    }
    // x <- D^-1 x
    for i in d0..d1 {
        x[i] *= diag_inv[i];
    }
    // x <- L^-1 x
    for i in d0..d1 {
        let mut xi = x[i];
        let (a0, a1) = (c.m_adr[i] + 1, c.m_adr[i] + c.m_num[i]);
        for (&j, &l) in c.m_col[a0..a1].iter().zip(&ld[a0..a1]) {
            xi -= l * x[j];
        }
        x[i] = xi;
    }
}

/// `res = M vec` for a symmetric tree-sparse matrix in qM's layout
/// (mj_mulM), on the dofs `d0..d1`.
#[inline(always)]
pub fn mul_m_range<R: Real>(
    c: &Consts<R>,
    m: &[R],
    vec: &[R],
    res: &mut [R],
    d0: usize,
    d1: usize,
) {
    for i in d0..d1 {
        res[i] = m[c.m_adr[i]] * vec[i];
    }
    // `res[i]` in a local: the ancestors `j` are below `i`, so no other
    // update touches it during its own row (the same additions in the same
    // order), and the compiler, which cannot know that `j != i`, need not
    // store and reload it at every entry
    for i in d0..d1 {
        let (a0, a1) = (c.m_adr[i] + 1, c.m_adr[i] + c.m_num[i]);
        let vi = vec[i];
        let mut ri = res[i];
        for (&j, &mk) in c.m_col[a0..a1].iter().zip(&m[a0..a1]) {
            ri += mk * vec[j];
            res[j] += mk * vi;
        }
        res[i] = ri;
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
        let mut j = bc.dofadr;
        let end = bc.dofadr + bc.dofnum;
        while j < end {
            match c.jnt[c.dof_jntid[j]].jtype {
                JointType::Free | JointType::Ball => {
                    let mut j3 = j;
                    if c.jnt[c.dof_jntid[j]].jtype == JointType::Free {
                        // translations: cdof_dot = 0, cvel += cdof qvel (3 dofs at once)
                        for k in 0..3 {
                            b.cdof_dot[j + k] = [R::default(); 6];
                        }
                        let tmp = mul_dof_vec3(&b.cdof[j..j + 3], &b.qvel[j..j + 3]);
                        for k in 0..6 {
                            cv[k] += tmp[k];
                        }
                        j3 = j + 3;
                    }
                    // rotations: all three cdof_dot with the velocity before them
                    for k in 0..3 {
                        b.cdof_dot[j3 + k] = cross_motion(&cv, &b.cdof[j3 + k]);
                    }
                    let tmp = mul_dof_vec3(&b.cdof[j3..j3 + 3], &b.qvel[j3..j3 + 3]);
                    for k in 0..6 {
                        cv[k] += tmp[k];
                    }
                    j = j3 + 3;
                }
                _ => {
                    let cd = b.cdof[j];
                    b.cdof_dot[j] = cross_motion(&cv, &cd);
                    let v = b.qvel[j];
                    for k in 0..6 {
                        cv[k] += cd[k] * v;
                    }
                    j += 1;
                }
            }
        }
        b.cvel[i] = cv;
    }
}

/// `sum_k cdof[k] * v[k]` over three dofs, as mju_mulDofVec sums them
/// (left to right from zero).
#[inline(always)]
fn mul_dof_vec3<R: Real>(cdof: &[[R; 6]], v: &[R]) -> [R; 6] {
    let mut r = [R::default(); 6];
    for k in 0..3 {
        for e in 0..6 {
            r[e] += cdof[k][e] * v[k];
        }
    }
    r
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

/// (contacts, efc_force, subtree_com) => (cfrc_ext)
///
/// mj_rnePostConstraint's `cfrc_ext`: each contact with rows turns its
/// rows' forces into the contact frame's force and torque
/// (mj_contactForce: mju_decodePyramid, `f_n = sum(pyramid)`, `f_k = mu_k
/// (p_2k - p_2k+1)`), rotates them to the world frame and moves them from
/// `contact.pos` to the body's `subtree_com` of its root, subtracted from
/// geom 1's body and added to geom 2's (never the world's). horde has no
/// `xfrc_applied` nor equality constraints, so contacts are the only
/// external forces. `cacc` and `cfrc_int`, which MuJoCo computes here too,
/// are not computed. Derived quantities are read as they are (after
/// [`crate::step`] with RK4: its last stage's, as after `mj_step`).
#[inline(always)]
pub fn rne_post_constraint<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let z = R::default();
    for f in b.cfrc_ext.iter_mut() {
        *f = [z; 6];
    }
    for (s, cc) in c.contacts.iter().enumerate() {
        let on = b.efc.present[cc.row0];
        if on.none() {
            continue;
        }
        let p = &b.efc.force[cc.row0..cc.row0 + cc.nrow];
        let mut lf = [z; 6];
        if cc.dim == 1 {
            lf[0] = p[0];
        } else {
            for &x in p {
                lf[0] += x;
            }
            for j in 0..cc.dim - 1 {
                lf[j + 1] = (p[2 * j] - p[2 * j + 1]) * R::splat(cc.friction[j]);
            }
        }
        let fr = &b.contact.frame[s];
        let rot = |v: [R; 3]| {
            [
                fr[0] * v[0] + fr[3] * v[1] + fr[6] * v[2],
                fr[1] * v[0] + fr[4] * v[1] + fr[7] * v[2],
                fr[2] * v[0] + fr[5] * v[1] + fr[8] * v[2],
            ]
        };
        let torque = rot([lf[3], lf[4], lf[5]]);
        let force = rot([lf[0], lf[1], lf[2]]);
        for (side, &g) in cc.geom.iter().enumerate() {
            let k = c.geom[g].body;
            if k == 0 {
                continue;
            }
            let dif = crate::spatial::sub3(b.subtree_com[c.body[k].root], b.contact.pos[s]);
            let t = crate::spatial::cross3(dif, force);
            let v = [
                torque[0] - t[0],
                torque[1] - t[1],
                torque[2] - t[2],
                force[0],
                force[1],
                force[2],
            ];
            let out = &mut b.cfrc_ext[k];
            for e in 0..6 {
                let x = R::blend(on, v[e], z);
                if side == 0 {
                    out[e] -= x;
                } else {
                    out[e] += x;
                }
            }
        }
    }
}
