//! Spec -> Model: MuJoCo's compiler rules (`mjCBody::Compile`,
//! `mjCGeom::Compile`, `mjCJoint::Compile`, `mjCActuator::Compile`,
//! `mjCModel::CopyTree`), in the same order of operations so that the
//! compiled numbers carry MuJoCo's bits.

use crate::error::{ErrorKind, MjcfError};
use crate::inertia::{geom_inertia, geom_volume, size_count};
use crate::math::{
    full_inertia, globalinertia, normvec, offcenter, resolve_orientation, z2quat, Alt, MJ_EPS,
    MJ_MINVAL, MJ_PI,
};
use crate::reader::{Ctx, Spec, Src, Tri};
use horde_physics::{GeomType, JointType, Model};
use std::collections::HashMap;

type Result<T> = std::result::Result<T, MjcfError>;

/// Geom groups whose geoms contribute to body inertia (MuJoCo's default
/// `compiler inertiagrouprange="0 5"`).
const INERTIA_GROUPS: std::ops::RangeInclusive<i64> = 0..=5;

/// A compiled geom (frame, size, and its own mass properties).
struct Geom {
    size: [f64; 3],
    pos: [f64; 3],
    quat: [f64; 4],
    mass: f64,
    inertia: [f64; 3],
}

fn orientation(ctx: &Ctx, src: Src, alt: &Alt, degree: bool, seq: &[u8; 3]) -> Result<[f64; 4]> {
    resolve_orientation(alt, degree, seq)
        .map_err(|e| ctx.src_err(ErrorKind::Invalid, src, Some(alt.attr()), e))
}

/// Check that no two named objects of one kind share a name.
fn unique_names<'s>(
    ctx: &Ctx,
    items: impl Iterator<Item = (&'s str, Src)>,
    what: &str,
) -> Result<()> {
    let mut seen: HashMap<&str, ()> = HashMap::new();
    for (name, src) in items {
        if name.is_empty() {
            continue;
        }
        if seen.insert(name, ()).is_some() {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                src,
                Some("name"),
                format!("repeated {what} name {name:?}"),
            ));
        }
    }
    Ok(())
}

