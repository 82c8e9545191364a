//! [`Consts`]: the model's constants converted once to the number type of
//! the step (a per-precision constant cache), plus the model's static
//! structure (tree topology, which offsets are exactly zero or identity) so
//! that the step skips work that is exactly a no-op.

use crate::model::{JointType, Model};
use crate::real::Real;

/// MuJoCo's `mjMINVAL`.
pub const MINVAL: f64 = 1e-15;

/// One joint (= one dof, hinge or slide) in step-ready form.
#[derive(Clone, Debug)]
pub struct JointC<R: Real> {
    /// jnt_type
    pub hinge: bool,
    /// jnt_pos (body frame)
    pub pos: [R; 3],
    /// `jnt_pos == 0` exactly (the anchor is the body origin)
    pub pos_zero: bool,
    /// jnt_axis (body frame, unit)
    pub axis: [R; 3],
    /// qpos0 of the joint's coordinate
    pub qpos0: R,
    /// `qpos0 == 0` exactly
    pub qpos0_zero: bool,
    /// jnt_stiffness
    pub stiffness: R,
    /// `jnt_stiffness != 0`
    pub has_stiffness: bool,
    /// qpos_spring (springref)
    pub qpos_spring: R,
}

/// One body in step-ready form.
#[derive(Clone, Debug)]
pub struct BodyC<R: Real> {
    /// body_parentid
    pub parent: usize,
    /// body_rootid
    pub root: usize,
    /// first dof (= first joint) of the body
    pub dofadr: usize,
    /// number of dofs (= joints)
    pub dofnum: usize,
    /// body_pos
    pub pos: [R; 3],
    /// `body_pos == 0` exactly
    pub pos_zero: bool,
    /// body_quat
    pub quat: [R; 4],
    /// `body_quat == (1, 0, 0, 0)` exactly
    pub quat_identity: bool,
    /// body_ipos
    pub ipos: [R; 3],
    /// body_iquat
    pub iquat: [R; 4],
    /// `body_iquat == (1, 0, 0, 0)` exactly
    pub iquat_identity: bool,
    /// body_mass
    pub mass: R,
    /// body_inertia (principal moments)
    pub inertia: [R; 3],
    /// 1 / subtree mass (MuJoCo's `1/body_subtreemass`)
    pub inv_subtreemass: R,
    /// `body_subtreemass >= mjMINVAL`
    pub has_subtreemass: bool,
}

/// One motor actuator in step-ready form.
#[derive(Clone, Debug)]
pub struct ActC<R: Real> {
    /// the dof driven (dof of `actuator_trnid`)
    pub dof: usize,
    /// actuator_gear
    pub gear: R,
    /// actuator_ctrllimited
    pub limited: bool,
    /// actuator_ctrlrange
    pub lo: R,
    /// actuator_ctrlrange
    pub hi: R,
}

/// The model's constants converted to `R` once, and its static structure.
/// Built by [`crate::Data::new`] (every [`crate::Block`] shares it) or
/// with [`Consts::new`] (no validation: use `Model::check_supported` first).
#[derive(Clone, Debug)]
pub struct Consts<R: Real> {
    /// nq
    pub nq: usize,
    /// nv
    pub nv: usize,
    /// nu
    pub nu: usize,
    /// nbody (world included)
    pub nbody: usize,
    /// per body (world = index 0, unused)
    pub body: Vec<BodyC<R>>,
    /// per joint = per dof
    pub jnt: Vec<JointC<R>>,
    /// dof_bodyid
    pub dof_bodyid: Vec<usize>,
    /// dof_parentid, `usize::MAX` for none
    pub dof_parentid: Vec<usize>,
    /// ancestors of each dof, itself first, then parent, grandparent, ...
    pub dof_chain: Vec<Vec<usize>>,
    /// dof_damping
    pub dof_damping: Vec<R>,
    /// dof_damping != 0
    pub dof_has_damping: Vec<bool>,
    /// dof_armature
    pub dof_armature: Vec<R>,
    /// timestep * dof_damping (computed in f64, then rounded)
    pub h_damping: Vec<R>,
    /// actuators
    pub act: Vec<ActC<R>>,
    /// qpos0 in f64 (nq)
    pub qpos0_f64: Vec<f64>,
    /// opt.timestep
    pub timestep: R,
    /// opt.timestep in f64 (for `time`)
    pub timestep_f64: f64,
    /// -opt.gravity (the world's spatial acceleration, linear part)
    pub neg_gravity: [R; 3],
    /// eulerdamp enabled and some dof_damping > 0: the Euler step solves
    /// with M + h diag(damping)
    pub implicit_damping: bool,
}

