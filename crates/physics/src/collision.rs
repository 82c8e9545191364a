//! Collision detection (MuJoCo's `engine_collision_driver.c` and
//! `engine_collision_primitive.c`) on SIMD lanes.
//!
//! # Lanes
//! The model's candidate geom pairs are fixed when [`crate::Consts`] is
//! built: MuJoCo's filters that do not depend on the state (contype /
//! conaffinity, same weld body, both bodies without dofs, parent and child
//! unless `filterparent` is disabled). Each pair owns a fixed number of
//! contact slots, the most its primitive can return (`mj_maxContact`).
//! Every lane runs the bounding-sphere test and the primitive for every
//! pair; a slot's `present` mask says in which lanes the contact exists
//! (MuJoCo's `d->contact` of that world, within `margin + gap`). Read in
//! slot order, a world's present contacts are its contacts; nothing
//! depends on the other lanes.

use crate::consts::{Consts, MINVAL};
use crate::data::Block;
use crate::model::{disable, GeomType, Model};
use crate::real::{Mask, Real};
use crate::spatial::{add3, cross3, normalize3, scl3, sub3};

/// One geom in step-ready form (its frame in its body's).
#[derive(Clone, Debug)]
pub struct GeomC<R: Real> {
    /// geom_bodyid
    pub body: usize,
    /// geom_pos
    pub pos: [R; 3],
    /// `geom_pos == 0` exactly
    pub pos_zero: bool,
    /// geom_quat
    pub quat: [R; 4],
    /// `geom_quat == (1, 0, 0, 0)` exactly
    pub quat_identity: bool,
    /// `geom_pos == body_ipos` exactly (a body not the world's): the
    /// geom's position is the body's `xipos`, same bits
    pub pos_inertial: bool,
    /// `geom_quat == body_iquat` exactly (a body not the world's): the
    /// geom's orientation is the body's `ximat`, same bits
    pub quat_inertial: bool,
}

/// The primitive collision function of a candidate pair (`mjCOLLISIONFUNC`
/// entries horde implements), geoms ordered by type as MuJoCo orders them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairKind {
    /// mjc_PlaneSphere: 1 contact
    PlaneSphere,
    /// mjc_PlaneCapsule: 2 contacts (the two cap centres)
    PlaneCapsule,
    /// mjc_SphereSphere: 1 contact
    SphereSphere,
    /// mjc_SphereCapsule: 1 contact
    SphereCapsule,
    /// mjc_CapsuleCapsule: 1 contact, 2 for parallel axes
    CapsuleCapsule,
}

impl PairKind {
    /// The primitive for geom types `t1 <= t2` (MuJoCo's order), if horde
    /// has it.
    pub fn of(t1: GeomType, t2: GeomType) -> Option<PairKind> {
        use GeomType::*;
        Some(match (t1, t2) {
            (Plane, Sphere) => PairKind::PlaneSphere,
            (Plane, Capsule) => PairKind::PlaneCapsule,
            (Sphere, Sphere) => PairKind::SphereSphere,
            (Sphere, Capsule) => PairKind::SphereCapsule,
            (Capsule, Capsule) => PairKind::CapsuleCapsule,
            _ => return None,
        })
    }

    /// mj_maxContact: the number of contact slots of the pair.
    pub fn max_contacts(self) -> usize {
        match self {
            PairKind::PlaneCapsule | PairKind::CapsuleCapsule => 2,
            _ => 1,
        }
    }
}

/// MuJoCo's `mjtGeom` order (plane, hfield, sphere, capsule, ellipsoid,
/// cylinder, box), by which a pair's geoms are swapped.
pub fn type_order(t: GeomType) -> u32 {
    match t {
        GeomType::Plane => 0,
        GeomType::Sphere => 2,
        GeomType::Capsule => 3,
        GeomType::Ellipsoid => 4,
        GeomType::Cylinder => 5,
        GeomType::Box => 6,
    }
}

