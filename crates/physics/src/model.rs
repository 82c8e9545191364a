//! `Model`: the compiled, constant description of a simulation, with MuJoCo's
//! field names and meanings (`mjModel`). Produced by the MJCF compiler
//! (`horde-mjcf`), read by every physics stage.
//!
//! Conventions, as in MuJoCo:
//! - Body 0 is the world body; it is included in every `body_*` array.
//! - Bodies are numbered so that every parent comes before its children
//!   (`body_parentid[i] < i` for `i > 0`), which every tree pass relies on.
//! - Joints and dofs are numbered in depth-first XML order.
//! - Quaternions are `(w, x, y, z)`; positions and frames are relative to the
//!   parent body (`body_pos`, `body_quat`) or to the body itself
//!   (`body_ipos`, `body_iquat`, `jnt_pos`, `jnt_axis`).
//! - The model is always `f64`; the batched `Data` may run in `f32`.

/// MuJoCo's default `solref` (`mj_defaultSolRefImp`): time constant 0.02 s,
/// damping ratio 1.
pub const SOLREF: [f64; 2] = [0.02, 1.0];
/// MuJoCo's default `solimp`: dmin 0.9, dmax 0.95, width 0.001, midpoint
/// 0.5, power 2.
pub const SOLIMP: [f64; 5] = [0.9, 0.95, 0.001, 0.5, 2.0];

/// Joint types (`mjtJoint`), in MuJoCo's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// `mjJNT_FREE`: 3 translations then a rotation; qpos = position (3) and
    /// unit quaternion (4), world frame; qvel = linear velocity (3, world
    /// frame) and angular velocity (3, body frame).
    Free,
    /// `mjJNT_BALL`: a rotation about `jnt_pos`; qpos = unit quaternion (4)
    /// relative to the parent frame, qvel = angular velocity (3, body frame).
    Ball,
    /// `mjJNT_SLIDE`: translation along `jnt_axis`.
    Slide,
    /// `mjJNT_HINGE`: rotation about `jnt_axis` through `jnt_pos`.
    Hinge,
}

impl JointType {
    /// MJCF spelling (`"free"`, `"ball"`, `"slide"`, `"hinge"`).
    pub fn as_str(self) -> &'static str {
        match self {
            JointType::Free => "free",
            JointType::Ball => "ball",
            JointType::Slide => "slide",
            JointType::Hinge => "hinge",
        }
    }

    /// Number of position coordinates (`qpos` entries): 7, 4, 1, 1.
    pub fn nq(self) -> usize {
        match self {
            JointType::Free => 7,
            JointType::Ball => 4,
            _ => 1,
        }
    }

    /// Number of degrees of freedom (`qvel` entries): 6, 3, 1, 1.
    pub fn nv(self) -> usize {
        match self {
            JointType::Free => 6,
            JointType::Ball => 3,
            _ => 1,
        }
    }
}

/// Numerical integrator (`mjtIntegrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// `mjINT_EULER`: semi-implicit Euler, with implicit damping when
    /// `eulerdamp` is enabled.
    Euler,
    /// `mjINT_RK4`: fourth-order Runge-Kutta over the whole forward dynamics.
    Rk4,
}

impl Integrator {
    /// MJCF spelling (`"Euler"`, `"RK4"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Euler => "Euler",
            Integrator::Rk4 => "RK4",
        }
    }
}

/// Friction cone type (`mjtCone`); only matters for contacts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cone {
    /// `mjCONE_PYRAMIDAL` (MuJoCo's default).
    Pyramidal,
    /// `mjCONE_ELLIPTIC`.
    Elliptic,
}

/// Constraint solver (`mjtSolver`). horde implements MuJoCo's default,
/// Newton; the compiler refuses PGS and CG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// `mjSOL_NEWTON`: the primal Newton method with exact line search.
    Newton,
}

