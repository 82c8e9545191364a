//! XML -> spec: walks the roxmltree document (iteratively: no recursion, so
//! nesting depth is bounded only by memory), checks every element and
//! attribute against the supported subset of MJCF, resolves `<default>`
//! classes, `class=` and `childclass=` the way MuJoCo's reader does, and
//! produces a [`Spec`] whose values are still as written (angles in the
//! compiler's unit, quaternions not yet normalised).

use crate::error::{line_col, ErrorKind, MjcfError};
use crate::math::Alt;
use crate::Ignored;
use horde_physics::{Cone, GeomType, Integrator, JointType, Opt, SOLIMP, SOLREF};
use roxmltree::{Attribute, Node};
use std::collections::HashMap;

/// Where a spec item came from, for error messages at compile time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Src {
    /// Byte offset of the element in the XML text.
    pub offset: usize,
    /// The element's tag.
    pub tag: &'static str,
}

/// File name and text, to turn byte offsets into `file:line` messages.
pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Ctx<'_> {
    /// An error at byte `offset`.
    pub(crate) fn err(
        &self,
        kind: ErrorKind,
        offset: usize,
        element: &str,
        attribute: Option<&str>,
        message: impl Into<String>,
    ) -> MjcfError {
        let (line, _) = line_col(self.text, offset);
        MjcfError::Model {
            kind,
            file: self.file.to_string(),
            line,
            element: element.to_string(),
            attribute: attribute.map(str::to_string),
            message: message.into(),
        }
    }

    /// An error about an attribute of `node` (line of the attribute).
    fn attr_err(
        &self,
        kind: ErrorKind,
        node: Node,
        attr: &Attribute,
        message: impl Into<String>,
    ) -> MjcfError {
        self.err(
            kind,
            attr.range().start,
            node.tag_name().name(),
            Some(attr.name()),
            message,
        )
    }

    /// An error about `node` itself.
    fn node_err(&self, kind: ErrorKind, node: Node, message: impl Into<String>) -> MjcfError {
        self.err(
            kind,
            node.range().start,
            node.tag_name().name(),
            None,
            message,
        )
    }

    /// An error at a spec item.
    pub(crate) fn src_err(
        &self,
        kind: ErrorKind,
        src: Src,
        attribute: Option<&str>,
        message: impl Into<String>,
    ) -> MjcfError {
        self.err(kind, src.offset, src.tag, attribute, message)
    }
}

type Result<T> = std::result::Result<T, MjcfError>;

// ------------------------------------------------------------------ spec --

/// MJCF's `false|true|auto` keyword.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Tri {
    False,
    True,
    Auto,
}

/// `<compiler>` settings.
#[derive(Clone, Debug)]
pub(crate) struct CompilerSpec {
    /// `angle="degree"` (MJCF's default) rather than radian.
    pub degree: bool,
    pub autolimits: bool,
    pub inertiafromgeom: Tri,
    pub eulerseq: [u8; 3],
    /// `settotalmass`: applied when positive (MuJoCo's default -1).
    pub settotalmass: f64,
    pub boundmass: f64,
    pub boundinertia: f64,
    pub balanceinertia: bool,
}

impl Default for CompilerSpec {
    fn default() -> Self {
        CompilerSpec {
            degree: true,
            autolimits: true,
            inertiafromgeom: Tri::Auto,
            eulerseq: *b"xyz",
            settotalmass: -1.0,
            boundmass: 0.0,
            boundinertia: 0.0,
            balanceinertia: false,
        }
    }
}

/// A joint, after defaults (MuJoCo's `mjsJoint` subset).
#[derive(Clone, Debug)]
pub(crate) struct JointSpec {
    pub name: String,
    pub jtype: JointType,
    pub pos: [f64; 3],
    pub axis: [f64; 3],
    pub damping: f64,
    pub armature: f64,
    pub stiffness: f64,
    pub springref: f64,
    pub ref_: f64,
    pub range: [f64; 2],
    pub limited: Tri,
    pub margin: f64,
    pub frictionloss: f64,
    pub solref_limit: [f64; 2],
    pub solimp_limit: [f64; 5],
    pub solref_friction: [f64; 2],
    pub solimp_friction: [f64; 5],
    pub src: Src,
}

impl Default for JointSpec {
    fn default() -> Self {
        JointSpec {
            name: String::new(),
            jtype: JointType::Hinge,
            pos: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            damping: 0.0,
            armature: 0.0,
            stiffness: 0.0,
            springref: 0.0,
            ref_: 0.0,
            range: [0.0; 2],
            limited: Tri::Auto,
            margin: 0.0,
            frictionloss: 0.0,
            solref_limit: SOLREF,
            solimp_limit: SOLIMP,
            solref_friction: SOLREF,
            solimp_friction: SOLIMP,
            src: Src {
                offset: 0,
                tag: "joint",
            },
        }
    }
}

/// A geom, after defaults (MuJoCo's `mjsGeom` subset).
#[derive(Clone, Debug)]
pub(crate) struct GeomSpec {
    pub name: String,
    pub gtype: GeomType,
    pub contype: i64,
    pub conaffinity: i64,
    pub condim: i64,
    pub priority: i64,
    pub friction: [f64; 3],
    pub solmix: f64,
    pub solref: [f64; 2],
    pub solimp: [f64; 5],
    pub margin: f64,
    pub gap: f64,
    /// `material`, with the attribute's offset (checked against the assets).
    pub material: Option<(String, usize)>,
    /// `rgba`: colour for rendering (MuJoCo's default `0.5 0.5 0.5 1`).
    pub rgba: [f64; 4],
    pub group: i64,
    pub size: [f64; 3],
    /// `None` = MuJoCo's undefined (NaN) mass: use the density.
    pub mass: Option<f64>,
    pub density: f64,
    pub fromto: Option<[f64; 6]>,
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    pub alt: Option<Alt>,
    pub body: usize,
    pub src: Src,
}

impl Default for GeomSpec {
    fn default() -> Self {
        GeomSpec {
            name: String::new(),
            gtype: GeomType::Sphere,
            contype: 1,
            conaffinity: 1,
            condim: 3,
            priority: 0,
            friction: [1.0, 0.005, 0.0001],
            solmix: 1.0,
            solref: SOLREF,
            solimp: SOLIMP,
            margin: 0.0,
            gap: 0.0,
            material: None,
            rgba: [0.5, 0.5, 0.5, 1.0],
            group: 0,
            size: [0.0; 3],
            mass: None,
            density: 1000.0,
            fromto: None,
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            alt: None,
            body: 0,
            src: Src {
                offset: 0,
                tag: "geom",
            },
        }
    }
}

/// A `<motor>` actuator, after defaults.
#[derive(Clone, Debug)]
pub(crate) struct MotorSpec {
    pub name: String,
    /// The joint it drives, with the position of the `joint` attribute.
    pub joint: Option<(String, usize)>,
    pub gear: [f64; 6],
    pub ctrlrange: [f64; 2],
    pub ctrllimited: Tri,
    pub src: Src,
}