/// The geom pairs MuJoCo's state-independent filters let touch, in id
/// order `(g1 < g2)` before the type swap: contype/conaffinity, different
/// weld bodies, not both without dofs, not parent and child (unless
/// `filterparent` is disabled). Empty with contacts or constraints
/// disabled.
pub fn candidate_pairs(m: &Model) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    if m.opt.disabled(disable::CONTACT) || m.opt.disabled(disable::CONSTRAINT) {
        return out;
    }
    let filterparent = !m.opt.disabled(disable::FILTERPARENT);
    // geoms with neither bit set never collide (keeps big contact-free
    // models linear)
    let active: Vec<usize> = (0..m.ngeom)
        .filter(|&g| m.geom_contype[g] != 0 || m.geom_conaffinity[g] != 0)
        .collect();
    for (i, &g1) in active.iter().enumerate() {
        for &g2 in &active[i + 1..] {
            let (c1, a1) = (m.geom_contype[g1], m.geom_conaffinity[g1]);
            let (c2, a2) = (m.geom_contype[g2], m.geom_conaffinity[g2]);
            if c1 & a2 == 0 && c2 & a1 == 0 {
                continue;
            }
            let (b1, b2) = (m.geom_bodyid[g1], m.geom_bodyid[g2]);
            let (w1, w2) = (m.body_weldid[b1], m.body_weldid[b2]);
            if w1 == w2 {
                continue;
            }
            if m.body_dofnum[w1] == 0 && m.body_dofnum[w2] == 0 {
                continue;
            }
            let (p1, p2) = (
                m.body_weldid[m.body_parentid[w1]],
                m.body_weldid[m.body_parentid[w2]],
            );
            if filterparent && w1 != 0 && w2 != 0 && (w1 == p2 || w2 == p1) {
                continue;
            }
            out.push((g1, g2));
        }
    }
    out
}

/// The dofs that move body `b` (its nearest ancestor-or-self with dofs,
/// then up `dof_parentid`), ascending.
pub fn body_chain(m: &Model, b: usize) -> Vec<usize> {
    let mut p = b;
    while p > 0 && m.body_dofnum[p] == 0 {
        p = m.body_parentid[p];
    }
    let mut chain = Vec::new();
    if p == 0 {
        return chain;
    }
    let mut d = Some(m.body_dofadr[p] + m.body_dofnum[p] - 1);
    while let Some(i) = d {
        chain.push(i);
        d = m.dof_parentid[i];
    }
    chain.reverse();
    chain
}

/// Why horde cannot collide geoms `g1`, `g2` (a candidate pair), if it
/// cannot: a pair of geom types without a primitive here, or two bodies
/// of which neither moves with the other's dofs (different trees or
/// branches: their contact rows would couple dofs outside qM's sparsity,
/// which the solver's Hessian does not hold yet).
pub fn unsupported_pair(m: &Model, g1: usize, g2: usize) -> Option<String> {
    let (t1, t2) = (m.geom_type[g1], m.geom_type[g2]);
    let (a, b) = if type_order(t1) > type_order(t2) {
        (t2, t1)
    } else {
        (t1, t2)
    };
    if PairKind::of(a, b).is_none() {
        return Some(format!(
            "{}-{} collisions are not simulated yet",
            a.as_str(),
            b.as_str()
        ));
    }
    let c1 = body_chain(m, m.geom_bodyid[g1]);
    let c2 = body_chain(m, m.geom_bodyid[g2]);
    let nested = c1.len() <= c2.len() && c2[..c1.len()] == c1[..]
        || c2.len() <= c1.len() && c1[..c2.len()] == c2[..];
    if !nested {
        return Some(
            "contacts between bodies of different kinematic trees or branches are not simulated yet"
                .into(),
        );
    }
    None
}

/// One candidate pair in step-ready form.
#[derive(Clone, Debug)]
pub struct PairC<R: Real> {
    /// the first geom (the lower type, MuJoCo's `contact.geom[0]`)
    pub g1: usize,
    /// the second geom
    pub g2: usize,
    /// the primitive
    pub kind: PairKind,
    /// geom_size of `g1`
    pub size1: [R; 3],
    /// geom_size of `g2`
    pub size2: [R; 3],
    /// `margin + gap` (the primitive's detection distance)
    pub margin_gap: R,
    /// bounding-sphere test distance `rbound1 + rbound2 + margin + gap`
    /// (pairs without a plane)
    pub bound: R,
    /// first contact slot
    pub contact0: usize,
}

