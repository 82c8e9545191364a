//! [`Consts`]: the model's constants converted once to the number type of
//! the step (a per-precision constant cache), plus the model's static
//! structure (tree topology, the sparse layout of `qM`, which offsets are
//! exactly zero or identity, the fixed list of possible constraint rows) so
//! that the step skips work that is exactly a no-op.

use crate::model::{disable, Integrator, JointType, Model};
use crate::real::Real;
use crate::setconst::SetConst;

/// MuJoCo's `mjMINVAL`.
pub const MINVAL: f64 = 1e-15;

/// One joint in step-ready form.
#[derive(Clone, Debug)]
pub struct JointC<R: Real> {
    /// jnt_type
    pub jtype: JointType,
    /// jnt_qposadr
    pub qposadr: usize,
    /// jnt_dofadr
    pub dofadr: usize,
    /// jnt_pos (body frame)
    pub pos: [R; 3],
    /// `jnt_pos == 0` exactly (the anchor is the body origin)
    pub pos_zero: bool,
    /// jnt_axis (body frame, unit)
    pub axis: [R; 3],
    /// `xaxis` where it is a constant: a joint of a child of the world
    /// body before any of its body's hinge or ball joints has turned the
    /// frame (computed by kinematics' own expressions from the world
    /// body's identity frame, so the same bits)
    pub xaxis_static: Option<[R; 3]>,
    /// `Some(k)` where `jnt_axis` is exactly the unit vector `e_k` (a hinge
    /// or slide joint): kinematics skips the products by its zeros
    pub axis_unit: Option<usize>,
    /// qpos0 of a hinge/slide coordinate
    pub qpos0: R,
    /// `qpos0 == 0` exactly (hinge/slide)
    pub qpos0_zero: bool,
    /// jnt_stiffness
    pub stiffness: R,
    /// `jnt_stiffness != 0` and springs enabled
    pub has_stiffness: bool,
    /// qpos_spring of a hinge/slide coordinate (springref)
    pub qpos_spring: R,
    /// qpos_spring of a free joint's position (zero for other joints)
    pub spring_pos: [R; 3],
    /// qpos_spring of a ball joint's or a free joint's quaternion
    /// (identity for hinge/slide)
    pub spring_quat: [R; 4],
}

/// One body in step-ready form.
#[derive(Clone, Debug)]
pub struct BodyC<R: Real> {
    /// body_parentid
    pub parent: usize,
    /// body_rootid
    pub root: usize,
    /// first joint of the body
    pub jntadr: usize,
    /// number of joints
    pub jntnum: usize,
    /// first dof of the body
    pub dofadr: usize,
    /// number of dofs
    pub dofnum: usize,
    /// the body has exactly one joint, a free joint
    pub free: bool,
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
    /// `(xquat, xmat, ximat)` where they are constants: a child of the
    /// world body whose joints are all slides, or that has none
    /// (computed by kinematics' own expressions from the world body's
    /// identity frame, so the same bits)
    pub rot_static: Option<([R; 4], [R; 9], [R; 9])>,
}

/// One motor actuator in step-ready form.
#[derive(Clone, Debug)]
pub struct ActC<R: Real> {
    /// the dof driven (first dof of the joint of `actuator_trnid`)
    pub dof: usize,
    /// actuator_gear
    pub gear: R,
    /// actuator_ctrllimited and clamping enabled
    pub limited: bool,
    /// actuator_ctrlrange
    pub lo: R,
    /// actuator_ctrlrange
    pub hi: R,
}

/// Kind of a possible constraint row (MuJoCo's `mjtConstraint` subset).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowKind {
    /// `mjCNSTR_FRICTION_DOF`: dry friction of one dof (always active).
    FrictionDof,
    /// `mjCNSTR_LIMIT_JOINT`, lower side of a hinge/slide range.
    LimitLower,
    /// `mjCNSTR_LIMIT_JOINT`, upper side of a hinge/slide range.
    LimitUpper,
    /// `mjCNSTR_LIMIT_JOINT` of a ball joint: the rotation angle against
    /// `max(range)`; a Jacobian on the joint's 3 dofs that depends on the
    /// state (minus the unit rotation axis, per lane in `Efc::jac3`).
    LimitBall,
    /// `mjCNSTR_CONTACT_FRICTIONLESS`: the normal row of a condim-1
    /// contact (one-sided, like a limit). Its Jacobian lives per lane in
    /// `Efc::jc` on the dofs `RowC::chain`.
    ContactFrictionless,
    /// `mjCNSTR_CONTACT_PYRAMIDAL`: one edge of a pyramidal friction cone
    /// (`J_normal +- mu_k J_k`; one-sided, like a limit).
    ContactPyramidal,
}

