//! Passive forces (MuJoCo's `engine_passive.c`, `mj_springDamper`).

use crate::consts::Consts;
use crate::data::Block;
use crate::model::JointType;
use crate::real::Real;
use crate::spatial::{normalize4, sub_quat};

/// (qpos, qvel) => (qfrc_passive)
///
/// Joint springs plus dof dampers `-dof_damping qvel` (mj_springdamper).
/// Springs: `-jnt_stiffness (qpos - qpos_spring)` on a hinge or slide;
/// on a ball joint `-jnt_stiffness subQuat(normalize(quat),
/// quat_spring)` (the rotation vector from the spring's orientation to
/// the joint's, in the joint frame) on its 3 dofs; on a free joint the
/// position's `-jnt_stiffness (pos - pos_spring)` on the first 3 dofs and
/// the ball joint's torque on the last 3. Terms whose coefficient is
/// exactly 0 are skipped, as MuJoCo does.
#[inline(always)]
pub fn passive<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for j in 0..c.nv {
        b.qfrc_passive[j] = R::default();
    }
    for jc in &c.jnt {
        if !jc.has_stiffness {
            continue;
        }
        let (q, d) = (jc.qposadr, jc.dofadr);
        let k = jc.stiffness;
        let qa = match jc.jtype {
            JointType::Hinge | JointType::Slide => {
                b.qfrc_passive[d] -= k * (b.qpos[q] - jc.qpos_spring);
                continue;
            }
            JointType::Ball => q,
            JointType::Free => {
                for i in 0..3 {
                    b.qfrc_passive[d + i] -= k * (b.qpos[q + i] - jc.spring_pos[i]);
                }
                q + 3
            }
        };
        let da = if jc.jtype == JointType::Free {
            d + 3
        } else {
            d
        };
        let quat = normalize4([b.qpos[qa], b.qpos[qa + 1], b.qpos[qa + 2], b.qpos[qa + 3]]);
        let dif = sub_quat(quat, jc.spring_quat);
        for (f, x) in b.qfrc_passive[da..da + 3].iter_mut().zip(dif) {
            *f -= k * x;
        }
    }
    for j in 0..c.nv {
        if c.dof_has_damping[j] {
            b.qfrc_passive[j] -= c.dof_damping[j] * b.qvel[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::pendulum_like;
    use std::sync::Arc;

    #[test]
    fn spring_and_damper() {
        let mut m = pendulum_like();
        m.jnt_stiffness[0] = 3.0;
        m.qpos_spring[0] = 0.5;
        m.dof_damping[0] = 0.25;
        let c = Arc::new(Consts::<f64>::new(&m));
        let mut b = Block::new(c.clone());
        b.qpos[0] = 1.5;
        b.qvel[0] = -2.0;
        passive(&c, &mut b);
        assert_eq!(b.qfrc_passive[0], -3.0 * 1.0 + 0.5);
    }

    /// The springs of ball_limits.xml (a ball joint `b2`, stiffness 2, and
    /// a free body, stiffness 10, with qpos_spring its compiled pose) are
    /// minus the gradient of `k/2 |x - x_spring|^2 + k/2 |subQuat(q,
    /// q_spring)|^2` along the dofs (central differences of the energy,
    /// rotations applied in the joint frame as qvel is), and a pure turn
    /// about an axis gives `-k angle axis`.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn ball_and_free_springs_are_the_energy_gradient() {
        use crate::spatial::{axis_angle_quat, normalize4, quat_mul, sub_quat};
        use crate::testing::{fixture_v2, from_fixture_v2};
        let mut m = from_fixture_v2(&fixture_v2("ball_limits"));
        m.dof_damping = vec![0.0; m.nv];
        let c = Arc::new(Consts::<f64>::new(&m));
        let mut b = Block::new(c.clone());
        let mut qpos = m.qpos0.clone();
        // b2 (qpos 4..8, dofs 3..6) and the free joint (qpos 9..16, dofs 7..13)
        let q2 = normalize4([0.7, 0.3, -0.5, 0.4]);
        qpos[4..8].copy_from_slice(&q2);
        let qf = normalize4([0.2, -0.6, 0.3, 0.7]);
        qpos[9..12].copy_from_slice(&[1.3, -0.2, 0.9]);
        qpos[12..16].copy_from_slice(&qf);
        b.qpos.copy_from_slice(&qpos);
        passive(&c, &mut b);
        let f = b.qfrc_passive.clone();
        let energy = |q: &[f64]| {
            let mut e = 0.0;
            for (j, qa) in [(1usize, 4usize), (3, 12)] {
                let k = m.jnt_stiffness[j];
                let s = [
                    m.qpos_spring[qa],
                    m.qpos_spring[qa + 1],
                    m.qpos_spring[qa + 2],
                    m.qpos_spring[qa + 3],
                ];
                let r = sub_quat(normalize4([q[qa], q[qa + 1], q[qa + 2], q[qa + 3]]), s);
                e += 0.5 * k * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
            }
            let k = m.jnt_stiffness[3];
            for i in 0..3 {
                e += 0.5 * k * (q[9 + i] - m.qpos_spring[9 + i]).powi(2);
            }
            e
        };
        let h = 1e-6;
        let turn = |q: &[f64], qa: usize, axis: usize, eps: f64| {
            let mut q = q.to_vec();
            let mut ax = [0.0; 3];
            ax[axis] = 1.0;
            let r = quat_mul(
                [q[qa], q[qa + 1], q[qa + 2], q[qa + 3]],
                axis_angle_quat(ax, eps),
            );
            q[qa..qa + 4].copy_from_slice(&r);
            q
        };
        for (qa, dof) in [(4usize, 3usize), (12, 10)] {
            for a in 0..3 {
                let fd =
                    -(energy(&turn(&qpos, qa, a, h)) - energy(&turn(&qpos, qa, a, -h))) / (2.0 * h);
                assert!(
                    (f[dof + a] - fd).abs() < 1e-7 * fd.abs().max(1.0),
                    "dof {}: {} vs {fd}",
                    dof + a,
                    f[dof + a]
                );
            }
        }
        for i in 0..3 {
            let mut p = qpos.clone();
            p[9 + i] += h;
            let mut n = qpos.clone();
            n[9 + i] -= h;
            let fd = -(energy(&p) - energy(&n)) / (2.0 * h);
            assert!(
                (f[7 + i] - fd).abs() < 1e-7 * fd.abs().max(1.0),
                "dof {}: {} vs {fd}",
                7 + i,
                f[7 + i]
            );
        }
        // hand values: b2 turned by 0.4 rad about a unit axis from its
        // spring (identity): -2 * 0.4 * axis, exactly up to round-off
        let n = [0.48f64, -0.6, 0.64];
        b.qpos.copy_from_slice(&m.qpos0);
        b.qpos[4..8].copy_from_slice(&axis_angle_quat(n, 0.4));
        passive(&c, &mut b);
        for k in 0..3 {
            assert!((b.qfrc_passive[3 + k] + 2.0 * 0.4 * n[k]).abs() < 1e-15);
        }
        // at the spring's own pose: no force (up to the round-off of
        // conj(q) q)
        assert!(
            b.qfrc_passive[7..].iter().all(|&x| x.abs() < 1e-14),
            "{:?}",
            b.qfrc_passive
        );
    }
}