/// One contact slot in step-ready form: MuJoCo's per-contact constants
/// (mj_contactParam's mixing, done once per pair) and where its rows are.
#[derive(Clone, Debug)]
pub struct ContactC<R: Real> {
    /// the pair ([`Consts::pairs`])
    pub pair: usize,
    /// contact.geom
    pub geom: [usize; 2],
    /// contact.dim (condim after mixing)
    pub dim: usize,
    /// contact.friction (5, after mixing, at least mjMINMU)
    pub friction: [f64; 5],
    /// contact.solref (mixed, as stored in mjContact)
    pub solref: [f64; 2],
    /// contact.solimp (mixed)
    pub solimp: [f64; 5],
    /// contact.includemargin: `margin` (the sum of both geoms' margins); a
    /// contact has rows where `dist < includemargin`
    pub includemargin: R,
    /// the dofs of the Jacobian (the body whose chain holds the other's)
    pub chain: Vec<usize>,
    /// +1 if `chain` moves geom 2's body, -1 if geom 1's (the Jacobian is
    /// `J(body 2) - J(body 1)`)
    pub sign: R,
    /// the body whose root's `subtree_com` the Jacobian's offset uses
    pub body: usize,
    /// first row in `Consts::rows`
    pub row0: usize,
    /// number of rows (1 for condim 1, `2 (dim - 1)` pyramidal)
    pub nrow: usize,
    /// diagApprox's translational part: the bodies' `body_invweight0`
    pub tran: f64,
    /// diagApprox's rotational part
    pub rot: f64,
    /// `max(mjMINVAL, impratio)`
    pub impratio: R,
    /// friction[0]
    pub mu0: R,
}

/// The per-lane contacts of one block (one entry per slot), MuJoCo's
/// `mjContact` fields.
#[derive(Clone, Debug)]
pub struct Contacts<R: Real> {
    /// per slot, the lanes in which the contact exists (within `margin +
    /// gap`: MuJoCo's `ncon` counts it)
    pub present: Vec<R::Mask>,
    /// contact.dist: signed distance (negative: penetration)
    pub dist: Vec<R>,
    /// contact.pos: the contact point, world frame
    pub pos: Vec<[R; 3]>,
    /// contact.frame: normal (from geom 1 to geom 2) then two tangents
    pub frame: Vec<[R; 9]>,
}

impl<R: Real> Contacts<R> {
    /// Zeroed slots for the model.
    pub fn new(c: &Consts<R>) -> Self {
        let n = c.contacts.len();
        let z = R::default();
        Contacts {
            present: vec![R::Mask::NONE; n],
            dist: vec![z; n],
            pos: vec![[z; 3]; n],
            frame: vec![[z; 9]; n],
        }
    }
}

/// What a primitive returns for one contact: the lanes where it exists,
/// dist, pos, normal and the frame's second axis hint (`tangent`, zero for
/// none).
#[derive(Clone, Copy)]
struct Pre<R: Real> {
    on: R::Mask,
    dist: R,
    pos: [R; 3],
    normal: [R; 3],
    tangent: [R; 3],
}

#[inline(always)]
fn dot3<R: Real>(a: [R; 3], b: [R; 3]) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn zaxis<R: Real>(m: &[R; 9]) -> [R; 3] {
    [m[2], m[5], m[8]]
}

#[inline(always)]
fn blend3<R: Real>(m: R::Mask, a: [R; 3], b: [R; 3]) -> [R; 3] {
    [
        R::blend(m, a[0], b[0]),
        R::blend(m, a[1], b[1]),
        R::blend(m, a[2], b[2]),
    ]
}

#[inline(always)]
fn clip<R: Real>(x: R, lo: R, hi: R) -> R {
    // mju_clip: x < lo ? lo : (x > hi ? hi : x)
    R::blend(x.lt_mask(lo), lo, R::blend(x.gt_mask(hi), hi, x))
}

/// mjraw_PlaneSphere: a sphere of radius `r` at `p2` against the plane
/// `(p1, m1)`. [`collision`] calls its two halves, so that it can stop
/// after the first where no lane is within reach.
#[cfg(test)]
fn plane_sphere<R: Real>(margin: R, p1: [R; 3], m1: &[R; 9], p2: [R; 3], r: R) -> Pre<R> {
    let (cdist, on) = plane_sphere_test(margin, p1, m1, p2, r);
    plane_sphere_finish(m1, p2, r, cdist, on)
}