impl<R: Real> Consts<R> {
    /// Converts `m`'s constants to `R`. `m` must have passed
    /// [`Model::check_supported`].
    pub fn new(m: &Model) -> Self {
        let sp = R::splat;
        let v3 = |a: [f64; 3]| [sp(a[0]), sp(a[1]), sp(a[2])];
        let v4 = |a: [f64; 4]| [sp(a[0]), sp(a[1]), sp(a[2]), sp(a[3])];
        let mut subtree = m.body_mass.clone();
        for i in (1..m.nbody).rev() {
            let p = m.body_parentid[i];
            subtree[p] += subtree[i];
        }
        let body = (0..m.nbody)
            .map(|i| BodyC {
                parent: m.body_parentid[i],
                root: m.body_rootid[i],
                dofadr: m.body_dofadr[i],
                dofnum: m.body_dofnum[i],
                pos: v3(m.body_pos[i]),
                pos_zero: m.body_pos[i] == [0.0; 3],
                quat: v4(m.body_quat[i]),
                quat_identity: m.body_quat[i] == [1.0, 0.0, 0.0, 0.0],
                ipos: v3(m.body_ipos[i]),
                iquat: v4(m.body_iquat[i]),
                iquat_identity: m.body_iquat[i] == [1.0, 0.0, 0.0, 0.0],
                mass: sp(m.body_mass[i]),
                inertia: v3(m.body_inertia[i]),
                inv_subtreemass: sp(if subtree[i] >= MINVAL {
                    1.0 / subtree[i]
                } else {
                    0.0
                }),
                has_subtreemass: subtree[i] >= MINVAL,
            })
            .collect();
        let jnt = (0..m.njnt)
            .map(|j| {
                let q = m.jnt_qposadr[j];
                JointC {
                    hinge: m.jnt_type[j] == JointType::Hinge,
                    pos: v3(m.jnt_pos[j]),
                    pos_zero: m.jnt_pos[j] == [0.0; 3],
                    axis: v3(m.jnt_axis[j]),
                    qpos0: sp(m.qpos0[q]),
                    qpos0_zero: m.qpos0[q] == 0.0,
                    stiffness: sp(m.jnt_stiffness[j]),
                    has_stiffness: m.jnt_stiffness[j] != 0.0,
                    qpos_spring: sp(m.qpos_spring[q]),
                }
            })
            .collect();
        let dof_parentid: Vec<usize> = m
            .dof_parentid
            .iter()
            .map(|p| p.unwrap_or(usize::MAX))
            .collect();
        let dof_chain = (0..m.nv)
            .map(|i| {
                let mut c = vec![i];
                let mut j = dof_parentid[i];
                while j != usize::MAX {
                    c.push(j);
                    j = dof_parentid[j];
                }
                c
            })
            .collect();
        let h = m.opt.timestep;
        let act = (0..m.nu)
            .map(|a| ActC {
                dof: m.jnt_dofadr[m.actuator_trnid[a]],
                gear: sp(m.actuator_gear[a]),
                limited: m.actuator_ctrllimited[a],
                lo: sp(m.actuator_ctrlrange[a][0]),
                hi: sp(m.actuator_ctrlrange[a][1]),
            })
            .collect();
        let g = m.opt.gravity;
        Consts {
            nq: m.nq,
            nv: m.nv,
            nu: m.nu,
            nbody: m.nbody,
            body,
            jnt,
            dof_bodyid: m.dof_bodyid.clone(),
            dof_parentid,
            dof_chain,
            dof_damping: m.dof_damping.iter().map(|&x| sp(x)).collect(),
            dof_has_damping: m.dof_damping.iter().map(|&x| x != 0.0).collect(),
            dof_armature: m.dof_armature.iter().map(|&x| sp(x)).collect(),
            h_damping: m.dof_damping.iter().map(|&x| sp(h * x)).collect(),
            act,
            qpos0_f64: m.qpos0.clone(),
            timestep: sp(h),
            timestep_f64: h,
            neg_gravity: [sp(-g[0]), sp(-g[1]), sp(-g[2])],
            implicit_damping: m.opt.eulerdamp && m.dof_damping.iter().any(|&x| x > 0.0),
        }
    }
}