impl Default for MotorSpec {
    fn default() -> Self {
        MotorSpec {
            name: String::new(),
            joint: None,
            gear: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ctrlrange: [0.0; 2],
            ctrllimited: Tri::Auto,
            src: Src {
                offset: 0,
                tag: "motor",
            },
        }
    }
}

/// `<inertial>`.
#[derive(Clone, Debug)]
pub(crate) struct InertialSpec {
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    pub alt: Option<Alt>,
    pub mass: f64,
    pub diaginertia: [f64; 3],
    pub fullinertia: Option<[f64; 6]>,
    pub src: Src,
}

/// A body (index 0 is the world).
#[derive(Clone, Debug)]
pub(crate) struct BodySpec {
    pub name: String,
    pub parent: usize,
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    pub alt: Option<Alt>,
    pub inertial: Option<InertialSpec>,
    pub joints: Vec<usize>,
    pub geoms: Vec<usize>,
    pub children: Vec<usize>,
    pub src: Src,
}

/// The whole model as written, bodies/joints/geoms in MuJoCo's depth-first
/// order.
#[derive(Clone, Debug)]
pub(crate) struct Spec {
    pub model: String,
    pub compiler: CompilerSpec,
    pub option: Opt,
    pub bodies: Vec<BodySpec>,
    pub joints: Vec<JointSpec>,
    pub geoms: Vec<GeomSpec>,
    pub motors: Vec<MotorSpec>,
    /// Names of the `<asset><material>`s (geoms' `material` must name one).
    pub materials: Vec<String>,
    /// Elements accepted without effect on the compiled model.
    pub ignored: Vec<Ignored>,
}

/// One `<default>` class: the defaults of every element kind it can set.
#[derive(Clone)]
struct DefaultClass {
    joint: JointSpec,
    geom: GeomSpec,
    motor: MotorSpec,
}

// ------------------------------------------------------- value parsing --

fn tag(node: Node) -> &'static str {
    // The tags we keep in `Src` are a closed set; map to static strings.
    match node.tag_name().name() {
        "body" => "body",
        "joint" => "joint",
        "geom" => "geom",
        "motor" => "motor",
        "freejoint" => "freejoint",
        "inertial" => "inertial",
        "worldbody" => "worldbody",
        _ => "element",
    }
}

fn src(node: Node) -> Src {
    Src {
        offset: node.range().start,
        tag: tag(node),
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        "number"
    } else {
        "numbers"
    }
}

/// Parse all whitespace-separated numbers of an attribute (finite only).
fn numbers(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for tok in attr.value().split_ascii_whitespace() {
        match tok.parse::<f64>() {
            Ok(v) if v.is_finite() => out.push(v),
            Ok(_) => {
                return Err(ctx.attr_err(
                    ErrorKind::BadValue,
                    node,
                    attr,
                    format!("expected finite numbers, got {tok:?} in {:?}", attr.value()),
                ))
            }
            Err(_) => {
                return Err(ctx.attr_err(
                    ErrorKind::BadValue,
                    node,
                    attr,
                    format!("expected a number, got {tok:?} in {:?}", attr.value()),
                ))
            }
        }
    }
    Ok(out)
}