/// [`plane_sphere`]'s first half: the centre's distance to the plane and
/// the lanes in which the sphere is within the margin.
#[inline(always)]
fn plane_sphere_test<R: Real>(
    margin: R,
    p1: [R; 3],
    m1: &[R; 9],
    p2: [R; 3],
    r: R,
) -> (R, R::Mask) {
    let cdist = dot3(sub3(p2, p1), zaxis(m1));
    (cdist, !cdist.gt_mask(margin + r))
}

/// [`plane_sphere`]'s second half, from [`plane_sphere_test`]'s result.
#[inline(always)]
fn plane_sphere_finish<R: Real>(m1: &[R; 9], p2: [R; 3], r: R, cdist: R, on: R::Mask) -> Pre<R> {
    let normal = zaxis(m1);
    let dist = cdist - r;
    let half = R::splat(0.5);
    let pos = add3(p2, scl3(normal, -dist * half - r));
    Pre {
        on,
        dist,
        pos,
        normal,
        tangent: [R::default(); 3],
    }
}

/// mjraw_SphereSphere: spheres `(p1, r1)` and `(p2, r2)`; coincident
/// centres take the cross product of the geoms' z axes as the normal.
#[inline(always)]
fn sphere_sphere<R: Real>(
    margin: R,
    p1: [R; 3],
    m1: &[R; 9],
    r1: R,
    p2: [R; 3],
    m2: &[R; 9],
    r2: R,
) -> Pre<R> {
    let dif = sub3(p1, p2);
    let cdist_sqr = dot3(dif, dif);
    let min_dist = margin + r1 + r2;
    let on = !cdist_sqr.gt_mask(min_dist * min_dist);
    let dist = cdist_sqr.sqrt() - r1 - r2;
    let (n, len) = normalize3(sub3(p2, p1));
    let tiny = len.lt_mask(R::splat(MINVAL));
    let normal = if tiny.any() {
        let (nc, _) = normalize3(cross3(zaxis(m1), zaxis(m2)));
        blend3(tiny, nc, n)
    } else {
        n
    };
    let half = R::splat(0.5);
    let pos = add3(scl3(normal, r1 + dist * half), p1);
    Pre {
        on,
        dist,
        pos,
        normal,
        tangent: [R::default(); 3],
    }
}

/// mjraw_SphereCapsule: sphere `(p1, r1)` against the capsule `(p2, m2,
/// radius r2, half-length h2)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sphere_capsule<R: Real>(
    margin: R,
    p1: [R; 3],
    m1: &[R; 9],
    r1: R,
    p2: [R; 3],
    m2: &[R; 9],
    r2: R,
    h2: R,
) -> Pre<R> {
    let axis = zaxis(m2);
    let x = clip(dot3(axis, sub3(p1, p2)), -h2, h2);
    let near = add3(scl3(axis, x), p2);
    sphere_sphere(margin, p1, m1, r1, near, m2, r2)
}

