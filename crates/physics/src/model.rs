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

/// Joint types (`mjtJoint`). Only the 1-dof joints are supported so far.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// `mjJNT_SLIDE`: translation along `jnt_axis`.
    Slide,
    /// `mjJNT_HINGE`: rotation about `jnt_axis` through `jnt_pos`.
    Hinge,
}

impl JointType {
    /// MJCF spelling (`"slide"`, `"hinge"`).
    pub fn as_str(self) -> &'static str {
        match self {
            JointType::Slide => "slide",
            JointType::Hinge => "hinge",
        }
    }
}

/// Numerical integrator (`mjtIntegrator`). Only Euler is supported so far.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// `mjINT_EULER`: semi-implicit Euler, with implicit damping when
    /// `eulerdamp` is enabled.
    Euler,
}

/// Geom shapes (`mjtGeom`) the compiler accepts for inertia computation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeomType {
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
    /// (MuJoCo's `mjENBL`/`mjDSBL_EULERDAMP` flag, enabled by default).
    pub eulerdamp: bool,
}

impl Default for Opt {
    fn default() -> Self {
        Opt {
            timestep: 0.002,
            gravity: [0.0, 0.0, -9.81],
            integrator: Integrator::Euler,
            eulerdamp: true,
        }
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
    /// jnt_stiffness: joint stiffness (spring force `-stiffness*(q - qpos_spring)`).
    pub jnt_stiffness: Vec<f64>,
    /// jnt_limited: whether the joint has limits (parsed and stored; limit
    /// constraints are not simulated yet, see `Model::check_supported`).
    pub jnt_limited: Vec<bool>,
    /// jnt_range: joint limits `[lo, hi]` (in radians for hinges).
    pub jnt_range: Vec<[f64; 2]>,

    // ---- generalized coordinates (nq) ----
    /// qpos0: reference configuration (`qpos` of a fresh `Data`).
    pub qpos0: Vec<f64>,
    /// qpos_spring: spring reference configuration (`springref`).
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
    /// geom_contype: contact type bitmask (must be 0 for now: contacts are
    /// not simulated).
    pub geom_contype: Vec<u32>,
    /// geom_conaffinity: contact affinity bitmask (must be 0 for now).
    pub geom_conaffinity: Vec<u32>,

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