/// Exactly `N` numbers.
fn fixed<const N: usize>(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<[f64; N]> {
    let arity_err = || {
        ctx.attr_err(
            ErrorKind::BadValue,
            node,
            attr,
            format!("expected {N} {}, got {:?}", plural(N), attr.value()),
        )
    };
    // report arity before number syntax when the count is already wrong
    if attr.value().split_ascii_whitespace().count() != N {
        return Err(arity_err());
    }
    let v = numbers(ctx, node, attr)?;
    let mut out = [0.0; N];
    out.copy_from_slice(&v);
    Ok(out)
}

/// One number.
fn scalar(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<f64> {
    Ok(fixed::<1>(ctx, node, attr)?[0])
}

/// 1 to `N` numbers, written over the first entries of `dst` (MuJoCo keeps
/// the remaining entries, e.g. from a default class).
fn overlay<const N: usize>(
    ctx: &Ctx,
    node: Node,
    attr: &Attribute,
    dst: &mut [f64; N],
) -> Result<()> {
    let n = attr.value().split_ascii_whitespace().count();
    if n == 0 || n > N {
        return Err(ctx.attr_err(
            ErrorKind::BadValue,
            node,
            attr,
            format!("expected 1 to {N} numbers, got {:?}", attr.value()),
        ));
    }
    let v = numbers(ctx, node, attr)?;
    dst[..n].copy_from_slice(&v);
    Ok(())
}

/// One integer.
fn integer(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<i64> {
    let v = attr.value().trim();
    v.parse::<i64>().map_err(|_| {
        ctx.attr_err(
            ErrorKind::BadValue,
            node,
            attr,
            format!("expected an integer, got {:?}", attr.value()),
        )
    })
}

/// A contact bitmask (`contype`, `conaffinity`): a non-negative 32-bit
/// integer.
fn bitmask(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<i64> {
    let v = integer(ctx, node, attr)?;
    if !(0..=i64::from(i32::MAX)).contains(&v) {
        return Err(ctx.attr_err(
            ErrorKind::Invalid,
            node,
            attr,
            format!("expected a non-negative 31-bit bitmask, got {v}"),
        ));
    }
    Ok(v)
}

/// One of `keywords` (exact match, as MuJoCo).
fn keyword<'k>(ctx: &Ctx, node: Node, attr: &Attribute, keywords: &[&'k str]) -> Result<&'k str> {
    let v = attr.value();
    keywords.iter().copied().find(|k| *k == v).ok_or_else(|| {
        ctx.attr_err(
            ErrorKind::BadValue,
            node,
            attr,
            format!("expected one of {}, got {v:?}", keywords.join("|")),
        )
    })
}

fn boolean(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<bool> {
    Ok(keyword(ctx, node, attr, &["false", "true"])? == "true")
}

fn tri(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<Tri> {
    Ok(
        match keyword(ctx, node, attr, &["false", "true", "auto"])? {
            "false" => Tri::False,
            "true" => Tri::True,
            _ => Tri::Auto,
        },
    )
}

/// A quaternion attribute: 4 numbers, not all zero.
fn quat(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<[f64; 4]> {
    let q = fixed::<4>(ctx, node, attr)?;
    if q == [0.0; 4] {
        return Err(ctx.attr_err(
            ErrorKind::Invalid,
            node,
            attr,
            "zero quaternion is not allowed",
        ));
    }
    Ok(q)
}

/// Read an alternative orientation attribute if `attr` is one.
fn alternative(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<Option<Alt>> {
    Ok(Some(match attr.name() {
        "euler" => Alt::Euler(fixed::<3>(ctx, node, attr)?),
        "axisangle" => Alt::AxisAngle(fixed::<4>(ctx, node, attr)?),
        "xyaxes" => Alt::XyAxes(fixed::<6>(ctx, node, attr)?),
        "zaxis" => Alt::ZAxis(fixed::<3>(ctx, node, attr)?),
        _ => return Ok(None),
    }))
}

/// Reject an element that names more than one orientation specifier.
fn check_one_orientation(ctx: &Ctx, node: Node) -> Result<()> {
    let specs: Vec<Attribute> = node
        .attributes()
        .filter(|a| {
            matches!(
                a.name(),
                "quat" | "euler" | "axisangle" | "xyaxes" | "zaxis" | "fullinertia"
            )
        })
        .collect();
    if specs.len() > 1 {
        let names: Vec<&str> = specs.iter().map(|a| a.name()).collect();
        return Err(ctx.attr_err(
            ErrorKind::Invalid,
            node,
            &specs[1],
            format!(
                "multiple orientation specifiers are not allowed ({})",
                names.join(", ")
            ),
        ));
    }
    Ok(())
}

fn unknown_attr(ctx: &Ctx, node: Node, attr: &Attribute) -> MjcfError {
    ctx.attr_err(
        ErrorKind::UnknownAttribute,
        node,
        attr,
        format!(
            "unknown attribute (not part of MJCF's <{}>)",
            node.tag_name().name()
        ),
    )
}

fn unsupported_attr(ctx: &Ctx, node: Node, attr: &Attribute) -> MjcfError {
    ctx.attr_err(
        ErrorKind::Unsupported,
        node,
        attr,
        "this attribute is not supported yet",
    )
}

fn not_in_default(ctx: &Ctx, node: Node, attr: &Attribute) -> MjcfError {
    ctx.attr_err(
        ErrorKind::UnknownAttribute,
        node,
        attr,
        "this attribute is not allowed in a <default> class",
    )
}

/// The element children of `node`; non-blank text is an error.
fn element_children<'a, 'i>(ctx: &Ctx, node: Node<'a, 'i>) -> Result<Vec<Node<'a, 'i>>> {
    let mut out = Vec::new();
    for c in node.children() {
        if c.is_element() {
            if c.tag_name().namespace().is_some() {
                return Err(ctx.node_err(
                    ErrorKind::UnknownElement,
                    c,
                    "namespaced elements are not part of MJCF",
                ));
            }
            if let Some(a) = c.attributes().find(|a| a.namespace().is_some()) {
                return Err(ctx.attr_err(
                    ErrorKind::UnknownAttribute,
                    c,
                    &a,
                    "namespaced attributes are not part of MJCF",
                ));
            }
            out.push(c);
        } else if c.is_text() && !c.text().unwrap_or("").trim().is_empty() {
            let t = c.text().unwrap_or("");
            return Err(ctx.err(
                ErrorKind::UnknownElement,
                c.range().start + (t.len() - t.trim_start().len()),
                node.tag_name().name(),
                None,
                "unexpected text content",
            ));
        }
    }
    Ok(out)
}

fn unknown_element(ctx: &Ctx, node: Node, parent: &str) -> MjcfError {
    ctx.node_err(
        ErrorKind::UnknownElement,
        node,
        format!("unknown element (not allowed in <{parent}>)"),
    )
}

fn unsupported_element(ctx: &Ctx, node: Node) -> MjcfError {
    ctx.node_err(
        ErrorKind::Unsupported,
        node,
        format!("<{}> is not supported yet", node.tag_name().name()),
    )
}

/// Reject any child element (for leaf elements).
fn no_children(ctx: &Ctx, node: Node, unsupported: &[&str]) -> Result<()> {
    match element_children(ctx, node)?.first() {
        None => Ok(()),
        Some(c) if unsupported.contains(&c.tag_name().name()) => Err(unsupported_element(ctx, *c)),
        Some(c) => Err(unknown_element(ctx, *c, node.tag_name().name())),
    }
}

// --------------------------------------------------- element readers --

const JOINT_UNSUPPORTED: &[&str] = &[
    "springdamper",
    "actuatorfrclimited",
    "actuatorfrcrange",
    "actuatorgravcomp",
    "user",
];

/// Apply a `<joint>`'s attributes (in a body or a default class).
fn read_joint(ctx: &Ctx, node: Node, j: &mut JointSpec, in_default: bool) -> Result<()> {
    for a in node.attributes() {
        match a.name() {
            "name" | "class" if in_default => return Err(not_in_default(ctx, node, &a)),
            "name" => j.name = a.value().to_string(),
            "class" => {}
            "type" => {
                j.jtype = match keyword(ctx, node, &a, &["free", "ball", "slide", "hinge"])? {
                    "free" => JointType::Free,
                    "ball" => JointType::Ball,
                    "slide" => JointType::Slide,
                    _ => JointType::Hinge,
                }
            }
            "pos" => j.pos = fixed(ctx, node, &a)?,
            "axis" => j.axis = fixed(ctx, node, &a)?,
            "damping" => j.damping = linear_coefficient(ctx, node, &a)?,
            "armature" => j.armature = scalar(ctx, node, &a)?,
            "stiffness" => j.stiffness = linear_coefficient(ctx, node, &a)?,
            "springref" => j.springref = scalar(ctx, node, &a)?,
            "ref" => j.ref_ = scalar(ctx, node, &a)?,
            "range" => j.range = fixed(ctx, node, &a)?,
            "limited" => j.limited = tri(ctx, node, &a)?,
            "margin" => j.margin = scalar(ctx, node, &a)?,
            "frictionloss" => j.frictionloss = scalar(ctx, node, &a)?,
            "solreflimit" => overlay(ctx, node, &a, &mut j.solref_limit)?,
            "solimplimit" => overlay(ctx, node, &a, &mut j.solimp_limit)?,
            "solreffriction" => overlay(ctx, node, &a, &mut j.solref_friction)?,
            "solimpfriction" => overlay(ctx, node, &a, &mut j.solimp_friction)?,
            // visualisation grouping only: validated and ignored
            "group" => {
                integer(ctx, node, &a)?;
            }
            n if JOINT_UNSUPPORTED.contains(&n) => return Err(unsupported_attr(ctx, node, &a)),
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    no_children(ctx, node, &[])
}

/// Joint `damping` / `stiffness`: MuJoCo 4 accepts up to 3 more values,
/// polynomial coefficients (`dof_dampingpoly`, `jnt_stiffnesspoly`) that
/// horde does not model yet.
fn linear_coefficient(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<f64> {
    let n = attr.value().split_ascii_whitespace().count();
    if (2..=4).contains(&n) {
        numbers(ctx, node, attr)?;
        return Err(ctx.attr_err(
            ErrorKind::Unsupported,
            node,
            attr,
            "polynomial coefficients (more than one value) are not supported yet",
        ));
    }
    scalar(ctx, node, attr)
}

/// A `<freejoint>`: a free joint that, as in MuJoCo, takes nothing from the
/// default classes (only `name`, `group` and `align` can be set).
fn read_freejoint(ctx: &Ctx, node: Node) -> Result<JointSpec> {
    let mut j = JointSpec {
        jtype: JointType::Free,
        src: src(node),
        ..JointSpec::default()
    };
    for a in node.attributes() {
        match a.name() {
            "name" => j.name = a.value().to_string(),
            "group" => {
                integer(ctx, node, &a)?;
            }
            "align" => {
                if tri(ctx, node, &a)? == Tri::True {
                    return Err(ctx.attr_err(
                        ErrorKind::Unsupported,
                        node,
                        &a,
                        "free-joint alignment (align=\"true\") is not supported yet",
                    ));
                }
            }
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    no_children(ctx, node, &[])?;
    Ok(j)
}

const GEOM_UNSUPPORTED: &[&str] = &[
    "surfacevel",
    "adhesion",
    "hfield",
    "mesh",
    "fitscale",
    "shellinertia",
    "fluidshape",
    "fluidcoef",
    "user",
];

/// Apply a `<geom>`'s attributes (in a body or a default class).
fn read_geom(ctx: &Ctx, node: Node, g: &mut GeomSpec, in_default: bool) -> Result<()> {
    check_one_orientation(ctx, node)?;
    for a in node.attributes() {
        match a.name() {
            "name" | "class" if in_default => return Err(not_in_default(ctx, node, &a)),
            "name" => g.name = a.value().to_string(),
            "class" => {}
            "type" => {
                g.gtype = match keyword(
                    ctx,
                    node,
                    &a,
                    &[
                        "sphere",
                        "capsule",
                        "ellipsoid",
                        "cylinder",
                        "box",
                        "plane",
                        "hfield",
                        "mesh",
                        "sdf",
                    ],
                )? {
                    "plane" => GeomType::Plane,
                    "sphere" => GeomType::Sphere,
                    "capsule" => GeomType::Capsule,
                    "ellipsoid" => GeomType::Ellipsoid,
                    "cylinder" => GeomType::Cylinder,
                    "box" => GeomType::Box,
                    other => {
                        return Err(ctx.attr_err(
                            ErrorKind::Unsupported,
                            node,
                            &a,
                            format!("{other} geoms are not supported yet"),
                        ))
                    }
                }
            }
            "contype" => g.contype = bitmask(ctx, node, &a)?,
            "conaffinity" => g.conaffinity = bitmask(ctx, node, &a)?,
            "condim" => {
                let c = integer(ctx, node, &a)?;
                if ![1, 3, 4, 6].contains(&c) {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        format!("invalid condim {c} in geom (must be 1, 3, 4 or 6)"),
                    ));
                }
                g.condim = c;
            }
            "priority" => {
                let p = integer(ctx, node, &a)?;
                if i32::try_from(p).is_err() {
                    return Err(ctx.attr_err(
                        ErrorKind::BadValue,
                        node,
                        &a,
                        format!("priority {p} does not fit a 32-bit integer"),
                    ));
                }
                g.priority = p;
            }
            "friction" => overlay(ctx, node, &a, &mut g.friction)?,
            "solmix" => g.solmix = scalar(ctx, node, &a)?,
            "solref" => overlay(ctx, node, &a, &mut g.solref)?,
            "solimp" => overlay(ctx, node, &a, &mut g.solimp)?,
            "margin" => g.margin = scalar(ctx, node, &a)?,
            "gap" => g.gap = scalar(ctx, node, &a)?,
            // rendering only: the name must exist among the assets
            "material" => g.material = Some((a.value().to_string(), a.range().start)),
            "group" => g.group = integer(ctx, node, &a)?,
            "size" => overlay(ctx, node, &a, &mut g.size)?,
            "mass" => {
                let m = scalar(ctx, node, &a)?;
                if m < 0.0 {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        format!("mass cannot be negative, got {m}"),
                    ));
                }
                g.mass = Some(m);
            }
            "density" => {
                let d = scalar(ctx, node, &a)?;
                if d < 0.0 {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        format!("density cannot be negative, got {d}"),
                    ));
                }
                g.density = d;
            }
            "fromto" => g.fromto = Some(fixed(ctx, node, &a)?),
            "pos" => g.pos = fixed(ctx, node, &a)?,
            // an element's own orientation replaces the inherited one, whatever
            // the specifier (as MuJoCo 4.0.1 compiles it)
            "quat" => {
                g.quat = quat(ctx, node, &a)?;
                g.alt = None;
            }
            "euler" | "axisangle" | "xyaxes" | "zaxis" => g.alt = alternative(ctx, node, &a)?,
            // colour: no effect on dynamics, kept for the replay page
            "rgba" => g.rgba = fixed(ctx, node, &a)?,
            n if GEOM_UNSUPPORTED.contains(&n) => return Err(unsupported_attr(ctx, node, &a)),
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    no_children(ctx, node, &["plugin"])
}

const MOTOR_UNSUPPORTED: &[&str] = &[
    "forcelimited",
    "forcerange",
    "lengthrange",
    "damping",
    "armature",
    "cranklength",
    "jointinparent",
    "tendon",
    "slidersite",
    "cranksite",
    "site",
    "refsite",
    "nsample",
    "interp",
    "delay",
    "user",
];

/// Apply a `<motor>`'s attributes (in `<actuator>` or a default class).
fn read_motor(ctx: &Ctx, node: Node, m: &mut MotorSpec, in_default: bool) -> Result<()> {
    for a in node.attributes() {
        match a.name() {
            "name" | "class" | "joint" if in_default => return Err(not_in_default(ctx, node, &a)),
            "name" => m.name = a.value().to_string(),
            "class" => {}
            "joint" => m.joint = Some((a.value().to_string(), a.range().start)),
            "gear" => overlay(ctx, node, &a, &mut m.gear)?,
            "ctrlrange" => m.ctrlrange = fixed(ctx, node, &a)?,
            "ctrllimited" => m.ctrllimited = tri(ctx, node, &a)?,
            // only matters with option/actuatorgroupdisable (not supported):
            // validated and ignored
            "group" => {
                integer(ctx, node, &a)?;
            }
            n if MOTOR_UNSUPPORTED.contains(&n) => return Err(unsupported_attr(ctx, node, &a)),
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    no_children(ctx, node, &[])
}

fn read_inertial(ctx: &Ctx, node: Node) -> Result<InertialSpec> {
    check_one_orientation(ctx, node)?;
    let mut pos = None;
    let mut mass = None;
    let mut i = InertialSpec {
        pos: [0.0; 3],
        quat: [1.0, 0.0, 0.0, 0.0],
        alt: None,
        mass: 0.0,
        diaginertia: [0.0; 3],
        fullinertia: None,
        src: src(node),
    };
    for a in node.attributes() {
        match a.name() {
            "pos" => pos = Some(fixed(ctx, node, &a)?),
            "quat" => i.quat = quat(ctx, node, &a)?,
            "mass" => {
                let m = scalar(ctx, node, &a)?;
                if m < 0.0 {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        format!("mass cannot be negative, got {m}"),
                    ));
                }
                mass = Some(m);
            }
            "diaginertia" => {
                let d: [f64; 3] = fixed(ctx, node, &a)?;
                if d.iter().any(|&x| x < 0.0) {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        "inertia cannot be negative",
                    ));
                }
                i.diaginertia = d;
            }
            "fullinertia" => i.fullinertia = Some(fixed(ctx, node, &a)?),
            "euler" | "axisangle" | "xyaxes" | "zaxis" => i.alt = alternative(ctx, node, &a)?,
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    i.pos = pos.ok_or_else(|| {
        ctx.err(
            ErrorKind::MissingReference,
            node.range().start,
            "inertial",
            Some("pos"),
            "required attribute missing",
        )
    })?;
    i.mass = mass.ok_or_else(|| {
        ctx.err(
            ErrorKind::MissingReference,
            node.range().start,
            "inertial",
            Some("mass"),
            "required attribute missing",
        )
    })?;
    if i.fullinertia.is_some() && i.diaginertia != [0.0; 3] {
        return Err(ctx.node_err(
            ErrorKind::Invalid,
            node,
            "fullinertia and diagonal inertia cannot both be specified",
        ));
    }
    no_children(ctx, node, &[])?;
    Ok(i)
}

fn read_compiler(ctx: &Ctx, node: Node, c: &mut CompilerSpec) -> Result<()> {
    const UNSUPPORTED: &[&str] = &[
        "strippath",
        "fitaabb",
        "meshdir",
        "texturedir",
        "discardvisual",
        "usethread",
        "fusestatic",
        "inertiagrouprange",
        "saveinertial",
        "assetdir",
        "alignfree",
        "conflict",
    ];
    for a in node.attributes() {
        match a.name() {
            "angle" => c.degree = keyword(ctx, node, &a, &["radian", "degree"])? == "degree",
            "autolimits" => c.autolimits = boolean(ctx, node, &a)?,
            "inertiafromgeom" => c.inertiafromgeom = tri(ctx, node, &a)?,
            "eulerseq" => {
                let v = a.value().as_bytes();
                if v.len() != 3 || !v.iter().all(|b| b"xyzXYZ".contains(b)) {
                    return Err(ctx.attr_err(
                        ErrorKind::BadValue,
                        node,
                        &a,
                        format!("expected 3 characters of xyzXYZ, got {:?}", a.value()),
                    ));
                }
                c.eulerseq = [v[0], v[1], v[2]];
            }
            "coordinate" => {
                if keyword(ctx, node, &a, &["local", "global"])? == "global" {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        "global coordinates are no longer supported (MuJoCo 2.3.4 removed \
                         them; load and save the model in MuJoCo 2.3.3 or older to convert it)",
                    ));
                }
            }
            "settotalmass" => c.settotalmass = scalar(ctx, node, &a)?,
            "boundmass" => c.boundmass = scalar(ctx, node, &a)?,
            "boundinertia" => c.boundinertia = scalar(ctx, node, &a)?,
            "balanceinertia" => c.balanceinertia = boolean(ctx, node, &a)?,
            n if UNSUPPORTED.contains(&n) => return Err(unsupported_attr(ctx, node, &a)),
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    no_children(ctx, node, &["lengthrange"])
}

/// A non-negative integer attribute (solver iteration counts).
fn count(ctx: &Ctx, node: Node, attr: &Attribute) -> Result<usize> {
    let v = integer(ctx, node, attr)?;
    usize::try_from(v).map_err(|_| {
        ctx.attr_err(
            ErrorKind::Invalid,
            node,
            attr,
            format!("expected a non-negative integer, got {v}"),
        )
    })
}

/// An attribute horde accepts only at MuJoCo's default value `default`
/// (a physical effect it does not simulate yet).
fn only_default<const N: usize>(
    ctx: &Ctx,
    node: Node,
    attr: &Attribute,
    default: [f64; N],
) -> Result<()> {
    let v: [f64; N] = fixed(ctx, node, attr)?;
    if v != default {
        return Err(ctx.attr_err(
            ErrorKind::Unsupported,
            node,
            attr,
            format!(
                "values other than MuJoCo's default {default:?} are not supported yet, got {:?}",
                attr.value()
            ),
        ));
    }
    Ok(())
}

fn read_option(ctx: &Ctx, node: Node, o: &mut Opt) -> Result<()> {
    const UNSUPPORTED: &[&str] = &[
        "noslip_tolerance",
        "ccd_tolerance",
        "sleep_tolerance",
        "o_solref",
        "o_solimp",
        "o_friction",
        "jacobian",
        "noslip_iterations",
        "ccd_iterations",
        "sdf_iterations",
        "sdf_initpoints",
        "actuatorgroupdisable",
    ];
    for a in node.attributes() {
        match a.name() {
            "timestep" => {
                let t = scalar(ctx, node, &a)?;
                if t <= 0.0 {
                    return Err(ctx.attr_err(
                        ErrorKind::Invalid,
                        node,
                        &a,
                        format!("timestep must be positive, got {t}"),
                    ));
                }
                o.timestep = t;
            }
            "gravity" => o.gravity = fixed(ctx, node, &a)?,
            "integrator" => {
                o.integrator =
                    match keyword(ctx, node, &a, &["Euler", "RK4", "implicit", "implicitfast"])? {
                        "Euler" => Integrator::Euler,
                        "RK4" => Integrator::Rk4,
                        other => {
                            return Err(ctx.attr_err(
                                ErrorKind::Unsupported,
                                node,
                                &a,
                                format!(
                                    "the {other} integrator is not supported yet (only Euler \
                                     and RK4)"
                                ),
                            ))
                        }
                    }
            }
            "cone" => {
                o.cone = match keyword(ctx, node, &a, &["pyramidal", "elliptic"])? {
                    "pyramidal" => Cone::Pyramidal,
                    _ => Cone::Elliptic,
                }
            }
            "solver" => {
                let v = keyword(ctx, node, &a, &["PGS", "CG", "Newton"])?;
                if v != "Newton" {
                    return Err(ctx.attr_err(
                        ErrorKind::Unsupported,
                        node,
                        &a,
                        format!("the {v} solver is not supported yet (only Newton)"),
                    ));
                }
            }
            "iterations" => o.iterations = count(ctx, node, &a)?,
            "ls_iterations" => o.ls_iterations = count(ctx, node, &a)?,
            "tolerance" => o.tolerance = scalar(ctx, node, &a)?,
            "ls_tolerance" => o.ls_tolerance = scalar(ctx, node, &a)?,
            "impratio" => o.impratio = scalar(ctx, node, &a)?,
            "o_margin" => o.o_margin = scalar(ctx, node, &a)?,
            "density" | "viscosity" => only_default(ctx, node, &a, [0.0])?,
            "wind" => only_default(ctx, node, &a, [0.0; 3])?,
            // only magnetometer sensors (not supported) read it
            "magnetic" => {
                fixed::<3>(ctx, node, &a)?;
            }
            n if UNSUPPORTED.contains(&n) => return Err(unsupported_attr(ctx, node, &a)),
            _ => return Err(unknown_attr(ctx, node, &a)),
        }
    }
    let mut seen_flag = false;
    for c in element_children(ctx, node)? {
        if c.tag_name().name() != "flag" {
            return Err(unknown_element(ctx, c, "option"));
        }
        if seen_flag {
            return Err(ctx.node_err(ErrorKind::Invalid, c, "only one <flag> is allowed"));
        }
        seen_flag = true;
        use horde_physics::disable as d;
        /// Disable flags horde simulates, with their `mjtDisableBit`.
        const DISABLE: &[(&str, u32)] = &[
            ("constraint", d::CONSTRAINT),
            ("equality", d::EQUALITY),
            ("frictionloss", d::FRICTIONLOSS),
            ("limit", d::LIMIT),
            ("contact", d::CONTACT),
            ("spring", d::SPRING),
            ("damper", d::DAMPER),
            ("gravity", d::GRAVITY),
            ("clampctrl", d::CLAMPCTRL),
            ("warmstart", d::WARMSTART),
            ("filterparent", d::FILTERPARENT),
            ("actuation", d::ACTUATION),
            ("refsafe", d::REFSAFE),
            ("island", d::ISLAND),
        ];
        /// Disable flags accepted only at their default ("enable").
        const DISABLE_DEFAULT_ONLY: &[&str] =
            &["sensor", "midphase", "autoreset", "nativeccd", "multiccd"];
        /// Enable flags, accepted only at their default ("disable").
        const ENABLE: &[&str] = &[
            "override",
            "energy",
            "fwdinv",
            "invdiscrete",
            "sleep",
            "diagexact",
        ];
        for a in c.attributes() {
            let name = a.name();
            let value = || keyword(ctx, c, &a, &["disable", "enable"]);
            if name == "eulerdamp" {
                o.eulerdamp = value()? == "enable";
            } else if let Some(&(_, bit)) = DISABLE.iter().find(|(n, _)| *n == name) {
                if value()? == "disable" {
                    o.disableflags |= bit;
                } else {
                    o.disableflags &= !bit;
                }
            } else if DISABLE_DEFAULT_ONLY.contains(&name) || ENABLE.contains(&name) {
                let default = if ENABLE.contains(&name) {
                    "disable"
                } else {
                    "enable"
                };
                if value()? != default {
                    return Err(ctx.attr_err(
                        ErrorKind::Unsupported,
                        c,
                        &a,
                        format!("{name}=\"{}\" is not supported yet", a.value()),
                    ));
                }
            } else {
                return Err(unknown_attr(ctx, c, &a));
            }
        }
        no_children(ctx, c, &[])?;
    }
    Ok(())
}

// ------------------------------------------------------------- reader --

/// Elements of `<default>` that MJCF defines but horde does not support.
/// (All actuator shortcuts share one default in MuJoCo, so a default
/// `<position>` would change `<motor>`s too: refused, not ignored.)
const DEFAULT_UNSUPPORTED: &[&str] = &[
    "general",
    "position",
    "velocity",
    "intvelocity",
    "orientation",
    "pid",
    "damper",
    "cylinder",
    "muscle",
    "adhesion",
    "dcmotor",
];

/// Elements of `<default>` that only set defaults of elements without
/// effect on the compiled model (or of elements that are refused anyway):
/// accepted and reported as ignored.
const DEFAULT_IGNORED: &[(&str, &str)] = &[
    (
        "mesh",
        "mesh defaults (meshes are not supported; geoms that use one are refused)",
    ),
    ("material", "material defaults (rendering only)"),
    ("site", "site defaults (sites have no effect on dynamics)"),
    ("camera", "camera defaults (rendering only)"),
    ("light", "light defaults (rendering only)"),
    ("pair", "contact pair defaults (<contact><pair> is refused)"),
    (
        "equality",
        "equality defaults (<equality> constraints are refused)",
    ),
    ("tendon", "tendon defaults (tendons are refused)"),
];

/// Elements of `<body>` that MJCF defines but horde does not support.
const BODY_UNSUPPORTED: &[&str] = &[
    "frame",
    "replicate",
    "attach",
    "plugin",
    "composite",
    "flexcomp",
];

/// Elements of `<body>` without effect on dynamics: accepted and ignored.
const BODY_IGNORED: &[(&str, &str)] = &[
    (
        "site",
        "site (no effect on dynamics without tendons or sensors)",
    ),
    ("camera", "camera (rendering only)"),
    ("light", "light (rendering only)"),
];

/// Top-level sections that MJCF defines but horde does not support.
const SECTION_UNSUPPORTED: &[&str] = &["extension", "deformable", "include"];

/// Top-level sections without effect on the compiled model: accepted and
/// ignored.
const SECTION_IGNORED: &[(&str, &str)] = &[
    (
        "size",
        "memory and user-data sizes (no effect on the compiled dynamics)",
    ),
    ("statistic", "model statistics (rendering only)"),
    ("visual", "visualisation options (rendering only)"),
    (
        "custom",
        "custom numeric and text data (no effect on dynamics)",
    ),
    (
        "asset",
        "assets (rendering only; geoms that use a mesh or height field are refused)",
    ),
    (
        "keyframe",
        "keyframes (not compiled: Model has no keyframe fields)",
    ),
];

/// Top-level sections accepted (and ignored) only when empty: with content
/// they are refused as not supported yet.
const SECTION_EMPTY_ONLY: &[&str] = &["tendon", "equality", "sensor", "contact"];

/// Children an `<asset>` section may have.
const ASSET_ELEMENTS: &[&str] = &["texture", "material", "mesh", "hfield", "skin", "model"];

/// "2 texture, 1 material": the element children of an ignored section.
fn summary(ctx: &Ctx, node: Node) -> Result<String> {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for c in element_children(ctx, node)? {
        let n = c.tag_name().name();
        match counts.iter_mut().find(|(k, _)| *k == n) {
            Some((_, k)) => *k += 1,
            None => counts.push((n, 1)),
        }
    }
    Ok(counts
        .iter()
        .map(|(n, k)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", "))
}

/// A report entry for an ignored element.
fn ignored(ctx: &Ctx, node: Node, what: impl Into<String>) -> Ignored {
    Ignored {
        element: node.tag_name().name().to_string(),
        line: line_col(ctx.text, node.range().start).0,
        what: what.into(),
    }
}

struct Reader<'c> {
    ctx: &'c Ctx<'c>,
    classes: Vec<DefaultClass>,
    class_ids: HashMap<String, usize>,
    /// Ignored elements met in `<default>` sections.
    ignored: Vec<Ignored>,
}

impl Reader<'_> {
    /// The class named by `node`'s `class` attribute, or `fallback`.
    fn class_of(&self, node: Node, fallback: usize) -> Result<usize> {
        match node.attribute_node("class") {
            None => Ok(fallback),
            Some(a) => self.lookup_class(node, &a),
        }
    }

    fn lookup_class(&self, node: Node, a: &Attribute) -> Result<usize> {
        self.class_ids.get(a.value()).copied().ok_or_else(|| {
            self.ctx.attr_err(
                ErrorKind::MissingReference,
                node,
                a,
                format!("unknown default class {:?}", a.value()),
            )
        })
    }

    /// One top-level `<default>` section and its nested classes (depth
    /// first, parents before children, as MuJoCo).
    fn read_defaults(&mut self, section: Node) -> Result<()> {
        let ctx = self.ctx;
        // (node, parent class; None for the top level = "main")
        let mut stack: Vec<(Node, Option<usize>)> = vec![(section, None)];
        while let Some((node, parent)) = stack.pop() {
            let mut name = None;
            for a in node.attributes() {
                match a.name() {
                    "class" => name = Some(a),
                    _ => return Err(unknown_attr(ctx, node, &a)),
                }
            }
            let id = match parent {
                None => {
                    if let Some(a) = &name {
                        if a.value() != "main" {
                            return Err(ctx.attr_err(
                                ErrorKind::Invalid,
                                node,
                                a,
                                "the top-level default class 'main' cannot be renamed",
                            ));
                        }
                    }
                    0
                }
                Some(p) => {
                    let a = name.ok_or_else(|| {
                        ctx.err(
                            ErrorKind::MissingReference,
                            node.range().start,
                            "default",
                            Some("class"),
                            "a nested default needs a class name",
                        )
                    })?;
                    if a.value().is_empty() {
                        return Err(ctx.attr_err(ErrorKind::Invalid, node, &a, "empty class name"));
                    }
                    if self.class_ids.contains_key(a.value()) {
                        return Err(ctx.attr_err(
                            ErrorKind::Invalid,
                            node,
                            &a,
                            format!("repeated default class name {:?}", a.value()),
                        ));
                    }
                    let id = self.classes.len();
                    self.classes.push(self.classes[p].clone());
                    self.class_ids.insert(a.value().to_string(), id);
                    id
                }
            };
            let mut nested = Vec::new();
            let (mut seen_joint, mut seen_geom, mut seen_motor) = (false, false, false);
            for c in element_children(ctx, node)? {
                let seen = match c.tag_name().name() {
                    "default" => {
                        nested.push(c);
                        continue;
                    }
                    "joint" => &mut seen_joint,
                    "geom" => &mut seen_geom,
                    "motor" => &mut seen_motor,
                    n if DEFAULT_UNSUPPORTED.contains(&n) => {
                        return Err(unsupported_element(ctx, c))
                    }
                    n => {
                        if let Some((_, what)) = DEFAULT_IGNORED.iter().find(|(k, _)| *k == n) {
                            self.ignored.push(ignored(ctx, c, *what));
                            continue;
                        }
                        return Err(unknown_element(ctx, c, "default"));
                    }
                };
                if *seen {
                    return Err(ctx.node_err(
                        ErrorKind::Invalid,
                        c,
                        "only one element of each kind is allowed in a default class",
                    ));
                }
                *seen = true;
                let class = &mut self.classes[id];
                match c.tag_name().name() {
                    "joint" => read_joint(ctx, c, &mut class.joint, true)?,
                    "geom" => read_geom(ctx, c, &mut class.geom, true)?,
                    _ => read_motor(ctx, c, &mut class.motor, true)?,
                }
            }
            for c in nested.into_iter().rev() {
                stack.push((c, Some(id)));
            }
        }
        Ok(())
    }
}

/// Read a parsed MJCF document into a [`Spec`].
pub(crate) fn read(ctx: &Ctx, doc: &roxmltree::Document) -> Result<Spec> {
    let root = doc.root_element();
    if root.tag_name().name() != "mujoco" {
        return Err(ctx.node_err(
            ErrorKind::UnknownElement,
            root,
            "the root element must be <mujoco>",
        ));
    }
    let mut spec = Spec {
        model: String::new(),
        compiler: CompilerSpec::default(),
        option: Opt::default(),
        materials: Vec::new(),
        ignored: Vec::new(),
        bodies: Vec::new(),
        joints: Vec::new(),
        geoms: Vec::new(),
        motors: Vec::new(),
    };
    for a in root.attributes() {
        match a.name() {
            "model" => spec.model = a.value().to_string(),
            _ => return Err(unknown_attr(ctx, root, &a)),
        }
    }
    let sections = element_children(ctx, root)?;
    for s in &sections {
        match s.tag_name().name() {
            "compiler" | "option" | "default" | "worldbody" | "actuator" => {}
            n if SECTION_UNSUPPORTED.contains(&n) => return Err(unsupported_element(ctx, *s)),
            n if SECTION_EMPTY_ONLY.contains(&n) => {
                if let Some(c) = element_children(ctx, *s)?.first() {
                    return Err(ctx.node_err(
                        ErrorKind::Unsupported,
                        *c,
                        format!("<{}> in <{n}> is not supported yet", c.tag_name().name()),
                    ));
                }
                if let Some(a) = s.attributes().next() {
                    return Err(unknown_attr(ctx, *s, &a));
                }
                spec.ignored
                    .push(ignored(ctx, *s, format!("empty <{n}> section")));
            }
            n => {
                let Some((_, what)) = SECTION_IGNORED.iter().find(|(k, _)| *k == n) else {
                    return Err(unknown_element(ctx, *s, "mujoco"));
                };
                if n == "asset" {
                    for c in element_children(ctx, *s)? {
                        if !ASSET_ELEMENTS.contains(&c.tag_name().name()) {
                            return Err(unknown_element(ctx, c, "asset"));
                        }
                        if c.tag_name().name() == "material" {
                            if let Some(name) = c.attribute("name") {
                                spec.materials.push(name.to_string());
                            }
                        }
                    }
                }
                let content = summary(ctx, *s)?;
                let what = if content.is_empty() {
                    what.to_string()
                } else {
                    format!("{what}: {content}")
                };
                spec.ignored.push(ignored(ctx, *s, what));
            }
        }
    }
    let of = |name: &'static str| sections.iter().filter(move |s| s.tag_name().name() == name);

    for s in of("compiler") {
        read_compiler(ctx, *s, &mut spec.compiler)?;
    }
    for s in of("option") {
        read_option(ctx, *s, &mut spec.option)?;
    }

    let mut reader = Reader {
        ctx,
        classes: vec![DefaultClass {
            joint: JointSpec::default(),
            geom: GeomSpec::default(),
            motor: MotorSpec::default(),
        }],
        class_ids: HashMap::from([("main".to_string(), 0)]),
        ignored: Vec::new(),
    };
    for s in of("default") {
        reader.read_defaults(*s)?;
    }
    spec.ignored.append(&mut reader.ignored);

    for s in of("actuator") {
        if let Some(a) = s.attributes().next() {
            return Err(unknown_attr(ctx, *s, &a));
        }
        for c in element_children(ctx, *s)? {
            match c.tag_name().name() {
                "motor" => {
                    let class = reader.class_of(c, 0)?;
                    let mut m = reader.classes[class].motor.clone();
                    m.src = src(c);
                    read_motor(ctx, c, &mut m, false)?;
                    spec.motors.push(m);
                }
                "general" | "position" | "velocity" | "intvelocity" | "orientation" | "pid"
                | "damper" | "cylinder" | "muscle" | "adhesion" | "dcmotor" | "plugin" => {
                    return Err(ctx.node_err(
                        ErrorKind::Unsupported,
                        c,
                        format!(
                            "<{}> actuators are not supported yet (only <motor>)",
                            c.tag_name().name()
                        ),
                    ))
                }
                _ => return Err(unknown_element(ctx, c, "actuator")),
            }
        }
    }

    // ---- the body tree, iteratively (explicit stack, depth-first) ----
    let world_sections: Vec<Node> = of("worldbody").copied().collect();
    spec.bodies.push(BodySpec {
        name: "world".to_string(),
        parent: 0,
        pos: [0.0; 3],
        quat: [1.0, 0.0, 0.0, 0.0],
        alt: None,
        inertial: None,
        joints: Vec::new(),
        geoms: Vec::new(),
        children: Vec::new(),
        src: world_sections.first().map_or(
            Src {
                offset: root.range().start,
                tag: "worldbody",
            },
            |w| src(*w),
        ),
    });
    // (body element, parent id, default class of its children)
    let mut stack: Vec<(Node, usize, usize)> = Vec::new();
    let mut world_children: Vec<Node> = Vec::new();
    for w in &world_sections {
        if let Some(a) = w.attributes().next() {
            return Err(ctx.attr_err(
                ErrorKind::UnknownAttribute,
                *w,
                &a,
                "the world body cannot have attributes",
            ));
        }
        read_body_content(&reader, &mut spec, *w, 0, 0, &mut world_children)?;
    }
    for c in world_children.into_iter().rev() {
        stack.push((c, 0, 0));
    }
    while let Some((node, parent, parent_class)) = stack.pop() {
        let id = spec.bodies.len();
        let mut body = BodySpec {
            name: String::new(),
            parent,
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            alt: None,
            inertial: None,
            joints: Vec::new(),
            geoms: Vec::new(),
            children: Vec::new(),
            src: src(node),
        };
        let mut class = parent_class;
        check_one_orientation(ctx, node)?;
        for a in node.attributes() {
            match a.name() {
                "name" => body.name = a.value().to_string(),
                "childclass" => class = reader.lookup_class(node, &a)?,
                "pos" => body.pos = fixed(ctx, node, &a)?,
                "quat" => body.quat = quat(ctx, node, &a)?,
                "euler" | "axisangle" | "xyaxes" | "zaxis" => {
                    body.alt = alternative(ctx, node, &a)?
                }
                "mocap" | "gravcomp" | "sleep" | "simple" | "user" => {
                    return Err(unsupported_attr(ctx, node, &a))
                }
                _ => return Err(unknown_attr(ctx, node, &a)),
            }
        }
        spec.bodies.push(body);
        spec.bodies[parent].children.push(id);
        let mut kids = Vec::new();
        read_body_content(&reader, &mut spec, node, id, class, &mut kids)?;
        for c in kids.into_iter().rev() {
            stack.push((c, id, class));
        }
    }
    spec.ignored.sort_by_key(|i| i.line);
    Ok(spec)
}

/// The joints, geoms and `<inertial>` of one body element (or a
/// `<worldbody>` section for id 0); child `<body>` elements are returned in
/// `kids` for the caller's stack.
fn read_body_content<'a, 'i>(
    reader: &Reader,
    spec: &mut Spec,
    node: Node<'a, 'i>,
    id: usize,
    class: usize,
    kids: &mut Vec<Node<'a, 'i>>,
) -> Result<()> {
    let ctx = reader.ctx;
    let world = id == 0;
    for c in element_children(ctx, node)? {
        match c.tag_name().name() {
            "body" => kids.push(c),
            "inertial" if world => {
                return Err(ctx.node_err(
                    ErrorKind::Invalid,
                    c,
                    "the world body cannot have <inertial>",
                ))
            }
            "inertial" => {
                if spec.bodies[id].inertial.is_some() {
                    return Err(ctx.node_err(
                        ErrorKind::Invalid,
                        c,
                        "a body can have only one <inertial>",
                    ));
                }
                spec.bodies[id].inertial = Some(read_inertial(ctx, c)?);
            }
            "joint" if world => {
                return Err(ctx.node_err(
                    ErrorKind::Invalid,
                    c,
                    "the world body cannot have joints",
                ))
            }
            "joint" => {
                let k = reader.class_of(c, class)?;
                let mut j = reader.classes[k].joint.clone();
                j.src = src(c);
                read_joint(ctx, c, &mut j, false)?;
                spec.bodies[id].joints.push(spec.joints.len());
                spec.joints.push(j);
            }
            "geom" => {
                let k = reader.class_of(c, class)?;
                let mut g = reader.classes[k].geom.clone();
                g.src = src(c);
                g.body = id;
                read_geom(ctx, c, &mut g, false)?;
                spec.bodies[id].geoms.push(spec.geoms.len());
                spec.geoms.push(g);
            }
            "freejoint" if world => {
                return Err(ctx.node_err(
                    ErrorKind::Invalid,
                    c,
                    "the world body cannot have joints",
                ))
            }
            "freejoint" => {
                let j = read_freejoint(ctx, c)?;
                spec.bodies[id].joints.push(spec.joints.len());
                spec.joints.push(j);
            }
            n if BODY_UNSUPPORTED.contains(&n) => return Err(unsupported_element(ctx, c)),
            n => {
                let Some((_, what)) = BODY_IGNORED.iter().find(|(k, _)| *k == n) else {
                    return Err(unknown_element(ctx, c, node.tag_name().name()));
                };
                spec.ignored.push(ignored(ctx, c, *what));
            }
        }
    }
    Ok(())
}