/// mjraw_CapsuleCapsule: the nearest points of the two segments (general
/// axes: one contact), or for parallel axes the end-point tests in
/// MuJoCo's order, the first two found kept.
#[inline(always)]
fn capsule_capsule<R: Real>(
    margin: R,
    p1: [R; 3],
    m1: &[R; 9],
    s1: &[R; 3],
    p2: [R; 3],
    m2: &[R; 9],
    s2: &[R; 3],
) -> [Pre<R>; 2] {
    let one = R::splat(1.0);
    let axis1 = scl3(zaxis(m1), s1[1]);
    let axis2 = scl3(zaxis(m2), s2[1]);
    let dif = sub3(p1, p2);
    let ma = dot3(axis1, axis1);
    let mb = -dot3(axis1, axis2);
    let mc = dot3(axis2, axis2);
    let u = -dot3(axis1, dif);
    let v = dot3(axis2, dif);
    let det = ma * mc - mb * mb;
    let general = det.abs().ge_mask(R::splat(MINVAL));
    // general configuration
    let det_s = R::blend(general, det, one);
    let mut x1 = (mc * u - mb * v) / det_s;
    let mut x2 = (ma * v - mb * u) / det_s;
    let hi1 = x1.gt_mask(one);
    let lo1 = !hi1 & x1.lt_mask(-one);
    x2 = R::blend(hi1, (v - mb) / mc, R::blend(lo1, (v + mb) / mc, x2));
    x1 = R::blend(hi1, one, R::blend(lo1, -one, x1));
    let hi2 = x2.gt_mask(one);
    let lo2 = !hi2 & x2.lt_mask(-one);
    x1 = R::blend(
        hi2,
        clip((u - mb) / ma, -one, one),
        R::blend(lo2, clip((u + mb) / ma, -one, one), x1),
    );
    x2 = R::blend(hi2, one, R::blend(lo2, -one, x2));
    let v1 = add3(scl3(axis1, x1), p1);
    let v2 = add3(scl3(axis2, x2), p2);
    let g = sphere_sphere(margin, v1, m1, s1[0], v2, m2, s2[0]);
    let mut out = [g, g];
    out[0].on = g.on & general;
    out[1].on = R::Mask::NONE;
    let par = !general;
    if par.any() {
        // parallel axes: up to four end-point tests, the first two found
        let c1 = {
            let a = add3(p1, axis1);
            let x2 = clip((v - mb) / mc, -one, one);
            sphere_sphere(margin, a, m1, s1[0], add3(scl3(axis2, x2), p2), m2, s2[0])
        };
        let c2 = {
            let a = sub3(p1, axis1);
            let x2 = clip((v + mb) / mc, -one, one);
            sphere_sphere(margin, a, m1, s1[0], add3(scl3(axis2, x2), p2), m2, s2[0])
        };
        let c3 = {
            let b = add3(p2, axis2);
            let x1 = clip((u - mb) / ma, -one, one);
            sphere_sphere(margin, add3(scl3(axis1, x1), p1), m1, s1[0], b, m2, s2[0])
        };
        let c4 = {
            let b = sub3(p2, axis2);
            let x1 = clip((u + mb) / ma, -one, one);
            sphere_sphere(margin, add3(scl3(axis1, x1), p1), m1, s1[0], b, m2, s2[0])
        };
        // compaction: slot 0 takes the first present candidate, slot 1 the
        // second (MuJoCo returns once two are found)
        let mut filled0 = !par;
        let mut filled1 = !par;
        for cd in [c1, c2, c3, c4] {
            let to0 = cd.on & !filled0;
            let to1 = cd.on & filled0 & !filled1;
            put(&mut out[0], to0, &cd);
            put(&mut out[1], to1, &cd);
            filled1 |= to1;
            filled0 |= to0;
        }
    }
    out
}

#[inline(always)]
fn put<R: Real>(dst: &mut Pre<R>, m: R::Mask, src: &Pre<R>) {
    if m.none() {
        return;
    }
    dst.on |= m;
    dst.dist = R::blend(m, src.dist, dst.dist);
    dst.pos = blend3(m, src.pos, dst.pos);
    dst.normal = blend3(m, src.normal, dst.normal);
    dst.tangent = blend3(m, src.tangent, dst.tangent);
}

/// mju_makeFrame: the normal normalised, the second axis from the
/// tangent hint (or `(0, 1, 0)`, or `(0, 0, 1)` when the normal is near
/// the y axis), made orthogonal and normalised, the third their cross
/// product.
#[inline(always)]
pub fn make_frame<R: Real>(normal: [R; 3], tangent: [R; 3]) -> [R; 9] {
    let z = R::default();
    let one = R::splat(1.0);
    let half = R::splat(0.5);
    let (x, _) = normalize3(normal);
    let undefined = dot3(tangent, tangent).lt_mask(R::splat(0.25));
    let near_y = !(x[1].lt_mask(half) & x[1].gt_mask(-half));
    let def = [z, R::blend(near_y, z, one), R::blend(near_y, one, z)];
    let t = blend3(undefined, def, tangent);
    let y = sub3(t, scl3(x, dot3(x, t)));
    let (y, _) = normalize3(y);
    let zz = cross3(x, y);
    [x[0], x[1], x[2], y[0], y[1], y[2], zz[0], zz[1], zz[2]]
}