/// Compile a spec into a model.
pub(crate) fn compile(ctx: &Ctx, spec: &Spec) -> Result<Model> {
    let c = &spec.compiler;
    let nbody = spec.bodies.len();
    let njnt = spec.joints.len();
    let ngeom = spec.geoms.len();

    unique_names(
        ctx,
        spec.bodies.iter().map(|b| (b.name.as_str(), b.src)),
        "body",
    )?;
    unique_names(
        ctx,
        spec.joints.iter().map(|j| (j.name.as_str(), j.src)),
        "joint",
    )?;
    unique_names(
        ctx,
        spec.geoms.iter().map(|g| (g.name.as_str(), g.src)),
        "geom",
    )?;
    unique_names(
        ctx,
        spec.motors.iter().map(|m| (m.name.as_str(), m.src)),
        "actuator",
    )?;

    for g in &spec.geoms {
        if let Some((name, at)) = &g.material {
            if !spec.materials.contains(name) {
                return Err(ctx.err(
                    ErrorKind::MissingReference,
                    *at,
                    g.src.tag,
                    Some("material"),
                    format!("material {name:?} not found among the <asset> materials"),
                ));
            }
        }
    }

    let nq: usize = spec.joints.iter().map(|j| j.jtype.nq()).sum();
    let nv: usize = spec.joints.iter().map(|j| j.jtype.nv()).sum();
    let mut m = Model {
        name: spec.model.clone(),
        nq,
        nv,
        nu: spec.motors.len(),
        nbody,
        njnt,
        ngeom,
        opt: spec.option.clone(),
        body_name: Vec::with_capacity(nbody),
        body_parentid: Vec::with_capacity(nbody),
        body_rootid: Vec::with_capacity(nbody),
        body_weldid: Vec::with_capacity(nbody),
        body_jntnum: Vec::with_capacity(nbody),
        body_jntadr: Vec::with_capacity(nbody),
        body_dofnum: Vec::with_capacity(nbody),
        body_dofadr: Vec::with_capacity(nbody),
        body_pos: Vec::with_capacity(nbody),
        body_quat: Vec::with_capacity(nbody),
        body_ipos: Vec::with_capacity(nbody),
        body_iquat: Vec::with_capacity(nbody),
        body_mass: Vec::with_capacity(nbody),
        body_inertia: Vec::with_capacity(nbody),
        jnt_name: Vec::with_capacity(njnt),
        jnt_type: Vec::with_capacity(njnt),
        jnt_bodyid: Vec::with_capacity(njnt),
        jnt_qposadr: Vec::with_capacity(njnt),
        jnt_dofadr: Vec::with_capacity(njnt),
        jnt_pos: Vec::with_capacity(njnt),
        jnt_axis: Vec::with_capacity(njnt),
        jnt_stiffness: Vec::with_capacity(njnt),
        jnt_limited: Vec::with_capacity(njnt),
        jnt_range: Vec::with_capacity(njnt),
        jnt_margin: Vec::with_capacity(njnt),
        jnt_solref: Vec::with_capacity(njnt),
        jnt_solimp: Vec::with_capacity(njnt),
        qpos0: Vec::with_capacity(nq),
        qpos_spring: Vec::with_capacity(nq),
        dof_bodyid: Vec::with_capacity(nv),
        dof_jntid: Vec::with_capacity(nv),
        dof_parentid: Vec::with_capacity(nv),
        dof_damping: Vec::with_capacity(nv),
        dof_armature: Vec::with_capacity(nv),
        dof_frictionloss: Vec::with_capacity(nv),
        dof_solref: Vec::with_capacity(nv),
        dof_solimp: Vec::with_capacity(nv),
        geom_name: Vec::with_capacity(ngeom),
        geom_type: Vec::with_capacity(ngeom),
        geom_bodyid: Vec::with_capacity(ngeom),
        geom_size: Vec::with_capacity(ngeom),
        geom_pos: Vec::with_capacity(ngeom),
        geom_quat: Vec::with_capacity(ngeom),
        geom_contype: Vec::with_capacity(ngeom),
        geom_conaffinity: Vec::with_capacity(ngeom),
        geom_condim: Vec::with_capacity(ngeom),
        geom_priority: Vec::with_capacity(ngeom),
        geom_friction: Vec::with_capacity(ngeom),
        geom_solmix: Vec::with_capacity(ngeom),
        geom_solref: Vec::with_capacity(ngeom),
        geom_solimp: Vec::with_capacity(ngeom),
        geom_margin: Vec::with_capacity(ngeom),
        geom_gap: Vec::with_capacity(ngeom),
        geom_rbound: Vec::with_capacity(ngeom),
        geom_rgba: Vec::with_capacity(ngeom),
        actuator_name: Vec::new(),
        actuator_trnid: Vec::new(),
        actuator_gear: Vec::new(),
        actuator_ctrllimited: Vec::new(),
        actuator_ctrlrange: Vec::new(),
    };

    // per-body running state (MuJoCo's weldid and lastdof)
    let mut weldid = vec![0usize; nbody];
    let mut lastdof: Vec<Option<usize>> = vec![None; nbody];
    let mut dofadr = 0usize;
    let mut qposadr = 0usize;

    for (i, b) in spec.bodies.iter().enumerate() {
        // ---- body frame ----
        let mut quat = b.quat;
        normvec(&mut quat);
        if let Some(alt) = &b.alt {
            quat = orientation(ctx, b.src, alt, c.degree, &c.eulerseq)?;
        }
        let pos = b.pos;
        if i > 0 {
            weldid[i] = if b.joints.is_empty() {
                weldid[b.parent]
            } else {
                i
            };
        }

        // ---- explicit inertial ----
        let mut ipos: Option<[f64; 3]> = None;
        let mut iquat = [1.0, 0.0, 0.0, 0.0];
        let mut mass = 0.0;
        let mut inertia = [0.0; 3];
        if let Some(inr) = &b.inertial {
            ipos = Some(inr.pos);
            iquat = inr.quat;
            normvec(&mut iquat);
            mass = inr.mass;
            inertia = inr.diaginertia;
            if let Some(full) = &inr.fullinertia {
                if let Some(alt) = &inr.alt {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        inr.src,
                        Some(alt.attr()),
                        "fullinertia and inertial orientation cannot both be specified",
                    ));
                }
                let (q, d) = full_inertia(full).map_err(|e| {
                    ctx.src_err(ErrorKind::Invalid, inr.src, Some("fullinertia"), e)
                })?;
                iquat = q;
                inertia = d;
            }
            if let Some(alt) = &inr.alt {
                iquat = orientation(ctx, inr.src, alt, c.degree, &c.eulerseq)?;
            }
        }
        let explicit = b.inertial.is_some();

        // ---- geoms ----
        let mut bgeoms: Vec<(usize, Geom)> = Vec::with_capacity(b.geoms.len());
        for &gid in &b.geoms {
            let g = &spec.geoms[gid];
            // MuJoCo: "plane only allowed in static bodies" (mocap bodies,
            // the other exception, are not supported)
            if g.gtype == GeomType::Plane && weldid[i] != 0 {
                return Err(ctx.src_err(
                    ErrorKind::Invalid,
                    g.src,
                    Some("type"),
                    "plane geoms are only allowed in static bodies (the world body or bodies \
                     welded to it)",
                ));
            }
            let infer = i > 0
                && (!explicit || c.inertiafromgeom == Tri::True)
                && INERTIA_GROUPS.contains(&g.group);
            bgeoms.push((gid, compile_geom(ctx, spec, gid, infer)?));
        }

        // ---- inertia from geoms ----
        if i > 0
            && (c.inertiafromgeom == Tri::True
                || (ipos.is_none() && c.inertiafromgeom == Tri::Auto))
        {
            let sel: Vec<&Geom> = bgeoms
                .iter()
                .filter(|(gid, g)| {
                    INERTIA_GROUPS.contains(&spec.geoms[*gid].group) && g.mass > MJ_EPS
                })
                .map(|(_, g)| g)
                .collect();
            if sel.len() == 1 {
                ipos = Some(sel[0].pos);
                iquat = sel[0].quat;
                mass = sel[0].mass;
                inertia = sel[0].inertia;
            } else if sel.len() > 1 {
                let mut total = 0.0;
                let mut com = [0.0; 3];
                for g in &sel {
                    total += g.mass;
                    com[0] += g.mass * g.pos[0];
                    com[1] += g.mass * g.pos[1];
                    com[2] += g.mass * g.pos[2];
                }
                if total < MJ_EPS {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        b.src,
                        None,
                        "body mass is too small, cannot compute center of mass",
                    ));
                }
                let com = [com[0] / total, com[1] / total, com[2] / total];
                let mut toti = [0.0; 6];
                for g in &sel {
                    let d = [g.pos[0] - com[0], g.pos[1] - com[1], g.pos[2] - com[2]];
                    let i0 = globalinertia(&g.inertia, &g.quat);
                    let i1 = offcenter(g.mass, &d);
                    for k in 0..6 {
                        toti[k] = toti[k] + i0[k] + i1[k];
                    }
                }
                let (q, d) = full_inertia(&toti).map_err(|e| {
                    ctx.src_err(
                        ErrorKind::Invalid,
                        b.src,
                        None,
                        format!("error '{e}' in computing the principal axes of the geoms"),
                    )
                })?;
                ipos = Some(com);
                iquat = q;
                inertia = d;
                mass = total;
            }
        }

        // no inertial frame: MuJoCo copies the body frame
        let ipos = match ipos {
            Some(p) => p,
            None => {
                iquat = quat;
                pos
            }
        };

        if i > 0 {
            mass = mass.max(c.boundmass);
            for x in &mut inertia {
                *x = x.max(c.boundinertia);
            }
            if mass < 0.0 || inertia.iter().any(|&x| x < 0.0) {
                return Err(ctx.src_err(
                    ErrorKind::Invalid,
                    b.inertial.as_ref().map_or(b.src, |inr| inr.src),
                    None,
                    "mass and inertia cannot be negative",
                ));
            }
            if inertia[0] + inertia[1] < inertia[2]
                || inertia[0] + inertia[2] < inertia[1]
                || inertia[1] + inertia[2] < inertia[0]
            {
                if c.balanceinertia {
                    let mean = (inertia[0] + inertia[1] + inertia[2]) / 3.0;
                    inertia = [mean; 3];
                } else {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        b.inertial.as_ref().map_or(b.src, |inr| inr.src),
                        None,
                        format!(
                            "inertia must satisfy A + B >= C (principal moments {inertia:?}); \
                             use balanceinertia to fix"
                        ),
                    ));
                }
            }
        }

        // ---- joints ----
        let bdofs: usize = b.joints.iter().map(|&j| spec.joints[j].jtype.nv()).sum();
        if bdofs > 6 {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                b.src,
                None,
                format!("more than 6 dofs in body {:?}", b.name),
            ));
        }
        let mut hasball = false;
        for &jid in &b.joints {
            let j = &spec.joints[jid];
            if hasball && matches!(j.jtype, JointType::Ball | JointType::Hinge) {
                return Err(ctx.src_err(
                    ErrorKind::Invalid,
                    j.src,
                    Some("type"),
                    format!("ball followed by rotation in body {:?}", b.name),
                ));
            }
            hasball |= j.jtype == JointType::Ball;
            if j.jtype == JointType::Free {
                if b.joints.len() > 1 {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        j.src,
                        None,
                        "a free joint can only appear by itself (no other joints in its body)",
                    ));
                }
                if b.parent != 0 {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        j.src,
                        None,
                        "a free joint can only be used on top level (in a child of the world \
                         body)",
                    ));
                }
            }
        }
        let parent = if i == 0 { 0 } else { b.parent };
        let rootid = if i == 0 || b.parent == 0 {
            i
        } else {
            m.body_rootid[b.parent]
        };
        let mut last = if i == 0 { None } else { lastdof[b.parent] };
        m.body_name.push(b.name.clone());
        m.body_parentid.push(parent);
        m.body_rootid.push(rootid);
        m.body_weldid.push(weldid[i]);
        m.body_jntnum.push(b.joints.len());
        m.body_jntadr.push(m.jnt_type.len());
        m.body_dofnum.push(bdofs);
        m.body_dofadr.push(dofadr);
        m.body_pos.push(pos);
        m.body_quat.push(quat);
        m.body_ipos.push(ipos);
        m.body_iquat.push(iquat);
        m.body_mass.push(mass);
        m.body_inertia.push(inertia);

        for &jid in &b.joints {
            let j = &spec.joints[jid];
            let jt = j.jtype;
            let mut range = j.range;
            // free joints cannot be limited: MuJoCo sets limited="false"
            let limited = if jt == JointType::Free {
                false
            } else {
                if j.limited == Tri::Auto && !c.autolimits && range != [0.0, 0.0] {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        j.src,
                        Some("range"),
                        "joint has `range` but not `limited`; set the autolimits=\"true\" \
                         compiler option, specify `limited` explicitly (\"true\" or \"false\"), \
                         or remove the `range` attribute",
                    ));
                }
                j.limited == Tri::True || (j.limited == Tri::Auto && range[0] < range[1])
            };
            if limited {
                if jt != JointType::Ball && range[0] >= range[1] {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        j.src,
                        Some("range"),
                        format!("range[0] should be smaller than range[1], got {range:?}"),
                    ));
                }
                if jt == JointType::Ball && range[0] != 0.0 {
                    return Err(ctx.src_err(
                        ErrorKind::Invalid,
                        j.src,
                        Some("range"),
                        format!("range[0] should be 0 in a ball joint, got {range:?}"),
                    ));
                }
                if c.degree && matches!(jt, JointType::Hinge | JointType::Ball) {
                    if range[0] != 0.0 {
                        range[0] *= MJ_PI / 180.0;
                    }
                    if range[1] != 0.0 {
                        range[1] *= MJ_PI / 180.0;
                    }
                }
            }
            // free and ball joints: axis (0, 0, 1); free joints: pos 0
            let mut axis = if matches!(jt, JointType::Free | JointType::Ball) {
                [0.0, 0.0, 1.0]
            } else {
                j.axis
            };
            if normvec(&mut axis) < MJ_EPS {
                return Err(ctx.src_err(
                    ErrorKind::Invalid,
                    j.src,
                    Some("axis"),
                    format!("axis too small in joint (axis {:?})", j.axis),
                ));
            }
            let jpos = if jt == JointType::Free {
                [0.0; 3]
            } else {
                j.pos
            };
            let id = m.jnt_type.len();
            m.jnt_name.push(j.name.clone());
            m.jnt_type.push(jt);
            m.jnt_bodyid.push(i);
            m.jnt_qposadr.push(qposadr);
            m.jnt_dofadr.push(dofadr);
            m.jnt_pos.push(jpos);
            m.jnt_axis.push(axis);
            m.jnt_stiffness.push(j.stiffness);
            m.jnt_limited.push(limited);
            m.jnt_range.push(range);
            m.jnt_margin.push(j.margin);
            m.jnt_solref.push(j.solref_limit);
            m.jnt_solimp.push(j.solimp_limit);
            match jt {
                // the body's own frame, compiled (normalised, resolved)
                JointType::Free => {
                    m.qpos0.extend_from_slice(&pos);
                    m.qpos0.extend_from_slice(&quat);
                    m.qpos_spring.extend_from_slice(&pos);
                    m.qpos_spring.extend_from_slice(&quat);
                }
                JointType::Ball => {
                    m.qpos0.extend_from_slice(&[1.0, 0.0, 0.0, 0.0]);
                    m.qpos_spring.extend_from_slice(&[1.0, 0.0, 0.0, 0.0]);
                }
                JointType::Slide | JointType::Hinge => {
                    let (mut qref, mut springref) = (j.ref_, j.springref);
                    if jt == JointType::Hinge && c.degree {
                        qref *= MJ_PI / 180.0;
                        springref *= MJ_PI / 180.0;
                    }
                    m.qpos0.push(qref);
                    m.qpos_spring.push(springref);
                }
            }
            qposadr += jt.nq();
            for _ in 0..jt.nv() {
                m.dof_bodyid.push(i);
                m.dof_jntid.push(id);
                m.dof_parentid.push(last);
                m.dof_damping.push(j.damping);
                m.dof_armature.push(j.armature);
                m.dof_frictionloss.push(j.frictionloss);
                m.dof_solref.push(j.solref_friction);
                m.dof_solimp.push(j.solimp_friction);
                last = Some(dofadr);
                dofadr += 1;
            }
        }
        lastdof[i] = last;

        // geoms are numbered body by body, in the same depth-first order
        for (gid, cg) in bgeoms {
            let g = &spec.geoms[gid];
            m.geom_name.push(g.name.clone());
            m.geom_type.push(g.gtype);
            m.geom_bodyid.push(i);
            m.geom_size.push(cg.size);
            m.geom_pos.push(cg.pos);
            m.geom_quat.push(cg.quat);
            m.geom_contype.push(g.contype as u32);
            m.geom_conaffinity.push(g.conaffinity as u32);
            m.geom_condim.push(g.condim as u32);
            m.geom_priority.push(g.priority as i32);
            m.geom_friction.push(g.friction);
            m.geom_solmix.push(g.solmix);
            m.geom_solref.push(g.solref);
            m.geom_solimp.push(g.solimp);
            m.geom_margin.push(g.margin);
            m.geom_gap.push(g.gap);
            m.geom_rbound.push(rbound(g.gtype, &cg.size));
            m.geom_rgba.push(g.rgba);
        }
    }

    check_moving_masses(ctx, spec, &m)?;
    if c.settotalmass > 0.0 {
        set_total_mass(&mut m, c.settotalmass);
    }

    // ---- actuators ----
    let joint_ids: HashMap<&str, usize> = spec
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| !j.name.is_empty())
        .map(|(k, j)| (j.name.as_str(), k))
        .collect();
    for a in &spec.motors {
        let (jname, jpos) = a.joint.as_ref().ok_or_else(|| {
            ctx.src_err(
                ErrorKind::MissingReference,
                a.src,
                Some("joint"),
                "missing transmission target (only joint transmissions are supported)",
            )
        })?;
        let trnid = *joint_ids.get(jname.as_str()).ok_or_else(|| {
            ctx.err(
                ErrorKind::MissingReference,
                *jpos,
                "motor",
                Some("joint"),
                format!("unknown joint {jname:?}"),
            )
        })?;
        let r = a.ctrlrange;
        if a.ctrllimited == Tri::Auto && !c.autolimits && r != [0.0, 0.0] {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                a.src,
                Some("ctrlrange"),
                "actuator has `ctrlrange` but not `ctrllimited`; set the autolimits=\"true\" \
                 compiler option, specify `ctrllimited` explicitly (\"true\" or \"false\"), or \
                 remove the `ctrlrange` attribute",
            ));
        }
        let limited = a.ctrllimited == Tri::True || (a.ctrllimited == Tri::Auto && r[0] < r[1]);
        if limited && r[0] >= r[1] {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                a.src,
                Some("ctrlrange"),
                format!("invalid control range {r:?}"),
            ));
        }
        m.actuator_name.push(a.name.clone());
        m.actuator_trnid.push(trnid);
        m.actuator_gear.push(a.gear[0]);
        m.actuator_ctrllimited.push(limited);
        m.actuator_ctrlrange.push(r);
    }
    Ok(m)
}

