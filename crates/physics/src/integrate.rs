//! The integrators (MuJoCo's `mj_Euler`, `mj_RungeKutta`, `mj_advance`)
//! and position integration on the joint manifold (`mj_integratePos`).

use crate::consts::{Consts, MINVAL};
use crate::data::Block;
use crate::model::JointType;
use crate::real::Real;
use crate::smooth::{factor_i, solve_ld};
use crate::spatial::{axis_angle_quat, dexp_inv, normalize4, quat_mul};

/// Storage of RK4's stages (MuJoCo's `X[i]` and `F[i]`); empty with Euler.
#[derive(Clone, Debug)]
pub struct Rk4Scratch<R: Real> {
    /// qpos at the start of the step (nq)
    pub qpos0: Vec<R>,
    /// qvel of the four stages (4 x nv)
    pub qvel: Vec<R>,
    /// qacc of the four stages (4 x nv)
    pub qacc: Vec<R>,
    /// the weighted velocity and acceleration `dX` (2 x nv)
    pub dx: Vec<R>,
    /// the weighted velocity `dX_q` that placed each stage (4 x nv; stage
    /// 0's is zero): a quaternion joint's stage rotation from `qpos0` is
    /// `exp(h dX_q)`. Empty without quaternion joints.
    pub dxq: Vec<R>,
    /// time at the start of the step (LANES)
    pub time0: Vec<f64>,
}

impl<R: Real> Rk4Scratch<R> {
    /// Scratch sized for the model's integrator.
    pub fn new(c: &Consts<R>) -> Self {
        let z = R::default();
        let (nq, nv) = match c.integrator {
            crate::model::Integrator::Rk4 => (c.nq, c.nv),
            crate::model::Integrator::Euler => (0, 0),
        };
        Rk4Scratch {
            qpos0: vec![z; nq],
            qvel: vec![z; 4 * nv],
            qacc: vec![z; 4 * nv],
            dx: vec![z; 2 * nv],
            dxq: vec![z; if c.has_quat { 4 * nv } else { 0 }],
            time0: vec![0.0; R::LANES],
        }
    }
}

/// mju_normalize3: the vector scaled to unit length (`(1, 0, 0)` if its
/// norm is below mjMINVAL), and its norm.
#[inline(always)]
pub fn normalize3<R: Real>(v: [R; 3]) -> ([R; 3], R) {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let small = n.lt_mask(R::splat(MINVAL));
    let inv = R::splat(1.0) / n;
    let z = R::default();
    (
        [
            R::blend(small, R::splat(1.0), v[0] * inv),
            R::blend(small, z, v[1] * inv),
            R::blend(small, z, v[2] * inv),
        ],
        n,
    )
}

/// mju_quatIntegrate: `quat <- normalize(quat) * exp(scale vel / 2)`.
#[inline(always)]
fn quat_integrate<R: Real>(q: [R; 4], vel: [R; 3], scale: R) -> [R; 4] {
    let (axis, n) = normalize3(vel);
    let angle = scale * n;
    let qrot = axis_angle_quat(axis, angle);
    quat_mul(normalize4(q), qrot)
}

/// (qpos, qvel) => (qpos)
///
/// mj_integratePos: `qpos <- qpos + h qvel` on the joint manifold
/// (hinge/slide: plain add; ball and the rotation of a free joint:
/// quaternion integration in the body frame).
#[inline(always)]
pub fn integrate_pos<R: Real>(c: &Consts<R>, qpos: &mut [R], qvel: &[R], h: R) {
    if !c.has_quat {
        for i in 0..c.nq {
            qpos[i] += h * qvel[i];
        }
        return;
    }
    for jc in &c.jnt {
        let (mut pa, mut va) = (jc.qposadr, jc.dofadr);
        match jc.jtype {
            JointType::Hinge | JointType::Slide => qpos[pa] += h * qvel[va],
            JointType::Free | JointType::Ball => {
                if jc.jtype == JointType::Free {
                    for k in 0..3 {
                        qpos[pa + k] += h * qvel[va + k];
                    }
                    pa += 3;
                    va += 3;
                }
                let q = [qpos[pa], qpos[pa + 1], qpos[pa + 2], qpos[pa + 3]];
                let q = quat_integrate(q, [qvel[va], qvel[va + 1], qvel[va + 2]], h);
                qpos[pa..pa + 4].copy_from_slice(&q);
            }
        }
    }
}