/// (geom_xpos, geom_xmat) => (contact present, dist, pos, frame)
///
/// mj_collision on lanes: for every candidate pair the bounding-sphere
/// test (pairs without a plane) and the primitive, each filling its
/// pair's slots; then each present contact's frame (mju_makeFrame). A slot
/// absent in every lane of the block keeps its old `dist`, `pos` and
/// `frame`: nothing reads them where `present` is off. So a pair out of
/// reach in every lane (beyond its bounding spheres, or a sphere or both
/// capsule ends beyond a plane's margin) only clears its slots' `present`.
#[inline(always)]
pub fn collision<R: Real>(c: &Consts<R>, b: &mut Block<R>) {
    for p in &c.pairs {
        let (g1, g2) = (p.g1, p.g2);
        let (p1, p2) = (b.geom_xpos[g1], b.geom_xpos[g2]);
        let (m1, m2) = (b.geom_xmat[g1], b.geom_xmat[g2]);
        let mg = p.margin_gap;
        let mut pre: [Option<Pre<R>>; 2] = [None, None];
        // a pair within reach in no lane of the block fills no slot (its
        // slots' other values are read in no lane, see below)
        let skip = |b: &mut Block<R>| {
            for k in 0..p.kind.max_contacts() {
                b.contact.present[p.contact0 + k] = R::Mask::NONE;
            }
        };
        // bounding spheres (mj_filterSphere; planes are infinite)
        let plane = p.kind == PairKind::PlaneSphere || p.kind == PairKind::PlaneCapsule;
        let far = if plane {
            R::Mask::NONE
        } else {
            let d = sub3(p1, p2);
            dot3(d, d).gt_mask(p.bound * p.bound)
        };
        if (!far).none() {
            skip(b);
            continue;
        }
        match p.kind {
            PairKind::PlaneSphere => {
                let r = p.size2[0];
                let (cdist, on) = plane_sphere_test(mg, p1, &m1, p2, r);
                if on.none() {
                    skip(b);
                    continue;
                }
                pre[0] = Some(plane_sphere_finish(&m1, p2, r, cdist, on));
            }
            PairKind::PlaneCapsule => {
                let axis = zaxis(&m2);
                let seg = scl3(axis, p.size2[1]);
                let r = p.size2[0];
                let (ea, eb) = (add3(p2, seg), sub3(p2, seg));
                let (ca, on_a) = plane_sphere_test(mg, p1, &m1, ea, r);
                let (cb, on_b) = plane_sphere_test(mg, p1, &m1, eb, r);
                if (on_a | on_b).none() {
                    skip(b);
                    continue;
                }
                let mut a = plane_sphere_finish(&m1, ea, r, ca, on_a);
                let mut bb = plane_sphere_finish(&m1, eb, r, cb, on_b);
                a.tangent = axis;
                bb.tangent = axis;
                pre = [Some(a), Some(bb)];
            }
            PairKind::SphereSphere => {
                pre[0] = Some(sphere_sphere(mg, p1, &m1, p.size1[0], p2, &m2, p.size2[0]));
            }
            PairKind::SphereCapsule => {
                pre[0] = Some(sphere_capsule(
                    mg, p1, &m1, p.size1[0], p2, &m2, p.size2[0], p.size2[1],
                ));
            }
            PairKind::CapsuleCapsule => {
                let [a, bb] = capsule_capsule(mg, p1, &m1, &p.size1, p2, &m2, &p.size2);
                pre = [Some(a), Some(bb)];
            }
        }
        for (k, pr) in pre.iter().enumerate() {
            let Some(pr) = pr else { continue };
            let s = p.contact0 + k;
            let cn = &mut b.contact;
            let on = pr.on & !far;
            cn.present[s] = on;
            // an absent contact's values are read in no lane (every reader
            // masks by `present`): where it is absent in every lane they
            // keep what they held, and the frame is not built
            if on.none() {
                continue;
            }
            cn.dist[s] = pr.dist;
            cn.pos[s] = pr.pos;
            cn.frame[s] = make_frame(pr.normal, pr.tangent);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::F64x8;

    fn ident() -> [f64; 9] {
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    }

    #[test]
    fn frame_is_orthonormal_and_follows_mujocos_defaults() {
        // normal along z: second axis (0, 1, 0), third (-1, 0, 0)... = x cross y
        let f = make_frame([0.0, 0.0, 1.0], [0.0; 3]);
        assert_eq!(f, [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0]);
        // normal near y: second axis from (0, 0, 1)
        let f = make_frame([0.0, 1.0, 0.0], [0.0; 3]);
        assert_eq!(&f[3..6], &[0.0, 0.0, 1.0]);
        // a tangent hint is made orthogonal
        let f = make_frame([0.0, 0.0, 2.0], [1.0, 0.0, 1.0]);
        assert_eq!(f, [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn primitives_give_mujocos_distances_and_points() {
        let m = ident();
        // sphere of radius 0.1 at height 0.05 above a plane: dist -0.05,
        // the point halfway into the overlap
        let c = plane_sphere(0.0, [0.0; 3], &m, [1.0, 2.0, 0.05], 0.1);
        assert!(c.on);
        assert!((c.dist + 0.05).abs() < 1e-15);
        assert!((c.pos[2] + 0.025).abs() < 1e-15);
        // beyond the margin: absent; within it: present with dist > 0
        assert!(!plane_sphere(0.01, [0.0; 3], &m, [0.0, 0.0, 0.12], 0.1).on);
        let c = plane_sphere(0.03, [0.0; 3], &m, [0.0, 0.0, 0.12], 0.1);
        assert!(c.on && (c.dist - 0.02).abs() < 1e-15);
        // two spheres: normal from the first to the second
        let c = sphere_sphere(0.0, [0.0; 3], &m, 0.5, [0.9, 0.0, 0.0], &m, 0.5);
        assert!(c.on && (c.dist + 0.1).abs() < 1e-15);
        assert_eq!(c.normal, [1.0, 0.0, 0.0]);
        assert!((c.pos[0] - 0.45).abs() < 1e-15);
        // crossing capsules (x axis and y axis, one above the other)
        let mx = [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0]; // z -> x
        let my = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0]; // z -> y
        let s = [0.1, 1.0, 0.0];
        let [a, b]: [Pre<f64>; 2] =
            capsule_capsule(0.0, [0.3, 0.2, 0.0], &mx, &s, [0.0, 0.0, 0.15], &my, &s);
        assert!(a.on && !b.on);
        assert!((a.dist + 0.05).abs() < 1e-15, "{}", a.dist);
        // the point halfway into the overlap above (0, 0.2, 0)
        assert!(a.pos[0].abs() < 1e-15 && (a.pos[1] - 0.2).abs() < 1e-15);
        assert!((a.pos[2] - 0.075).abs() < 1e-15, "{:?}", a.pos);
        // parallel capsules side by side overlapping by half: two contacts
        // at the ends of the overlap
        let [a, b]: [Pre<f64>; 2] =
            capsule_capsule(0.0, [0.0; 3], &mx, &s, [1.0, 0.15, 0.0], &mx, &s);
        assert!(a.on && b.on);
        assert!((a.pos[0] - 1.0).abs() < 1e-15 && (b.pos[0]).abs() < 1e-15);
        assert!((a.dist + 0.05).abs() < 1e-15 && (b.dist + 0.05).abs() < 1e-15);
    }

    #[test]
    fn primitives_on_lanes_match_each_lane_alone() {
        let m = ident();
        let hs: [f64; 8] = [0.05, 0.2, -0.3, 0.1, 0.099, 0.5, f64::NAN, 0.0];
        let mut pz = [F64x8::default(); 3];
        pz[2] = F64x8::from_f64_lanes(|l| hs[l]);
        let z3 = [F64x8::default(); 3];
        let mm = m.map(F64x8::splat);
        let c = plane_sphere(F64x8::splat(0.01), z3, &mm, pz, F64x8::splat(0.1));
        for (l, &h) in hs.iter().enumerate() {
            let s = plane_sphere(0.01, [0.0; 3], &m, [0.0, 0.0, h], 0.1);
            assert_eq!((c.on.bits() >> l) & 1 != 0, s.on, "lane {l}");
            assert_eq!(c.dist.lane(l).to_bits(), s.dist.to_bits(), "lane {l}");
        }
    }
}