impl RowKind {
    /// MuJoCo's `efc_type` name (as the fixtures spell it).
    pub fn efc_type(self) -> &'static str {
        match self {
            RowKind::FrictionDof => "friction_dof",
            RowKind::LimitLower | RowKind::LimitUpper | RowKind::LimitBall => "limit_joint",
            RowKind::ContactFrictionless => "contact_frictionless",
            RowKind::ContactPyramidal => "contact_pyramidal",
        }
    }

    /// Whether the row belongs to a contact (its Jacobian is per lane).
    pub fn is_contact(self) -> bool {
        matches!(
            self,
            RowKind::ContactFrictionless | RowKind::ContactPyramidal
        )
    }
}

/// getimpedance's `power(a, e)`: `a` for e = 1, `a * a` for e = 2, other
/// (integer) powers by repeated multiplication (`Model::check_supported`
/// refuses non-integer `solimp` powers).
#[inline(always)]
pub(crate) fn powr<R: Real>(a: R, e: f64) -> R {
    if e == 1.0 {
        a
    } else if e == 2.0 {
        a * a
    } else {
        let n = e as i64;
        if n <= 0 {
            return R::splat(1.0);
        }
        let mut r = a;
        for _ in 1..n {
            r *= a;
        }
        r
    }
}

/// getimpedance's sigmoid coefficients, constants of `solimp`: `a = 1 /
/// mid^(p-1)` below the midpoint `mid = solimp[3]`, `b = 1 / (1 -
/// mid)^(p-1)` above it (`p = solimp[4]`), by `constraint::impedance`'s own operations.
pub(crate) fn impedance_coefs<R: Real>(solimp: &[R; 5], p: f64) -> (R, R) {
    let one = R::splat(1.0);
    (
        one / powr(solimp[3], p - 1.0),
        one / powr(one - solimp[3], p - 1.0),
    )
}

/// One possible constraint row of the model, in MuJoCo's order (friction
/// loss rows by dof, then limit rows by joint, lower side first). A row's
/// Jacobian is `jac` at dof `dof` (hinge/slide limits and friction loss
/// touch one dof), or for a ball joint's limit ([`RowKind::LimitBall`])
/// the lanes' `Efc::jac3` on dofs `dof..dof + 3`.
/// In a world a row is present or absent (masked) at each step; absent
/// rows carry zero force and are ignored by the solver.
#[derive(Clone, Debug)]
pub struct RowC<R: Real> {
    /// kind of row
    pub kind: RowKind,
    /// efc_id: the dof (friction) or joint (limit)
    pub id: usize,
    /// the dof the row acts on
    pub dof: usize,
    /// the row's Jacobian entry at `dof` (+1 friction, +1 lower, -1 upper;
    /// unused for a ball limit)
    pub jac: R,
    /// the qpos coordinate of a limit row (a ball limit: its quaternion's
    /// first)
    pub qposadr: usize,
    /// the range bound of a limit row (a ball limit: `max(range)`)
    pub bound: R,
    /// efc_margin (limit rows; 0 for friction)
    pub margin: R,
    /// efc_frictionloss (friction rows; 0 for limits)
    pub frictionloss: R,
    /// the constraint tree (island unit) the row belongs to
    pub tree: usize,
    /// `B`: reference damping coefficient (mj_makeImpedance's KBIP[1])
    pub b: R,
    /// `K`: reference stiffness coefficient (KBIP[0]; 0 for friction)
    pub k: R,
    /// impedance parameters (getsolparam's clamped solimp)
    pub solimp: [R; 5],
    /// the impedance is flat (solimp[0] == solimp[1] or width <= mjMINVAL):
    /// `imp` is the constant `imp_flat`
    pub imp_is_flat: bool,
    /// 0.5 (dmin + dmax)
    pub imp_flat: R,
    /// solimp[4], the sigmoid's power (1 = linear)
    pub power: f64,
    /// the sigmoid's coefficients below and above its midpoint
    /// (`constraint::impedance_coefs`)
    pub imp_a: R,
    /// see `imp_a`
    pub imp_b: R,
    /// `diagApprox`: dof_invweight0 of the row's dof (a contact row: see
    /// [`ContactC`], which computes its `R`)
    pub diag_a: R,
    /// contact rows: the contact slot ([`Consts::contacts`]) the row
    /// belongs to (unused otherwise)
    pub contact: usize,
    /// contact rows: the dofs the Jacobian may touch (ascending, each the
    /// parent of the next, so that `J' D J` lies in qM's sparsity)
    pub chain: Vec<usize>,
    /// contact rows: where the row's Jacobian starts in `Efc::jc`
    pub jadr: usize,
}