/// (qpos, qvel, qacc, qfrc_smooth, qfrc_constraint, qM) => (qpos, qvel, time, qacc_warmstart; qH, qacc_euler)
///
/// mj_Euler: with eulerdamp on and some `dof_damping > 0`, damping is
/// integrated implicitly: `a = (M + h diag(dof_damping))^-1 (qfrc_smooth +
/// qfrc_constraint)` (armature is already in M); otherwise `a = qacc`.
/// Then mj_advance: `qvel' = qvel + a h`, `qpos' = qpos (+) qvel' h`
/// (mj_integratePos), `time += h`, `qacc_warmstart = qacc`. `qacc` keeps
/// the explicit acceleration, as MuJoCo reports it.
#[inline(always)]
pub fn euler<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let nv = c.nv;
    let h = c.timestep;
    if c.implicit_damping {
        b.qH.copy_from_slice(&b.qM);
        for i in 0..nv {
            b.qH[c.m_adr[i]] += c.h_damping[i];
        }
        factor_i(c, &mut b.qH, &mut b.qHDiagInv);
        for i in 0..nv {
            b.qacc_euler[i] = b.qfrc_smooth[i] + b.qfrc_constraint[i];
        }
        solve_ld(c, &b.qH, &b.qHDiagInv, &mut b.qacc_euler);
    } else {
        b.qacc_euler.copy_from_slice(&b.qacc);
    }
    for i in 0..nv {
        b.qvel[i] += b.qacc_euler[i] * h;
    }
    integrate_pos(c, &mut b.qpos, &b.qvel, h);
    for t in b.time.iter_mut() {
        *t += c.timestep_f64;
    }
    b.qacc_warmstart.copy_from_slice(&b.qacc);
}

/// RK4's tableau (MuJoCo's `RK4_A`, lower triangle of 3 x 3, and `RK4_B`).
const RK4_A: [f64; 9] = [0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0];
const RK4_B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// (qpos, qvel, qacc, time of stage `i`) => (RK4's stage storage)
///
/// mj_RungeKutta's bookkeeping after the forward pass of stage `i`: keeps
/// the stage's velocity and acceleration (stage 0 also keeps the initial
/// `qpos` and time). The stage loop itself is [`crate::forward::step_consts`]'s
/// (MuJoCo's `mj_RungeKutta` lives in `engine_forward.c` too).
#[inline(always)]
pub fn rk4_save_stage<R: Real>(c: &Consts<R>, b: &mut Block<R>, i: usize) {
    let (nq, nv) = (c.nq, c.nv);
    if i == 0 {
        b.rk4.time0.copy_from_slice(&b.time);
        b.rk4.qpos0[..nq].copy_from_slice(&b.qpos[..nq]);
    }
    b.rk4.qvel[i * nv..(i + 1) * nv].copy_from_slice(&b.qvel);
    b.rk4.qacc[i * nv..(i + 1) * nv].copy_from_slice(&b.qacc);
    if c.has_quat && i > 0 {
        rk4_transport_vel(c, b, i);
    }
}

/// (stage `i`'s qvel and placing offset) => (stage `i`'s qvel, as a rate of the exponential coordinates at `qpos0`)
///
/// MuJoCo 4.0.1's RK4 on quaternion joints: stage `i`'s body-frame angular
/// velocity `w` is taken at the rotation `q0 exp(theta)` (`theta = h
/// dX_q`), so before the tableau sums it with the other stages' it becomes
/// `d theta / dt = dexp^-1(theta) w` ([`crate::spatial::dexp_inv`]), the
/// same tangent space as stage 0's. Hinge, slide and a free joint's
/// translation are left as they are. Checked on 4.0.1 (Ant): without it a
/// step is 1e-5 off in qpos, with it within round-off.
#[inline(always)]
fn rk4_transport_vel<R: Real>(c: &Consts<R>, b: &mut Block<R>, i: usize) {
    let nv = c.nv;
    let h = c.timestep;
    for jc in &c.jnt {
        let va = match jc.jtype {
            JointType::Hinge | JointType::Slide => continue,
            JointType::Free => jc.dofadr + 3,
            JointType::Ball => jc.dofadr,
        };
        let o = i * nv + va;
        let d = &b.rk4.dxq[o..o + 3];
        let theta = [d[0] * h, d[1] * h, d[2] * h];
        let v = &mut b.rk4.qvel[o..o + 3];
        let r = dexp_inv(theta, [v[0], v[1], v[2]]);
        v.copy_from_slice(&r);
    }
}

