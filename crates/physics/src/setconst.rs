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
    /// body_invweight0: per body, the mean diagonal of the translational
    /// and the rotational blocks of `J M^-1 J'` for the Jacobian at the
    /// body's centre of mass (0 for bodies without dofs, the world too)
    pub body_invweight0: Vec<[f64; 2]>,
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
            body_invweight0: vec![[0.0; 2]; m.nbody],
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
    // body_invweight0: A = J M^-1 J' at each body's xipos
    let mut biw = vec![[0.0; 2]; m.nbody];
    for (i, w) in biw.iter_mut().enumerate().skip(1) {
        if m.body_dofnum[m.body_weldid[i]] == 0 {
            continue;
        }
        let chain = crate::collision::body_chain(m, i);
        let root = m.body_rootid[i];
        let off = crate::spatial::sub3(b.xipos[i], b.subtree_com[root]);
        let mut diag6 = [0.0f64; 6];
        for (r, dg) in diag6.iter_mut().enumerate() {
            let mut row = vec![0.0; nv];
            for &d in &chain {
                let cd = &b.cdof[d];
                let ang = [cd[0], cd[1], cd[2]];
                row[d] = if r < 3 {
                    cd[3 + r] + crate::spatial::cross3(ang, off)[r]
                } else {
                    ang[r - 3]
                };
            }
            let mut x = row.clone();
            solve_ld(&c, &b.qLD, &b.qLDiagInv, &mut x);
            *dg = row.iter().zip(&x).map(|(a, b)| a * b).sum();
        }
        *w = [
            (diag6[0] + diag6[1] + diag6[2]) / 3.0,
            (diag6[3] + diag6[4] + diag6[5]) / 3.0,
        ];
    }
    SetConst {
        dof_invweight0: inv,
        meaninertia,
        body_invweight0: biw,
    }
}
