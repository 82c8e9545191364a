//! What the engine can simulate: [`Model::check_supported`] and the errors
//! it reports.

use crate::model::{Integrator, JointType, Model};

/// Errors of the physics crate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PhysicsError {
    /// A feature the model uses that this engine does not simulate.
    #[error("unsupported model feature: {0}")]
    Unsupported(String),
    /// The model's arrays are inconsistent with each other.
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// A batch of zero worlds was requested.
    #[error("a batch needs at least one world (got nworld = 0)")]
    NoWorlds,
}

fn invalid(msg: String) -> PhysicsError {
    PhysicsError::InvalidModel(msg)
}

impl Model {
    /// Checks that the engine can simulate this model faithfully: array
    /// sizes agree with `nq`/`nv`/`nu`/`nbody`/`njnt`/`ngeom`, bodies are
    /// numbered parents first, every joint is a 1-dof hinge or slide whose
    /// dof is joint-numbered, the integrator is Euler, and the model uses
    /// nothing that is not simulated yet: joint limits (`jnt_limited`, the
    /// limit constraint is not enforced) and contacts (non-zero
    /// `geom_contype`/`geom_conaffinity`) are rejected with an error that
    /// says so.
    pub fn check_supported(&self) -> Result<(), PhysicsError> {
        let m = self;
        let sizes: [(&str, usize, usize); 38] = [
            ("body_parentid", m.body_parentid.len(), m.nbody),
            ("body_rootid", m.body_rootid.len(), m.nbody),
            ("body_weldid", m.body_weldid.len(), m.nbody),
            ("body_jntnum", m.body_jntnum.len(), m.nbody),
            ("body_jntadr", m.body_jntadr.len(), m.nbody),
            ("body_dofnum", m.body_dofnum.len(), m.nbody),
            ("body_dofadr", m.body_dofadr.len(), m.nbody),
            ("body_pos", m.body_pos.len(), m.nbody),
            ("body_quat", m.body_quat.len(), m.nbody),
            ("body_ipos", m.body_ipos.len(), m.nbody),
            ("body_iquat", m.body_iquat.len(), m.nbody),
            ("body_mass", m.body_mass.len(), m.nbody),
            ("body_inertia", m.body_inertia.len(), m.nbody),
            ("body_name", m.body_name.len(), m.nbody),
            ("jnt_type", m.jnt_type.len(), m.njnt),
            ("jnt_bodyid", m.jnt_bodyid.len(), m.njnt),
            ("jnt_qposadr", m.jnt_qposadr.len(), m.njnt),
            ("jnt_dofadr", m.jnt_dofadr.len(), m.njnt),
            ("jnt_pos", m.jnt_pos.len(), m.njnt),
            ("jnt_axis", m.jnt_axis.len(), m.njnt),
            ("jnt_stiffness", m.jnt_stiffness.len(), m.njnt),
            ("jnt_limited", m.jnt_limited.len(), m.njnt),
            ("jnt_range", m.jnt_range.len(), m.njnt),
            ("jnt_name", m.jnt_name.len(), m.njnt),
            ("qpos0", m.qpos0.len(), m.nq),
            ("qpos_spring", m.qpos_spring.len(), m.nq),
            ("dof_bodyid", m.dof_bodyid.len(), m.nv),
            ("dof_jntid", m.dof_jntid.len(), m.nv),
            ("dof_parentid", m.dof_parentid.len(), m.nv),
            ("dof_damping", m.dof_damping.len(), m.nv),
            ("dof_armature", m.dof_armature.len(), m.nv),
            ("geom_contype", m.geom_contype.len(), m.ngeom),
            ("geom_conaffinity", m.geom_conaffinity.len(), m.ngeom),
            ("actuator_trnid", m.actuator_trnid.len(), m.nu),
            ("actuator_gear", m.actuator_gear.len(), m.nu),
            ("actuator_ctrllimited", m.actuator_ctrllimited.len(), m.nu),
            ("actuator_ctrlrange", m.actuator_ctrlrange.len(), m.nu),
            ("geom_bodyid", m.geom_bodyid.len(), m.ngeom),
        ];
        for (name, got, want) in sizes {
            if got != want {
                return Err(invalid(format!(
                    "{name} has {got} entries, expected {want}"
                )));
            }
        }
        if m.nbody == 0 {
            return Err(invalid("nbody = 0: the world body is missing".into()));
        }
        if m.opt.integrator != Integrator::Euler {
            return Err(PhysicsError::Unsupported(format!(
                "integrator {:?} (only Euler is implemented)",
                m.opt.integrator
            )));
        }
        if m.opt.timestep.is_nan() || m.opt.timestep <= 0.0 || m.opt.timestep.is_infinite() {
            return Err(invalid(format!(
                "timestep {} must be positive",
                m.opt.timestep
            )));
        }
        if m.nq != m.nv || m.njnt != m.nv {
            return Err(PhysicsError::Unsupported(format!(
                "nq = {}, nv = {}, njnt = {}: only 1-dof joints (hinge, slide) are supported",
                m.nq, m.nv, m.njnt
            )));
        }
        for i in 1..m.nbody {
            let p = m.body_parentid[i];
            if p >= i {
                return Err(invalid(format!(
                    "body {i} has parent {p}: parents must be numbered before children"
                )));
            }
            let r = m.body_rootid[i];
            let expect = if p == 0 { i } else { m.body_rootid[p] };
            if r != expect {
                return Err(invalid(format!(
                    "body {i} has rootid {r}, expected {expect}"
                )));
            }
        }
        let mut next_jnt = 0;
        for i in 0..m.nbody {
            let (adr, num) = (m.body_jntadr[i], m.body_jntnum[i]);
            if num > 0 && adr != next_jnt {
                return Err(invalid(format!(
                    "body {i}: joints must be numbered body by body (jntadr {adr}, expected {next_jnt})"
                )));
            }
            if m.body_dofnum[i] != num || (num > 0 && m.body_dofadr[i] != adr) {
                return Err(invalid(format!("body {i}: dofs do not match its joints")));
            }
            next_jnt += num;
        }
        if next_jnt != m.njnt {
            return Err(invalid(format!(
                "bodies own {next_jnt} joints, njnt = {}",
                m.njnt
            )));
        }
        for j in 0..m.njnt {
            let name = &m.jnt_name[j];
            match m.jnt_type[j] {
                JointType::Hinge | JointType::Slide => {}
                JointType::Free | JointType::Ball => {
                    return Err(PhysicsError::Unsupported(format!(
                        "joint {j} ({name:?}) is a {} joint: only hinge and slide joints are simulated yet",
                        m.jnt_type[j].as_str()
                    )))
                }
            }
            if m.jnt_qposadr[j] != j || m.jnt_dofadr[j] != j {
                return Err(invalid(format!(
                    "joint {j} ({name:?}): qposadr/dofadr must equal the joint id for 1-dof joints"
                )));
            }
            let b = m.jnt_bodyid[j];
            if b == 0
                || b >= m.nbody
                || !(m.body_jntadr[b]..m.body_jntadr[b] + m.body_jntnum[b]).contains(&j)
            {
                return Err(invalid(format!("joint {j} ({name:?}) has bodyid {b}")));
            }
            if m.dof_bodyid[j] != b || m.dof_jntid[j] != j {
                return Err(invalid(format!("dof {j} does not belong to joint {j}")));
            }
            if m.jnt_limited[j] {
                return Err(PhysicsError::Unsupported(format!(
                    "joint {j} ({name:?}) is limited (jnt_limited): joint limits are not enforced by this engine yet"
                )));
            }
            let a = m.jnt_axis[j];
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if (n - 1.0).abs() >= 1e-9 || n.is_nan() {
                return Err(invalid(format!(
                    "joint {j} ({name:?}) axis {a:?} is not a unit vector"
                )));
            }
        }
        // dof_parentid must be the last dof of the nearest ancestor with dofs.
        for j in 0..m.nv {
            let mut p = m.body_parentid[m.dof_bodyid[j]];
            let mut expect = None;
            if j > 0 && m.dof_bodyid[j - 1] == m.dof_bodyid[j] {
                expect = Some(j - 1);
            } else {
                while p > 0 {
                    if m.body_dofnum[p] > 0 {
                        expect = Some(m.body_dofadr[p] + m.body_dofnum[p] - 1);
                        break;
                    }
                    p = m.body_parentid[p];
                }
            }
            if m.dof_parentid[j] != expect {
                return Err(invalid(format!(
                    "dof {j} has parent {:?}, expected {expect:?}",
                    m.dof_parentid[j]
                )));
            }
        }
        for g in 0..m.ngeom {
            if m.geom_contype[g] != 0 || m.geom_conaffinity[g] != 0 {
                return Err(PhysicsError::Unsupported(format!(
                    "geom {g} ({:?}) has contype {} / conaffinity {}: contacts are not simulated by this engine yet (set both to 0)",
                    m.geom_name[g], m.geom_contype[g], m.geom_conaffinity[g]
                )));
            }
        }
        for a in 0..m.nu {
            if m.actuator_trnid[a] >= m.njnt {
                return Err(invalid(format!(
                    "actuator {a} drives joint {} of {}",
                    m.actuator_trnid[a], m.njnt
                )));
            }
            let [lo, hi] = m.actuator_ctrlrange[a];
            if m.actuator_ctrllimited[a] && (lo > hi || lo.is_nan() || hi.is_nan()) {
                return Err(invalid(format!("actuator {a} has ctrlrange [{lo}, {hi}]")));
            }
        }
        for i in 0..m.nbody {
            let bad = |x: f64| x.is_nan() || x < 0.0;
            if bad(m.body_mass[i]) || m.body_inertia[i].iter().any(|&x| bad(x)) {
                return Err(invalid(format!(
                    "body {i} has negative or NaN mass/inertia"
                )));
            }
        }
        Ok(())
    }
}