/// `mjtDisableBit`: bits of [`Opt::disableflags`] (MuJoCo's values).
pub mod disable {
    /// mjDSBL_CONSTRAINT: the whole constraint solver.
    pub const CONSTRAINT: u32 = 1 << 0;
    /// mjDSBL_EQUALITY: equality constraints.
    pub const EQUALITY: u32 = 1 << 1;
    /// mjDSBL_FRICTIONLOSS: dof friction loss constraints.
    pub const FRICTIONLOSS: u32 = 1 << 2;
    /// mjDSBL_LIMIT: joint limit constraints.
    pub const LIMIT: u32 = 1 << 3;
    /// mjDSBL_CONTACT: contact constraints.
    pub const CONTACT: u32 = 1 << 4;
    /// mjDSBL_SPRING: passive spring forces.
    pub const SPRING: u32 = 1 << 5;
    /// mjDSBL_DAMPER: passive damping forces.
    pub const DAMPER: u32 = 1 << 6;
    /// mjDSBL_GRAVITY: gravity.
    pub const GRAVITY: u32 = 1 << 7;
    /// mjDSBL_CLAMPCTRL: clamping of ctrl to ctrlrange.
    pub const CLAMPCTRL: u32 = 1 << 8;
    /// mjDSBL_WARMSTART: warm start of the constraint solver.
    pub const WARMSTART: u32 = 1 << 9;
    /// mjDSBL_FILTERPARENT: parent-child collision filtering.
    pub const FILTERPARENT: u32 = 1 << 10;
    /// mjDSBL_ACTUATION: actuator forces.
    pub const ACTUATION: u32 = 1 << 11;
    /// mjDSBL_REFSAFE: the `solref[0] >= 2 timestep` safety clamp.
    pub const REFSAFE: u32 = 1 << 12;
    /// mjDSBL_ISLAND: constraint island discovery (one solve per island).
    pub const ISLAND: u32 = 1 << 18;
}

/// Geom shapes (`mjtGeom`) the compiler accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeomType {
    /// An infinite plane (z = 0 of its frame); size = (half-x, half-y,
    /// grid spacing), for rendering only. No mass.
    Plane,
    Sphere,
    Capsule,
    Ellipsoid,
    Cylinder,
    Box,
}

impl GeomType {
    /// MJCF spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            GeomType::Plane => "plane",
            GeomType::Sphere => "sphere",
            GeomType::Capsule => "capsule",
            GeomType::Ellipsoid => "ellipsoid",
            GeomType::Cylinder => "cylinder",
            GeomType::Box => "box",
        }
    }
}

/// Physics options (`mjOption`).
#[derive(Clone, Debug, PartialEq)]
pub struct Opt {
    /// timestep: simulation time step in seconds (MuJoCo default 0.002).
    pub timestep: f64,
    /// gravity: gravitational acceleration (MuJoCo default `0 0 -9.81`).
    pub gravity: [f64; 3],
    /// integrator: the integrator (MuJoCo default Euler).
    pub integrator: Integrator,
    /// eulerdamp: integrate dof damping implicitly in the Euler step
    /// (MuJoCo's `mjDSBL_EULERDAMP` flag cleared; enabled by default).
    pub eulerdamp: bool,
    /// cone: friction cone type (MuJoCo default pyramidal).
    pub cone: Cone,
    /// solver: constraint solver (MuJoCo default Newton).
    pub solver: Solver,
    /// iterations: maximum solver iterations (MuJoCo default 100).
    pub iterations: usize,
    /// tolerance: solver tolerance on the scaled improvement and gradient
    /// (MuJoCo default 1e-8).
    pub tolerance: f64,
    /// ls_iterations: maximum line-search evaluations per solver iteration
    /// (MuJoCo default 50).
    pub ls_iterations: usize,
    /// ls_tolerance: line-search tolerance, relative to `tolerance`
    /// (MuJoCo default 0.01).
    pub ls_tolerance: f64,
    /// impratio: ratio of frictional to normal constraint impedance
    /// (MuJoCo default 1).
    pub impratio: f64,
    /// o_margin: contact margin override (used with the override enable
    /// flag only; MuJoCo default 0).
    pub o_margin: f64,
    /// disableflags: MuJoCo's `mjtDisableBit` bits (see [`disable`]);
    /// `eulerdamp` is kept in its own field.
    pub disableflags: u32,
}

impl Default for Opt {
    fn default() -> Self {
        Opt {
            timestep: 0.002,
            gravity: [0.0, 0.0, -9.81],
            integrator: Integrator::Euler,
            eulerdamp: true,
            cone: Cone::Pyramidal,
            solver: Solver::Newton,
            iterations: 100,
            tolerance: 1e-8,
            ls_iterations: 50,
            ls_tolerance: 0.01,
            impratio: 1.0,
            o_margin: 0.0,
            disableflags: 0,
        }
    }
}

impl Opt {
    /// Whether `mjDSBL_*` bit `flag` is set in `disableflags`.
    pub fn disabled(&self, flag: u32) -> bool {
        self.disableflags & flag != 0
    }
}