/// A constraint tree: a subtree of the world with dofs, the unit of
/// MuJoCo's constraint islands (with only joint-space rows, every island
/// is one tree). Its dofs are contiguous.
#[derive(Clone, Debug)]
pub struct TreeC {
    /// first dof
    pub dof0: usize,
    /// one past the last dof
    pub dof1: usize,
    /// rows of this tree (indices into `Consts::rows`), in row order
    pub rows: Vec<usize>,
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
    /// per joint
    pub jnt: Vec<JointC<R>>,
    /// dof_bodyid
    pub dof_bodyid: Vec<usize>,
    /// dof_jntid
    pub dof_jntid: Vec<usize>,
    /// dof_parentid, `usize::MAX` for none
    pub dof_parentid: Vec<usize>,
    /// M_adr: start of dof `i`'s row of `qM` (sparse, MuJoCo's legacy
    /// layout: the diagonal `M(i, i)` first, then `M(i, j)` for the
    /// ancestors `j` of `i`, nearest first) (nv)
    pub m_adr: Vec<usize>,
    /// number of entries of each row of `qM`: 1 + the number of ancestors
    /// (nv)
    pub m_num: Vec<usize>,
    /// the column of each entry of `qM` (nM): row `i`'s columns are `i`,
    /// its parent, grandparent, ...
    pub m_col: Vec<usize>,
    /// nM: number of stored entries of `qM`
    pub nm: usize,
    /// dof_damping
    pub dof_damping: Vec<R>,
    /// dof_damping != 0 and dampers enabled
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
    /// -opt.gravity (the world's spatial acceleration, linear part; zero
    /// when gravity is disabled)
    pub neg_gravity: [R; 3],
    /// eulerdamp enabled and some dof_damping > 0: the Euler step solves
    /// with M + h diag(damping)
    pub implicit_damping: bool,
    /// the integrator
    pub integrator: Integrator,
    /// the model has ball or free joints (quaternion coordinates)
    pub has_quat: bool,
    /// possible constraint rows, MuJoCo's order
    pub rows: Vec<RowC<R>>,
    /// constraint trees (the island units); only trees with rows
    pub trees: Vec<TreeC>,
    /// `0..rows.len()` (the monolithic solve's row list)
    pub all_rows: Vec<usize>,
    /// the tree of each dof (`usize::MAX` for none)
    pub dof_tree: Vec<usize>,
    /// opt.iterations
    pub iterations: usize,
    /// opt.tolerance
    pub tolerance: R,
    /// opt.tolerance * opt.ls_tolerance (the line search's tolerance)
    pub ls_tolerance: R,
    /// opt.ls_iterations
    pub ls_iterations: usize,
    /// warm start enabled
    pub warmstart: bool,
    /// island discovery enabled (per-tree solves with their own scale)
    pub islands: bool,
    /// 1 / (stat.meaninertia * max(1, nv)): the monolithic solver's scale
    pub solver_scale: R,
    /// dof_invweight0 (nv), f64
    pub dof_invweight0: Vec<f64>,
    /// stat.meaninertia, f64
    pub meaninertia: f64,
    /// geoms (ngeom), for their frames
    pub geom: Vec<crate::collision::GeomC<R>>,
    /// candidate geom pairs ([`crate::collision`])
    pub pairs: Vec<crate::collision::PairC<R>>,
    /// contact slots, pair by pair
    pub contacts: Vec<crate::collision::ContactC<R>>,
    /// number of per-lane Jacobian entries of the contact rows (`Efc::jc`)
    pub njc: usize,
}

impl<R: Real> Consts<R> {
    /// Converts `m`'s constants to `R` and derives the constraint rows.
    /// `m` must have passed [`Model::check_supported`].
    pub fn new(m: &Model) -> Self {
        let mut c = Self::smooth_only(m);
        let sc = crate::setconst::setconst(m);
        c.add_constraints(m, &sc);
        c
    }