/// (RK4's stage storage) => (qpos, qvel, time of stage `i`, i in 1..4)
///
/// mj_RungeKutta before stage `i`'s forward pass: `dX = sum_j A(i-1, j)
/// (qvel_j, qacc_j)` from the tableau (a quaternion joint's `qvel_j`
/// transported by [`rk4_transport_vel`]), `qpos = qpos0 (+) h dX_q`, `qvel =
/// qvel0 + h dX_v`, `time = time0 + h sum_j A(i-1, j)`.
#[inline(always)]
pub fn rk4_prepare_stage<R: Real>(c: &Consts<R>, b: &mut Block<R>, i: usize) {
    let (nq, nv) = (c.nq, c.nv);
    let h = c.timestep;
    let z = R::default();
    for k in 0..2 * nv {
        b.rk4.dx[k] = z;
    }
    let mut csum = 0.0;
    for j in 0..i {
        let a = RK4_A[(i - 1) * 3 + j];
        csum += a;
        let a = R::splat(a);
        for k in 0..nv {
            b.rk4.dx[k] += b.rk4.qvel[j * nv + k] * a;
            b.rk4.dx[nv + k] += b.rk4.qacc[j * nv + k] * a;
        }
    }
    if c.has_quat {
        b.rk4.dxq[i * nv..(i + 1) * nv].copy_from_slice(&b.rk4.dx[..nv]);
    }
    b.qpos[..nq].copy_from_slice(&b.rk4.qpos0[..nq]);
    {
        let (qpos, dx) = (&mut b.qpos, &b.rk4.dx);
        integrate_pos(c, qpos, &dx[..nv], h);
    }
    for k in 0..nv {
        b.qvel[k] = b.rk4.qvel[k] + b.rk4.dx[nv + k] * h;
    }
    for (t, &t0) in b.time.iter_mut().zip(&b.rk4.time0) {
        *t = t0 + csum * c.timestep_f64;
    }
}

/// (RK4's four stages) => (qpos, qvel, time, qacc, qacc_warmstart)
///
/// mj_RungeKutta's end (N = 4): `qvel' = qvel0 + h dX_v`, `qpos' = qpos0
/// (+) h dX_q` with `RK4_B`'s weights (mj_advance from the initial state).
/// Afterwards `qacc` is the weighted acceleration `dX_v = (qvel' - qvel) /
/// h` (what MuJoCo 4.0.1 reports) and `qacc_warmstart` the last stage's
/// solver result. Derived quantities are those of the last stage.
#[inline(always)]
pub fn rk4_finish<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    let (nq, nv) = (c.nq, c.nv);
    let h = c.timestep;
    let z = R::default();
    for k in 0..2 * nv {
        b.rk4.dx[k] = z;
    }
    for (j, &w) in RK4_B.iter().enumerate() {
        let w = R::splat(w);
        for k in 0..nv {
            b.rk4.dx[k] += b.rk4.qvel[j * nv + k] * w;
            b.rk4.dx[nv + k] += b.rk4.qacc[j * nv + k] * w;
        }
    }
    // the last stage's solver result warm-starts the next step
    b.qacc_warmstart.copy_from_slice(&b.qacc);
    b.qpos[..nq].copy_from_slice(&b.rk4.qpos0[..nq]);
    for k in 0..nv {
        b.qvel[k] = b.rk4.qvel[k] + b.rk4.dx[nv + k] * h;
    }
    {
        let (qpos, dx) = (&mut b.qpos, &b.rk4.dx);
        integrate_pos(c, qpos, &dx[..nv], h);
    }
    for (t, &t0) in b.time.iter_mut().zip(&b.rk4.time0) {
        *t = t0 + c.timestep_f64;
    }
    b.qacc.copy_from_slice(&b.rk4.dx[nv..2 * nv]);
}
