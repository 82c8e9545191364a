//! Passive forces (MuJoCo's `engine_passive.c`, `mj_springDamper`).

use crate::consts::Consts;
use crate::data::Block;
use crate::real::Real;

/// (qpos, qvel) => (qfrc_passive)
///
/// Joint springs `-jnt_stiffness (qpos - qpos_spring)` (hinge and slide
/// joints) plus dof dampers `-dof_damping qvel`. Terms whose coefficient
/// is exactly 0 are skipped, as MuJoCo does.
#[inline(always)]
pub fn passive<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for j in 0..c.nv {
        b.qfrc_passive[j] = R::default();
    }
    for jc in &c.jnt {
        if jc.has_stiffness {
            let q = b.qpos[jc.qposadr];
            b.qfrc_passive[jc.dofadr] -= jc.stiffness * (q - jc.qpos_spring);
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
}