    /// The constants of the smooth dynamics only (no constraint rows):
    /// what `setconst` needs to run the position stages at `qpos0`.
    pub(crate) fn smooth_only(m: &Model) -> Self {
        let sp = R::splat;
        let v3 = |a: [f64; 3]| [sp(a[0]), sp(a[1]), sp(a[2])];
        let v4 = |a: [f64; 4]| [sp(a[0]), sp(a[1]), sp(a[2]), sp(a[3])];
        let opt = &m.opt;
        let mut subtree = m.body_mass.clone();
        for i in (1..m.nbody).rev() {
            let p = m.body_parentid[i];
            subtree[p] += subtree[i];
        }
        let mut body: Vec<BodyC<R>> = (0..m.nbody)
            .map(|i| BodyC {
                parent: m.body_parentid[i],
                root: m.body_rootid[i],
                jntadr: m.body_jntadr[i],
                jntnum: m.body_jntnum[i],
                dofadr: m.body_dofadr[i],
                dofnum: m.body_dofnum[i],
                free: m.body_jntnum[i] == 1 && m.jnt_type[m.body_jntadr[i]] == JointType::Free,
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
                rot_static: None,
            })
            .collect();
        let springs = !opt.disabled(disable::SPRING);
        let dampers = !opt.disabled(disable::DAMPER);
        let mut jnt: Vec<JointC<R>> = (0..m.njnt)
            .map(|j| {
                let q = m.jnt_qposadr[j];
                let one = matches!(m.jnt_type[j], JointType::Hinge | JointType::Slide);
                JointC {
                    jtype: m.jnt_type[j],
                    qposadr: q,
                    dofadr: m.jnt_dofadr[j],
                    pos: v3(m.jnt_pos[j]),
                    pos_zero: m.jnt_pos[j] == [0.0; 3],
                    axis: v3(m.jnt_axis[j]),
                    xaxis_static: None,
                    axis_unit: if one {
                        (0..3).find(|&k| {
                            let mut e = [0.0; 3];
                            e[k] = 1.0;
                            m.jnt_axis[j] == e
                        })
                    } else {
                        None
                    },
                    qpos0: sp(if one { m.qpos0[q] } else { 0.0 }),
                    qpos0_zero: !one || m.qpos0[q] == 0.0,
                    stiffness: sp(m.jnt_stiffness[j]),
                    has_stiffness: springs && m.jnt_stiffness[j] != 0.0,
                    qpos_spring: sp(if one { m.qpos_spring[q] } else { 0.0 }),
                    spring_pos: match m.jnt_type[j] {
                        JointType::Free => {
                            v3([m.qpos_spring[q], m.qpos_spring[q + 1], m.qpos_spring[q + 2]])
                        }
                        _ => [sp(0.0); 3],
                    },
                    spring_quat: {
                        let a = match m.jnt_type[j] {
                            JointType::Free => q + 3,
                            JointType::Ball => q,
                            _ => usize::MAX,
                        };
                        if a == usize::MAX {
                            v4([1.0, 0.0, 0.0, 0.0])
                        } else {
                            v4([
                                m.qpos_spring[a],
                                m.qpos_spring[a + 1],
                                m.qpos_spring[a + 2],
                                m.qpos_spring[a + 3],
                            ])
                        }
                    },
                }
            })
            .collect();
        // In a child of the world body the frame's rotation is the body's
        // fixed one up to its first hinge or ball joint: the world axes of
        // the joints up to and including that one are constants
        // (JointC::xaxis_static), and with slides only (or no joint) so is
        // the body's whole rotation (BodyC::rot_static)
        for bc in body.iter_mut().skip(1) {
            if bc.parent != 0 || bc.free {
                continue;
            }
            let (z, one) = (R::default(), R::splat(1.0));
            let q1 = [one, z, z, z];
            let xq = if bc.quat_identity {
                q1
            } else {
                crate::spatial::quat_mul(q1, bc.quat)
            };
            let joints = &mut jnt[bc.jntadr..bc.jntadr + bc.jntnum];
            for jc in joints.iter_mut() {
                jc.xaxis_static = Some(crate::spatial::rot_vec_quat(jc.axis, xq));
                if jc.jtype != JointType::Slide {
                    break;
                }
            }
            if joints.iter().any(|jc| jc.jtype != JointType::Slide) {
                continue;
            }
            let xq = if bc.jntnum > 0 {
                crate::spatial::normalize4(xq)
            } else {
                xq
            };
            bc.rot_static = Some(crate::spatial::body_rotation(
                xq,
                bc.iquat,
                bc.iquat_identity,
            ));
        }
        let dof_parentid: Vec<usize> = m
            .dof_parentid
            .iter()
            .map(|p| p.unwrap_or(usize::MAX))
            .collect();
        let (mut m_adr, mut m_num, mut m_col) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..m.nv {
            m_adr.push(m_col.len());
            let mut j = i;
            loop {
                m_col.push(j);
                j = dof_parentid[j];
                if j == usize::MAX {
                    break;
                }
            }
            m_num.push(m_col.len() - m_adr[i]);
        }
        let h = opt.timestep;
        let clamp = !opt.disabled(disable::CLAMPCTRL);
        let act = (0..m.nu)
            .map(|a| ActC {
                dof: m.jnt_dofadr[m.actuator_trnid[a]],
                gear: sp(m.actuator_gear[a]),
                limited: clamp && m.actuator_ctrllimited[a],
                lo: sp(m.actuator_ctrlrange[a][0]),
                hi: sp(m.actuator_ctrlrange[a][1]),
            })
            .collect();
        let g = if opt.disabled(disable::GRAVITY) {
            [0.0; 3]
        } else {
            opt.gravity
        };
        let dof_damping: Vec<f64> = if dampers {
            m.dof_damping.clone()
        } else {
            vec![0.0; m.nv]
        };
        Consts {
            nq: m.nq,
            nv: m.nv,
            nu: m.nu,
            nbody: m.nbody,
            body,
            jnt,
            dof_bodyid: m.dof_bodyid.clone(),
            dof_jntid: m.dof_jntid.clone(),
            dof_parentid,
            nm: m_col.len(),
            m_adr,
            m_num,
            m_col,
            dof_damping: dof_damping.iter().map(|&x| sp(x)).collect(),
            dof_has_damping: dof_damping.iter().map(|&x| x != 0.0).collect(),
            dof_armature: m.dof_armature.iter().map(|&x| sp(x)).collect(),
            h_damping: dof_damping.iter().map(|&x| sp(h * x)).collect(),
            act,
            qpos0_f64: m.qpos0.clone(),
            timestep: sp(h),
            timestep_f64: h,
            neg_gravity: [sp(-g[0]), sp(-g[1]), sp(-g[2])],
            implicit_damping: opt.eulerdamp && dof_damping.iter().any(|&x| x > 0.0),
            integrator: opt.integrator,
            has_quat: m
                .jnt_type
                .iter()
                .any(|t| matches!(t, JointType::Free | JointType::Ball)),
            rows: Vec::new(),
            trees: Vec::new(),
            all_rows: Vec::new(),
            dof_tree: vec![usize::MAX; m.nv],
            iterations: opt.iterations,
            tolerance: sp(opt.tolerance),
            ls_tolerance: sp(opt.tolerance * opt.ls_tolerance),
            ls_iterations: opt.ls_iterations,
            warmstart: !opt.disabled(disable::WARMSTART),
            islands: !opt.disabled(disable::ISLAND),
            solver_scale: sp(1.0),
            dof_invweight0: vec![0.0; m.nv],
            meaninertia: 1.0,
            geom: (0..m.ngeom)
                .map(|g| crate::collision::GeomC {
                    body: m.geom_bodyid[g],
                    pos: v3(m.geom_pos[g]),
                    pos_zero: m.geom_pos[g] == [0.0; 3],
                    quat: v4(m.geom_quat[g]),
                    quat_identity: m.geom_quat[g] == [1.0, 0.0, 0.0, 0.0],
                    pos_inertial: m.geom_bodyid[g] != 0
                        && m.geom_pos[g] == m.body_ipos[m.geom_bodyid[g]],
                    quat_inertial: m.geom_bodyid[g] != 0
                        && m.geom_quat[g] == m.body_iquat[m.geom_bodyid[g]],
                })
                .collect(),
            pairs: Vec::new(),
            contacts: Vec::new(),
            njc: 0,
        }
    }