/// `mj_setTotalmass` (applied by MuJoCo's compiler after the whole model is
/// built): every body's mass and principal moments times
/// `max(MINVAL, total / max(MINVAL, current total))`.
pub(crate) fn set_total_mass(m: &mut Model, total: f64) {
    let current: f64 = m.body_mass.iter().skip(1).sum();
    let scale = (total / current.max(MJ_MINVAL)).max(MJ_MINVAL);
    for i in 1..m.nbody {
        m.body_mass[i] *= scale;
        for x in &mut m.body_inertia[i] {
            *x *= scale;
        }
    }
}

/// `mjCGeom::GetRBound`: radius of the bounding sphere about the geom
/// centre (0 for planes).
pub(crate) fn rbound(t: GeomType, size: &[f64; 3]) -> f64 {
    match t {
        GeomType::Plane => 0.0,
        GeomType::Sphere => size[0],
        GeomType::Capsule => size[0] + size[1],
        GeomType::Cylinder => (size[0] * size[0] + size[1] * size[1]).sqrt(),
        GeomType::Ellipsoid => size[0].max(size[1]).max(size[2]),
        GeomType::Box => (size[0] * size[0] + size[1] * size[1] + size[2] * size[2]).sqrt(),
    }
}

/// `mjCGeom::Compile`: fromto frame, orientation, size checks, and (when
/// `infer`) mass and inertia from density or mass.
fn compile_geom(ctx: &Ctx, spec: &Spec, gid: usize, infer: bool) -> Result<Geom> {
    let c = &spec.compiler;
    let g = &spec.geoms[gid];
    let mut quat = g.quat;
    normvec(&mut quat);
    let mut pos = g.pos;
    let mut size = g.size;
    if let Some(ft) = &g.fromto {
        if !matches!(
            g.gtype,
            GeomType::Capsule | GeomType::Cylinder | GeomType::Ellipsoid | GeomType::Box
        ) {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                g.src,
                Some("fromto"),
                "fromto requires capsule, cylinder, box or ellipsoid in geom",
            ));
        }
        if pos != [0.0; 3] {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                g.src,
                Some("fromto"),
                "both pos and fromto defined in geom",
            ));
        }
        let mut vec = [ft[0] - ft[3], ft[1] - ft[4], ft[2] - ft[5]];
        size[1] = normvec(&mut vec) / 2.0;
        if size[1] < MJ_EPS {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                g.src,
                Some("fromto"),
                "fromto points too close in geom",
            ));
        }
        if matches!(g.gtype, GeomType::Ellipsoid | GeomType::Box) {
            size[2] = size[1];
            size[1] = size[0];
        }
        pos = [
            (ft[0] + ft[3]) / 2.0,
            (ft[1] + ft[4]) / 2.0,
            (ft[2] + ft[5]) / 2.0,
        ];
        quat = z2quat(&vec);
    } else if let Some(alt) = &g.alt {
        quat = orientation(ctx, g.src, alt, c.degree, &c.eulerseq)?;
    }

    if g.gtype == GeomType::Plane && size[2] <= 0.0 {
        return Err(ctx.src_err(
            ErrorKind::Invalid,
            g.src,
            Some("size"),
            format!("plane size 2 (grid spacing) must be positive (size {size:?})"),
        ));
    }
    for (k, s) in size.iter().enumerate().take(size_count(g.gtype)) {
        if *s <= 0.0 {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                g.src,
                Some("size"),
                format!(
                    "size {k} must be positive in a {} geom (size {size:?})",
                    g.gtype.as_str()
                ),
            ));
        }
    }

    let mut mass = 0.0;
    let mut inertia = [0.0; 3];
    if infer {
        match g.mass {
            Some(gm) => {
                if gm != 0.0 && geom_volume(g.gtype, &size) > MJ_EPS {
                    mass = gm;
                    inertia = geom_inertia(g.gtype, &size, gm);
                }
            }
            None => {
                if g.density != 0.0 {
                    mass = g.density * geom_volume(g.gtype, &size);
                    inertia = geom_inertia(g.gtype, &size, mass);
                }
            }
        }
    }
    Ok(Geom {
        size,
        pos,
        quat,
        mass,
        inertia,
    })
}