/// The compiled model (`mjModel`). All arrays are indexed by MuJoCo ids.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// model name (`<mujoco model=...>`).
    pub name: String,

    // ---- sizes ----
    /// nq: number of generalized coordinates.
    pub nq: usize,
    /// nv: number of degrees of freedom.
    pub nv: usize,
    /// nu: number of actuators.
    pub nu: usize,
    /// nbody: number of bodies, the world body included.
    pub nbody: usize,
    /// njnt: number of joints.
    pub njnt: usize,
    /// ngeom: number of geoms.
    pub ngeom: usize,

    /// opt: physics options.
    pub opt: Opt,

    // ---- bodies (nbody) ----
    /// body_name: name of each body (`"world"` for body 0; empty if unnamed).
    pub body_name: Vec<String>,
    /// body_parentid: id of the parent body (0 for the world itself).
    pub body_parentid: Vec<usize>,
    /// body_rootid: id of the top ancestor below the world (0 for the world).
    pub body_rootid: Vec<usize>,
    /// body_weldid: id of the body this body is welded to (itself if it has
    /// joints, its parent's weldid otherwise; 0 for the world).
    pub body_weldid: Vec<usize>,
    /// body_jntnum: number of joints of each body.
    pub body_jntnum: Vec<usize>,
    /// body_jntadr: first joint id of each body (meaningful if jntnum > 0).
    pub body_jntadr: Vec<usize>,
    /// body_dofnum: number of dofs of each body.
    pub body_dofnum: Vec<usize>,
    /// body_dofadr: first dof id of each body (meaningful if dofnum > 0).
    pub body_dofadr: Vec<usize>,
    /// body_pos: position offset relative to the parent body frame.
    pub body_pos: Vec<[f64; 3]>,
    /// body_quat: orientation offset relative to the parent (unit, w x y z).
    pub body_quat: Vec<[f64; 4]>,
    /// body_ipos: centre of mass in the body frame.
    pub body_ipos: Vec<[f64; 3]>,
    /// body_iquat: principal-axes frame of inertia relative to the body frame.
    pub body_iquat: Vec<[f64; 4]>,
    /// body_mass: mass.
    pub body_mass: Vec<f64>,
    /// body_inertia: principal moments of inertia about the COM, in the
    /// `body_iquat` frame.
    pub body_inertia: Vec<[f64; 3]>,

    // ---- joints (njnt) ----
    /// jnt_name: name of each joint (empty if unnamed).
    pub jnt_name: Vec<String>,
    /// jnt_type: joint type.
    pub jnt_type: Vec<JointType>,
    /// jnt_bodyid: id of the body the joint belongs to.
    pub jnt_bodyid: Vec<usize>,
    /// jnt_qposadr: start address in `qpos`.
    pub jnt_qposadr: Vec<usize>,
    /// jnt_dofadr: start address in `qvel` (dof id).
    pub jnt_dofadr: Vec<usize>,
    /// jnt_pos: joint anchor in the body frame.
    pub jnt_pos: Vec<[f64; 3]>,
    /// jnt_axis: joint axis in the body frame (unit).
    pub jnt_axis: Vec<[f64; 3]>,
    /// jnt_stiffness: joint stiffness (spring force `-stiffness*(q -
    /// qpos_spring)` on a hinge/slide; on a ball joint the torque
    /// `-stiffness * subQuat(q, q_spring)`, the rotation vector from the
    /// spring orientation to the joint's; on a free joint both, for its
    /// position and its orientation).
    pub jnt_stiffness: Vec<f64>,
    /// jnt_limited: whether the joint has limits (a hinge/slide: a limit
    /// constraint row on each side that is within `jnt_margin`; a ball
    /// joint: one row on its rotation angle; never a free joint).
    pub jnt_limited: Vec<bool>,
    /// jnt_range: joint limits `[lo, hi]` (in radians for hinges; for a
    /// ball joint the largest rotation angle is `max(lo, hi)`).
    pub jnt_range: Vec<[f64; 2]>,
    /// jnt_margin: a limit row becomes active within this distance of the
    /// limit (MJCF `margin`, default 0).
    pub jnt_margin: Vec<f64>,
    /// jnt_solref: limit constraint reference `(timeconst, dampratio)`, or
    /// `(-stiffness, -damping)` when negative (MJCF `solreflimit`, default
    /// `0.02 1`).
    pub jnt_solref: Vec<[f64; 2]>,
    /// jnt_solimp: limit constraint impedance `(dmin, dmax, width,
    /// midpoint, power)` (MJCF `solimplimit`, default `0.9 0.95 0.001 0.5
    /// 2`).
    pub jnt_solimp: Vec<[f64; 5]>,

    // ---- generalized coordinates (nq) ----
    /// qpos0: reference configuration (`qpos` of a fresh `Data`).
    pub qpos0: Vec<f64>,
    /// qpos_spring: spring reference configuration (`springref` for a
    /// hinge/slide; `qpos0` for ball and free joints).
    pub qpos_spring: Vec<f64>,

    // ---- dofs (nv) ----
    /// dof_bodyid: id of the body each dof belongs to.
    pub dof_bodyid: Vec<usize>,
    /// dof_jntid: id of the joint each dof belongs to.
    pub dof_jntid: Vec<usize>,
    /// dof_parentid: the dof's parent in the kinematic tree (`None` = MuJoCo's -1).
    pub dof_parentid: Vec<Option<usize>>,
    /// dof_damping: viscous damping coefficient.
    pub dof_damping: Vec<f64>,
    /// dof_armature: armature inertia added to the diagonal of M.
    pub dof_armature: Vec<f64>,
    /// dof_frictionloss: dry friction force of each dof (a friction loss
    /// constraint row when > 0; MJCF joint `frictionloss`, default 0).
    pub dof_frictionloss: Vec<f64>,
    /// dof_solref: friction loss constraint reference (MJCF joint
    /// `solreffriction`, default `0.02 1`).
    pub dof_solref: Vec<[f64; 2]>,
    /// dof_solimp: friction loss constraint impedance (MJCF joint
    /// `solimpfriction`, default `0.9 0.95 0.001 0.5 2`).
    pub dof_solimp: Vec<[f64; 5]>,

    // ---- geoms (ngeom) ----
    /// geom_name: name of each geom (empty if unnamed).
    pub geom_name: Vec<String>,
    /// geom_type: shape.
    pub geom_type: Vec<GeomType>,
    /// geom_bodyid: id of the body each geom belongs to.
    pub geom_bodyid: Vec<usize>,
    /// geom_size: shape parameters as MuJoCo stores them (half-sizes / radius,
    /// half-length).
    pub geom_size: Vec<[f64; 3]>,
    /// geom_pos: position in the body frame.
    pub geom_pos: Vec<[f64; 3]>,
    /// geom_quat: orientation in the body frame.
    pub geom_quat: Vec<[f64; 4]>,
    /// geom_contype: contact type bitmask (two geoms can collide when
    /// `contype_a & conaffinity_b` or `contype_b & conaffinity_a` is
    /// non-zero; see [`crate::collision::candidate_pairs`]).
    pub geom_contype: Vec<u32>,
    /// geom_conaffinity: contact affinity bitmask.
    pub geom_conaffinity: Vec<u32>,
    /// geom_condim: contact dimensionality (1, 3, 4 or 6; default 3).
    pub geom_condim: Vec<u32>,
    /// geom_priority: contact parameter mixing priority (default 0).
    pub geom_priority: Vec<i32>,
    /// geom_friction: sliding, torsional, rolling friction (default `1
    /// 0.005 0.0001`).
    pub geom_friction: Vec<[f64; 3]>,
    /// geom_solmix: solver parameter mixing weight (default 1).
    pub geom_solmix: Vec<f64>,
    /// geom_solref: contact constraint reference (default `0.02 1`).
    pub geom_solref: Vec<[f64; 2]>,
    /// geom_solimp: contact constraint impedance (default `0.9 0.95 0.001
    /// 0.5 2`).
    pub geom_solimp: Vec<[f64; 5]>,
    /// geom_margin: contact detection distance (default 0).
    pub geom_margin: Vec<f64>,
    /// geom_gap: contacts within `margin - gap` are not active rows
    /// (default 0).
    pub geom_gap: Vec<f64>,
    /// geom_rbound: radius of the bounding sphere about `geom_pos` (0 for
    /// planes: infinite).
    pub geom_rbound: Vec<f64>,
    /// geom_rgba: colour for rendering (the geom's `rgba`, default `0.5 0.5
    /// 0.5 1`; a material's colour is not read). No effect on dynamics.
    pub geom_rgba: Vec<[f64; 4]>,

    // ---- actuators (nu), motors only ----
    /// actuator_name: name of each actuator (empty if unnamed).
    pub actuator_name: Vec<String>,
    /// actuator_trnid: the joint each actuator drives (MuJoCo's
    /// `actuator_trnid[:, 0]` with `actuator_trntype == mjTRN_JOINT`).
    pub actuator_trnid: Vec<usize>,
    /// actuator_gear: transmission gain (MuJoCo's `actuator_gear[:, 0]`).
    pub actuator_gear: Vec<f64>,
    /// actuator_ctrllimited: whether `ctrl` is clamped to `actuator_ctrlrange`.
    pub actuator_ctrllimited: Vec<bool>,
    /// actuator_ctrlrange: control range `[lo, hi]`.
    pub actuator_ctrlrange: Vec<[f64; 2]>,
}