    /// Adds the possible constraint rows (mj_instantiateFriction,
    /// mj_instantiateLimit) with their constant parts of
    /// mj_diagApprox / getsolparam / mj_makeImpedance, and the trees.
    fn add_constraints(&mut self, m: &Model, sc: &SetConst) {
        let sp = R::splat;
        let opt = &m.opt;
        self.dof_invweight0 = sc.dof_invweight0.clone();
        self.meaninertia = sc.meaninertia;
        self.solver_scale = sp(1.0 / (sc.meaninertia * (m.nv.max(1) as f64)));
        // the tree of each dof: the child of the world at the top of its body
        let dof_tree_body: Vec<usize> = (0..m.nv).map(|i| m.body_rootid[m.dof_bodyid[i]]).collect();
        if opt.disabled(disable::CONSTRAINT) {
            return;
        }
        let mut rows: Vec<RowC<R>> = Vec::new();
        let row = |kind: RowKind,
                   id: usize,
                   dof: usize,
                   jac: f64,
                   qposadr: usize,
                   bound: f64,
                   margin: f64,
                   frictionloss: f64,
                   solref: [f64; 2],
                   solimp: [f64; 5]| {
            let (solref, solimp) =
                solparam(solref, solimp, opt.timestep, opt.disabled(disable::REFSAFE));
            let friction = kind == RowKind::FrictionDof;
            let k = if friction {
                0.0
            } else if solref[0] > 0.0 {
                1.0 / (solimp[1] * solimp[1] * solref[0] * solref[0] * solref[1] * solref[1])
                    .max(MINVAL)
            } else {
                -solref[0] / (solimp[1] * solimp[1]).max(MINVAL)
            };
            let b = if solref[1] > 0.0 {
                2.0 / (solimp[1] * solref[0]).max(MINVAL)
            } else {
                -solref[1] / solimp[1].max(MINVAL)
            };
            let (imp_a, imp_b) = impedance_coefs(&solimp.map(sp), solimp[4]);
            RowC {
                kind,
                id,
                dof,
                jac: sp(jac),
                qposadr,
                bound: sp(bound),
                margin: sp(margin),
                frictionloss: sp(frictionloss),
                tree: dof_tree_body[dof],
                b: sp(b),
                k: sp(k),
                solimp: solimp.map(sp),
                imp_is_flat: solimp[0] == solimp[1] || solimp[2] <= MINVAL,
                imp_flat: sp(0.5 * (solimp[0] + solimp[1])),
                power: solimp[4],
                imp_a,
                imp_b,
                diag_a: sp(sc.dof_invweight0[dof]),
                contact: 0,
                chain: Vec::new(),
                jadr: 0,
            }
        };
        if !opt.disabled(disable::FRICTIONLOSS) {
            for i in 0..m.nv {
                if m.dof_frictionloss[i] != 0.0 {
                    rows.push(row(
                        RowKind::FrictionDof,
                        i,
                        i,
                        1.0,
                        0,
                        0.0,
                        0.0,
                        m.dof_frictionloss[i],
                        m.dof_solref[i],
                        m.dof_solimp[i],
                    ));
                }
            }
        }
        if !opt.disabled(disable::LIMIT) {
            for j in 0..m.njnt {
                if !m.jnt_limited[j] {
                    continue;
                }
                let (q, d) = (m.jnt_qposadr[j], m.jnt_dofadr[j]);
                if m.jnt_type[j] == JointType::Ball {
                    // one row: the rotation angle against max(range)
                    let [lo, hi] = m.jnt_range[j];
                    rows.push(row(
                        RowKind::LimitBall,
                        j,
                        d,
                        1.0,
                        q,
                        lo.max(hi),
                        m.jnt_margin[j],
                        0.0,
                        m.jnt_solref[j],
                        m.jnt_solimp[j],
                    ));
                    continue;
                }
                for (kind, bound, jac) in [
                    (RowKind::LimitLower, m.jnt_range[j][0], 1.0),
                    (RowKind::LimitUpper, m.jnt_range[j][1], -1.0),
                ] {
                    rows.push(row(
                        kind,
                        j,
                        d,
                        jac,
                        q,
                        bound,
                        m.jnt_margin[j],
                        0.0,
                        m.jnt_solref[j],
                        m.jnt_solimp[j],
                    ));
                }
            }
        }
        self.add_contacts(m, sc, &mut rows, &dof_tree_body);
        // trees with rows, in order of their first dof
        let mut trees: Vec<TreeC> = Vec::new();
        let mut tree_of_root: std::collections::BTreeMap<usize, usize> = Default::default();
        let mut roots: Vec<usize> = rows.iter().map(|r| r.tree).collect();
        roots.sort_unstable();
        roots.dedup();
        for &root in &roots {
            let dofs: Vec<usize> = (0..m.nv).filter(|&i| dof_tree_body[i] == root).collect();
            let t = trees.len();
            tree_of_root.insert(root, t);
            for &i in &dofs {
                self.dof_tree[i] = t;
            }
            trees.push(TreeC {
                dof0: dofs[0],
                dof1: dofs[dofs.len() - 1] + 1,
                rows: Vec::new(),
            });
        }
        for (k, r) in rows.iter_mut().enumerate() {
            let t = tree_of_root[&r.tree];
            r.tree = t;
            trees[t].rows.push(k);
        }
        self.all_rows = (0..rows.len()).collect();
        self.rows = rows;
        self.trees = trees;
    }
}