/// MuJoCo's "mass and inertia of moving bodies must be larger than
/// mjMINVAL": a body with joints needs its own mass and inertia, or a
/// joint-free descendant (through joint-free bodies) that has them.
fn check_moving_masses(ctx: &Ctx, spec: &Spec, m: &Model) -> Result<()> {
    let valid =
        |b: usize| m.body_mass[b] >= MJ_MINVAL && m.body_inertia[b].iter().all(|&x| x >= MJ_MINVAL);
    for (i, b) in spec.bodies.iter().enumerate().skip(1) {
        if b.joints.is_empty() || valid(i) {
            continue;
        }
        let mut stack: Vec<usize> = b
            .children
            .iter()
            .copied()
            .filter(|&k| spec.bodies[k].joints.is_empty())
            .collect();
        let mut ok = false;
        while let Some(k) = stack.pop() {
            if valid(k) {
                ok = true;
                break;
            }
            stack.extend(
                spec.bodies[k]
                    .children
                    .iter()
                    .copied()
                    .filter(|&c| spec.bodies[c].joints.is_empty()),
            );
        }
        if !ok {
            return Err(ctx.src_err(
                ErrorKind::Invalid,
                b.src,
                None,
                format!(
                    "mass and inertia of moving bodies must be larger than 1e-15 (body {:?} has \
                     mass {} and inertia {:?})",
                    b.name, m.body_mass[i], m.body_inertia[i]
                ),
            ));
        }
    }
    Ok(())
}
