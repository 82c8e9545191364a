//! Actuation (MuJoCo's `mj_fwdActuation`) for motors on joints.

use crate::consts::Consts;
use crate::data::Block;
use crate::real::Real;

/// (ctrl) => (actuator_force, qfrc_actuator)
///
/// Motors: `actuator_force = clamp(ctrl, ctrlrange)` (gain 1, no bias) when
/// `ctrllimited`, `ctrl` itself is left as given; `qfrc_actuator[dof] +=
/// gear * actuator_force`. A NaN control stays NaN (it flags the world).
#[inline(always)]
pub fn actuation<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for q in b.qfrc_actuator.iter_mut() {
        *q = R::default();
    }
    for (a, ac) in c.act.iter().enumerate() {
        let u = b.ctrl[a];
        let u = if ac.limited {
            u.select_lt(ac.lo, ac.lo, u.select_gt(ac.hi, ac.hi, u))
        } else {
            u
        };
        b.actuator_force[a] = u;
        b.qfrc_actuator[ac.dof] += ac.gear * u;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::F32x16;
    use crate::testing::pendulum_like;
    use std::sync::Arc;

    #[test]
    fn clamps_inside_and_leaves_ctrl() {
        let m = pendulum_like();
        let c = Arc::new(Consts::<F32x16>::new(&m));
        let mut b = Block::new(c.clone());
        b.ctrl[0] = F32x16::from_f64_lanes(|i| i as f64 * 0.25 - 2.0);
        let before = b.ctrl[0];
        actuation(&c, &mut b);
        assert_eq!(b.ctrl[0], before);
        for i in 0..16 {
            let u = (i as f32 * 0.25 - 2.0).clamp(-1.0, 1.0);
            assert_eq!(b.actuator_force[0].0[i], u);
            assert_eq!(b.qfrc_actuator[0].0[i], 2.0 * u);
        }
    }
}