impl<R: Real> Consts<R> {
    /// The candidate pairs, their contact slots and the slots' rows
    /// (mj_collision's pairs, mj_contactParam's mixing, mj_instantiateContact's
    /// rows, the constant parts of mj_diagApprox and mj_makeImpedance).
    fn add_contacts(
        &mut self,
        m: &Model,
        sc: &SetConst,
        rows: &mut Vec<RowC<R>>,
        dof_tree_body: &[usize],
    ) {
        use crate::collision::{
            body_chain, candidate_pairs, type_order, ContactC, PairC, PairKind,
        };
        let sp = R::splat;
        let opt = &m.opt;
        for (ga, gb) in candidate_pairs(m) {
            let (g1, g2) = if type_order(m.geom_type[ga]) > type_order(m.geom_type[gb]) {
                (gb, ga)
            } else {
                (ga, gb)
            };
            let Some(kind) = PairKind::of(m.geom_type[g1], m.geom_type[g2]) else {
                continue; // refused by check_supported
            };
            let margin = m.geom_margin[g1] + m.geom_margin[g2];
            let gap = m.geom_gap[g1] + m.geom_gap[g2];
            let (b1, b2) = (m.geom_bodyid[g1], m.geom_bodyid[g2]);
            let (c1, c2) = (body_chain(m, b1), body_chain(m, b2));
            let (chain, sign, body) = if c2.len() >= c1.len() {
                (c2[c1.len()..].to_vec(), 1.0, b2)
            } else {
                (c1[c2.len()..].to_vec(), -1.0, b1)
            };
            if chain.is_empty() {
                continue; // no dof moves the pair apart: MuJoCo drops it
            }
            let (condim, friction, solref, solimp) = contact_param(m, g1, g2);
            let pair = self.pairs.len();
            let contact0 = self.contacts.len();
            self.pairs.push(PairC {
                g1,
                g2,
                kind,
                size1: m.geom_size[g1].map(sp),
                size2: m.geom_size[g2].map(sp),
                margin_gap: sp(margin + gap),
                bound: sp(m.geom_rbound[g1] + m.geom_rbound[g2] + margin + gap),
                contact0,
            });
            let (iw1, iw2) = (sc.body_invweight0[b1], sc.body_invweight0[b2]);
            let tran = iw1[0] + iw2[0];
            let rot = iw1[1] + iw2[1];
            let (rsolref, rsolimp) =
                solparam(solref, solimp, opt.timestep, opt.disabled(disable::REFSAFE));
            let k = if rsolref[0] > 0.0 {
                1.0 / (rsolimp[1] * rsolimp[1] * rsolref[0] * rsolref[0] * rsolref[1] * rsolref[1])
                    .max(MINVAL)
            } else {
                -rsolref[0] / (rsolimp[1] * rsolimp[1]).max(MINVAL)
            };
            let bb = if rsolref[1] > 0.0 {
                2.0 / (rsolimp[1] * rsolref[0]).max(MINVAL)
            } else {
                -rsolref[1] / rsolimp[1].max(MINVAL)
            };
            let (imp_a, imp_b) = impedance_coefs(&rsolimp.map(sp), rsolimp[4]);
            let nrow = if condim == 1 { 1 } else { 2 * (condim - 1) };
            for _ in 0..kind.max_contacts() {
                let slot = self.contacts.len();
                let row0 = rows.len();
                for r in 0..nrow {
                    // pyramid edges of friction direction j = r / 2
                    let j = r / 2;
                    let diag = if condim == 1 {
                        tran
                    } else {
                        let f = friction[j];
                        tran + f * f * (if j < 2 { tran } else { rot })
                    };
                    rows.push(RowC {
                        kind: if condim == 1 {
                            RowKind::ContactFrictionless
                        } else {
                            RowKind::ContactPyramidal
                        },
                        id: slot,
                        dof: chain[0],
                        jac: sp(0.0),
                        qposadr: 0,
                        bound: sp(0.0),
                        margin: sp(margin),
                        frictionloss: sp(0.0),
                        tree: dof_tree_body[chain[0]],
                        b: sp(bb),
                        k: sp(k),
                        solimp: rsolimp.map(sp),
                        imp_is_flat: rsolimp[0] == rsolimp[1] || rsolimp[2] <= MINVAL,
                        imp_flat: sp(0.5 * (rsolimp[0] + rsolimp[1])),
                        power: rsolimp[4],
                        imp_a,
                        imp_b,
                        diag_a: sp(diag),
                        contact: slot,
                        chain: chain.clone(),
                        jadr: self.njc,
                    });
                    self.njc += chain.len();
                }
                self.contacts.push(ContactC {
                    pair,
                    geom: [g1, g2],
                    dim: condim,
                    friction,
                    solref,
                    solimp,
                    includemargin: sp(margin),
                    chain: chain.clone(),
                    sign: sp(sign),
                    body,
                    row0,
                    nrow,
                    tran,
                    rot,
                    impratio: sp(opt.impratio.max(MINVAL)),
                    mu0: sp(friction[0]),
                });
            }
        }
    }
}

