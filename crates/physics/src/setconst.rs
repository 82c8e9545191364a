//! Model constants that MuJoCo derives by simulating the model once at
//! `qpos0` (`engine_setconst.c`, `mj_setConst`): `dof_invweight0` (the
//! constraint rows' `diagApprox`) and `stat.meaninertia` (the solver's
//! scale).

use std::sync::Arc;

use crate::consts::Consts;
use crate::data::Block;
use crate::model::{JointType, Model};
use crate::smooth::{com_pos, crb, factor_m, kinematics, make_m, solve_ld};

/// What [`setconst`] computes.
#[derive(Clone, Debug)]
pub struct SetConst {
    /// dof_invweight0: per dof, the mean diagonal of the joint's block of
    /// `M(qpos0)^-1` (translations and rotations of a free joint averaged
    /// apart) (nv)
    pub dof_invweight0: Vec<f64>,
    /// stat.meaninertia: the mean diagonal of `M(qpos0)` (armature
    /// included); 1 for a model without dofs
    pub meaninertia: f64,
}

/// Runs the position stages at `qpos0` in f64 and derives
/// `dof_invweight0` and `meaninertia` as `mj_setConst` does (its "simple
/// body" shortcut, `1/mass` for bodies with only axis-aligned slides, is
/// not taken: the general formula gives `1/(mass + armature)` there).
pub fn setconst(m: &Model) -> SetConst {
    let nv = m.nv;
    if nv == 0 {
        return SetConst {
            dof_invweight0: Vec::new(),
            meaninertia: 1.0,
        };
    }
    let c = Arc::new(Consts::<f64>::smooth_only(m));
    let mut b = Block::new(c.clone());
    b.qpos.copy_from_slice(&m.qpos0);
    kinematics(&c, &mut b);
    com_pos(&c, &mut b);
    crb(&c, &mut b);
    make_m(&c, &mut b);
    factor_m(&c, &mut b);
    let meaninertia = (0..nv).map(|i| b.qM[c.m_adr[i]]).sum::<f64>() / nv as f64;
    let mut inv = vec![0.0; nv];
    let mut x = vec![0.0; nv];
    // (M^-1)[d][d] for the dofs of a joint
    let mut diag = |d: usize| {
        x.iter_mut().for_each(|v| *v = 0.0);
        x[d] = 1.0;
        solve_ld(&c, &b.qLD, &b.qLDiagInv, &mut x);
        x[d]
    };
    for j in 0..m.njnt {
        let d = m.jnt_dofadr[j];
        match m.jnt_type[j] {
            JointType::Free => {
                let t = (diag(d) + diag(d + 1) + diag(d + 2)) / 3.0;
                let r = (diag(d + 3) + diag(d + 4) + diag(d + 5)) / 3.0;
                inv[d..d + 3].iter_mut().for_each(|v| *v = t);
                inv[d + 3..d + 6].iter_mut().for_each(|v| *v = r);
            }
            JointType::Ball => {
                let r = (diag(d) + diag(d + 1) + diag(d + 2)) / 3.0;
                inv[d..d + 3].iter_mut().for_each(|v| *v = r);
            }
            _ => inv[d] = diag(d),
        }
    }
    SetConst {
        dof_invweight0: inv,
        meaninertia,
    }
}
