//! What the engine can simulate: [`Model::check_supported`] and the errors
//! it reports.

use crate::model::{JointType, Model};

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

/// The solver's impedance needs an integer sigmoid power (MuJoCo's
/// `mju_pow` for a fractional power is not reproduced lane by lane).
fn check_solimp(s: &[f64; 5], what: &str) -> Result<(), PhysicsError> {
    if s.iter().any(|x| !x.is_finite()) {
        return Err(invalid(format!("{what} {s:?} is not finite")));
    }
    let p = s[4].max(1.0);
    if p.fract() != 0.0 || p > 64.0 {
        return Err(PhysicsError::Unsupported(format!(
            "{what} has power {}: only integer powers up to 64 are simulated",
            s[4]
        )));
    }
    Ok(())
}

impl Model {
    /// Checks that the engine can simulate this model faithfully: array
    /// sizes agree with `nq`/`nv`/`nu`/`nbody`/`njnt`/`ngeom`, bodies are
    /// numbered parents first, joints and dofs are numbered body by body,
    /// limits are well formed (hinge/slide `lo < hi`, no limited free
    /// joint), `solimp` powers are integers, and the model uses nothing
    /// that is not simulated yet: contacts (geoms that can collide by
    /// `geom_contype`/`geom_conaffinity`) are rejected with an error that
    /// says so.
    pub fn check_supported(&self) -> Result<(), PhysicsError> {
        let m = self;
        let sizes: [(&str, usize, usize); 54] = [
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
            ("jnt_margin", m.jnt_margin.len(), m.njnt),
            ("jnt_solref", m.jnt_solref.len(), m.njnt),
            ("jnt_solimp", m.jnt_solimp.len(), m.njnt),
            ("dof_frictionloss", m.dof_frictionloss.len(), m.nv),
            ("dof_solref", m.dof_solref.len(), m.nv),
            ("dof_solimp", m.dof_solimp.len(), m.nv),
            ("geom_condim", m.geom_condim.len(), m.ngeom),
            ("geom_priority", m.geom_priority.len(), m.ngeom),
            ("geom_friction", m.geom_friction.len(), m.ngeom),
            ("geom_solmix", m.geom_solmix.len(), m.ngeom),
            ("geom_solref", m.geom_solref.len(), m.ngeom),
            ("geom_solimp", m.geom_solimp.len(), m.ngeom),
            ("geom_margin", m.geom_margin.len(), m.ngeom),
            ("geom_gap", m.geom_gap.len(), m.ngeom),
            ("geom_rbound", m.geom_rbound.len(), m.ngeom),
            ("geom_rgba", m.geom_rgba.len(), m.ngeom),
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
        if m.opt.timestep.is_nan() || m.opt.timestep <= 0.0 || m.opt.timestep.is_infinite() {
            return Err(invalid(format!(
                "timestep {} must be positive",
                m.opt.timestep
            )));
        }
        let nq: usize = m.jnt_type.iter().map(|t| t.nq()).sum();
        let nv: usize = m.jnt_type.iter().map(|t| t.nv()).sum();
        if nq != m.nq || nv != m.nv {
            return Err(invalid(format!(
                "the joints have {nq} coordinates and {nv} dofs, but nq = {}, nv = {}",
                m.nq, m.nv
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
            let dofs: usize = (adr..adr + num)
                .map(|j| m.jnt_type.get(j).map_or(0, |t| t.nv()))
                .sum();
            if m.body_dofnum[i] != dofs
                || (num > 0 && m.jnt_dofadr.get(adr) != Some(&m.body_dofadr[i]))
            {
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
        let (mut qadr, mut dadr) = (0, 0);
        for j in 0..m.njnt {
            let name = &m.jnt_name[j];
            let t = m.jnt_type[j];
            if m.jnt_qposadr[j] != qadr || m.jnt_dofadr[j] != dadr {
                return Err(invalid(format!(
                    "joint {j} ({name:?}): qposadr/dofadr {}/{} should be {qadr}/{dadr}",
                    m.jnt_qposadr[j], m.jnt_dofadr[j]
                )));
            }
            let b = m.jnt_bodyid[j];
            if b == 0
                || b >= m.nbody
                || !(m.body_jntadr[b]..m.body_jntadr[b] + m.body_jntnum[b]).contains(&j)
            {
                return Err(invalid(format!("joint {j} ({name:?}) has bodyid {b}")));
            }
            if t == JointType::Free && m.body_jntnum[b] != 1 {
                return Err(invalid(format!(
                    "joint {j} ({name:?}) is a free joint sharing body {b} with other joints"
                )));
            }
            for d in dadr..dadr + t.nv() {
                if m.dof_bodyid[d] != b || m.dof_jntid[d] != j {
                    return Err(invalid(format!("dof {d} does not belong to joint {j}")));
                }
            }
            if m.jnt_limited[j] && t == JointType::Free {
                return Err(invalid(format!(
                    "joint {j} ({name:?}) is a limited free joint (MuJoCo never limits free joints)"
                )));
            }
            if m.jnt_limited[j] {
                let [lo, hi] = m.jnt_range[j];
                // a ball joint's limit is the angle max(range) (MJCF
                // demands range[0] = 0); a hinge/slide needs lo < hi
                let bad_range = if t == JointType::Ball {
                    !lo.is_finite() || !hi.is_finite()
                } else {
                    lo.is_nan() || hi.is_nan() || lo >= hi
                };
                if bad_range || !m.jnt_margin[j].is_finite() {
                    return Err(invalid(format!(
                        "joint {j} ({name:?}) has range [{lo}, {hi}], margin {}",
                        m.jnt_margin[j]
                    )));
                }
                check_solimp(
                    &m.jnt_solimp[j],
                    &format!("joint {j} ({name:?}) solimplimit"),
                )?;
            }
            if matches!(t, JointType::Hinge | JointType::Slide) {
                let a = m.jnt_axis[j];
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if (n - 1.0).abs() >= 1e-9 || n.is_nan() {
                    return Err(invalid(format!(
                        "joint {j} ({name:?}) axis {a:?} is not a unit vector"
                    )));
                }
            }
            qadr += t.nq();
            dadr += t.nv();
        }
        for d in 0..m.nv {
            let f = m.dof_frictionloss[d];
            if f.is_nan() || f < 0.0 || f.is_infinite() {
                return Err(invalid(format!("dof {d} has frictionloss {f}")));
            }
            if f > 0.0 {
                check_solimp(&m.dof_solimp[d], &format!("dof {d} solimpfriction"))?;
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
        for (g1, g2) in crate::collision::candidate_pairs(m) {
            if let Some(why) = crate::collision::unsupported_pair(m, g1, g2) {
                return Err(PhysicsError::Unsupported(format!(
                    "geoms {g1} ({:?}, {}) and {g2} ({:?}, {}) can collide: {why}",
                    m.geom_name[g1],
                    m.geom_type[g1].as_str(),
                    m.geom_name[g2],
                    m.geom_type[g2].as_str()
                )));
            }
        }
        if m.opt.cone == crate::model::Cone::Elliptic
            && !crate::collision::candidate_pairs(m).is_empty()
        {
            return Err(PhysicsError::Unsupported(
                "elliptic friction cones are not simulated yet (cone=\"pyramidal\" is)".into(),
            ));
        }
        for g in 0..m.ngeom {
            if !matches!(m.geom_condim[g], 1 | 3 | 4 | 6) {
                return Err(invalid(format!("geom {g} has condim {}", m.geom_condim[g])));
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