/// mj_contactParam for geoms `g1`, `g2`: condim, friction (5, at least
/// mjMINMU), solref, solimp. The higher priority wins; equal priorities
/// take the larger condim, solref / solimp mixed by solmix (solref's
/// direct format by the minimum), the larger friction.
pub fn contact_param(m: &Model, g1: usize, g2: usize) -> (usize, [f64; 5], [f64; 2], [f64; 5]) {
    const MINMU: f64 = 1e-5;
    let (p1, p2) = (m.geom_priority[g1], m.geom_priority[g2]);
    let (condim, fri, solref, solimp) = if p1 != p2 {
        let g = if p1 > p2 { g1 } else { g2 };
        (
            m.geom_condim[g] as usize,
            m.geom_friction[g],
            m.geom_solref[g],
            m.geom_solimp[g],
        )
    } else {
        let condim = m.geom_condim[g1].max(m.geom_condim[g2]) as usize;
        let (s1, s2) = (m.geom_solmix[g1], m.geom_solmix[g2]);
        let mix = if s1 >= MINVAL && s2 >= MINVAL {
            s1 / (s1 + s2)
        } else if s1 < MINVAL && s2 < MINVAL {
            0.5
        } else if s1 < MINVAL {
            0.0
        } else {
            1.0
        };
        let (r1, r2) = (m.geom_solref[g1], m.geom_solref[g2]);
        let solref = if r1[0] > 0.0 && r2[0] > 0.0 {
            [
                mix * r1[0] + (1.0 - mix) * r2[0],
                mix * r1[1] + (1.0 - mix) * r2[1],
            ]
        } else {
            [r1[0].min(r2[0]), r1[1].min(r2[1])]
        };
        let (i1, i2) = (m.geom_solimp[g1], m.geom_solimp[g2]);
        let solimp: [f64; 5] = std::array::from_fn(|i| mix * i1[i] + (1.0 - mix) * i2[i]);
        let (f1, f2) = (m.geom_friction[g1], m.geom_friction[g2]);
        (
            condim,
            [f1[0].max(f2[0]), f1[1].max(f2[1]), f1[2].max(f2[2])],
            solref,
            solimp,
        )
    };
    let friction = [fri[0], fri[0], fri[1], fri[2], fri[2]].map(|f| f.max(MINMU));
    (condim, friction, solref, solimp)
}

/// getsolparam: mixed solref formats replaced by the default, the
/// `solref[0] >= 2 timestep` safety clamp (unless disabled), solimp
/// clamped to its valid ranges.
pub fn solparam(
    mut solref: [f64; 2],
    mut solimp: [f64; 5],
    timestep: f64,
    refsafe_disabled: bool,
) -> ([f64; 2], [f64; 5]) {
    const MINIMP: f64 = 0.0001;
    const MAXIMP: f64 = 0.9999;
    if (solref[0] > 0.0) ^ (solref[1] > 0.0) {
        solref = crate::model::SOLREF;
    }
    if !refsafe_disabled && solref[0] > 0.0 {
        solref[0] = solref[0].max(2.0 * timestep);
    }
    solimp[0] = MAXIMP.min(MINIMP.max(solimp[0]));
    solimp[1] = MAXIMP.min(MINIMP.max(solimp[1]));
    solimp[2] = solimp[2].max(0.0);
    solimp[3] = MAXIMP.min(MINIMP.max(solimp[3]));
    solimp[4] = solimp[4].max(1.0);
    (solref, solimp)
}
