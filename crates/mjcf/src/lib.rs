//! horde-mjcf: MuJoCo's MJCF XML in, a MuJoCo-faithful [`Model`] out.
//!
//! ```no_run
//! let model = horde_mjcf::load_file("assets/models/cartpole.xml".as_ref()).unwrap();
//! assert_eq!((model.nq, model.nv, model.nu), (2, 2, 1));
//! ```
//!
//! The compiler follows MuJoCo's (`src/xml/xml_native_reader.cc`,
//! `src/user/user_objects.cc`, `src/user/user_model.cc`) operation by
//! operation, so the fixtures' compiled values come out bit for bit: body
//! ids in depth-first order with the world body 0, quaternions and axes
//! normalised, `euler`/`axisangle`/`xyaxes`/`zaxis` resolved in the
//! compiler's angle unit and `eulerseq`, geom inertia from shape and mass or
//! density (capsule = cylinder + two displaced hemispheres), `fromto` frames,
//! the body inertia as the parallel-axis sum over its geoms and its
//! diagonalisation (one geom keeps the geom frame; several geoms are
//! eigendecomposed, moments in decreasing order).
//!
//! Agreement with MuJoCo 4.0.1 (the fixtures' version, checked with its
//! Python bindings on 700 randomly generated models using every supported
//! feature, and on 500 more using free/ball joints, limits, friction loss,
//! solver parameters, contact geoms and `settotalmass`): every compiled
//! field equal to 1e-12 relative, except `iquat` of bodies with nearly equal
//! principal moments (the frame is then ill-conditioned; the inertia tensor
//! still agrees to 1e-12). All shipped models, the seven Gymnasium ones
//! included, match their fixtures' `static` and `option` sections. The only
//! routine not taken from MuJoCo's published source is the 3x3
//! eigensolver, which 4.0.1 changed (see `math::eig3`): horde's agrees with
//! it to about 1e-14.
//!
//! Differences from `mjModel` forced by the shared `Model` type: a body
//! without joints has `body_jntadr`/`body_dofadr` equal to the next joint/dof
//! id (MuJoCo stores -1; `body_jntnum`/`body_dofnum` are 0 either way),
//! `dof_parentid` uses `None` for MuJoCo's -1, and MuJoCo's
//! `mjDSBL_EULERDAMP` bit is `Opt::eulerdamp` rather than a bit of
//! `Opt::disableflags`.
//!
//! # Supported MJCF
//! - `<mujoco model>`; sections `<compiler>`, `<option>`, `<default>`,
//!   `<worldbody>`, `<actuator>` (each may repeat, as in MuJoCo).
//! - `<compiler angle autolimits inertiafromgeom eulerseq settotalmass
//!   boundmass boundinertia balanceinertia coordinate="local">`
//!   (`settotalmass` > 0 scales every body's mass and principal moments
//!   after compilation, MuJoCo's `mj_setTotalmass`; `coordinate="global"` is
//!   refused with MuJoCo's message).
//! - `<option timestep gravity integrator="Euler|RK4" cone="pyramidal|elliptic"
//!   solver="Newton" iterations tolerance ls_iterations ls_tolerance impratio
//!   o_margin>`; `density`, `viscosity` and `wind` only at their zero
//!   defaults; `magnetic` (read only by magnetometers) validated and ignored.
//! - `<option><flag>`: `constraint equality frictionloss limit contact spring
//!   damper gravity clampctrl warmstart filterparent actuation refsafe
//!   island` (`"disable"` sets the `mjDSBL_*` bit of `Opt::disableflags`),
//!   `eulerdamp` (`Opt::eulerdamp`); `sensor midphase autoreset nativeccd
//!   multiccd` only at `"enable"`, the enable flags (`override energy fwdinv
//!   invdiscrete sleep diagexact`) only at `"disable"`.
//! - `<default class>` nested to any depth with `<joint>`, `<geom>`,
//!   `<motor>`; `class=` on joints, geoms and motors, `childclass=` on
//!   bodies, resolved as MuJoCo does (an element's own attributes over its
//!   class, a class over its parent class; partial `size`/`gear`/`friction`/
//!   `solref`/`solimp`/`solreflimit`/`solimplimit`/`solreffriction`/
//!   `solimpfriction` values overwrite only their leading entries).
//! - `<body name pos quat euler axisangle xyaxes zaxis childclass>` nested to
//!   any depth (compiled with explicit stacks: no recursion).
//! - `<inertial pos mass quat euler axisangle xyaxes zaxis diaginertia
//!   fullinertia>`.
//! - `<joint name class type="free|ball|slide|hinge" pos axis damping
//!   armature frictionloss stiffness springref ref range limited margin
//!   solreflimit solimplimit solreffriction solimpfriction>`, and
//!   `<freejoint name group align="false|auto">` (which, as in MuJoCo, takes
//!   nothing from the default classes). As in MuJoCo: `qposadr`/`dofadr`
//!   advance by each type's nq/nv (7/6, 4/3, 1/1); a free joint has pos 0
//!   and is never limited, free and ball joints have axis (0, 0, 1); free
//!   joint `qpos0` = the body's compiled pos and quat, ball `qpos0` =
//!   (1, 0, 0, 0); `ref`/`springref` only for slide and hinge joints;
//!   hinge ranges, refs, springrefs and ball ranges converted from degrees
//!   when `angle="degree"`; `limited="auto"` means `range[0] < range[1]`
//!   (with `autolimits="false"`, a range needs an explicit `limited`); a
//!   limited ball joint's range must start at 0 (its limit is the rotation
//!   angle `range[1]`); `stiffness` on every joint type (a ball or free
//!   joint's spring pulls towards its `qpos0`: `qpos_spring = qpos0`, as
//!   MuJoCo compiles it); `damping`, `armature`,
//!   `frictionloss`, `solreffriction`, `solimpfriction` apply to every dof
//!   of the joint; `margin` is `jnt_margin` (a limit row becomes active
//!   within that distance of the limit). A free joint only in a child of the
//!   world, alone in its body; at most 6 dofs per body; no rotation after a
//!   ball joint in the same body.
//! - `<geom name class type="plane|sphere|capsule|ellipsoid|cylinder|box"
//!   size fromto pos quat euler axisangle xyaxes zaxis mass density contype
//!   conaffinity condim priority friction solmix solref solimp margin gap
//!   group material rgba>`; planes only in static bodies (the world or
//!   bodies welded to it), no mass, `size[2]` > 0; `condim` 1, 3, 4 or 6;
//!   `geom_rbound` per type as MuJoCo (0 for planes). `group` only selects
//!   geoms for inertia (MuJoCo's default `inertiagrouprange` 0..5). Whether
//!   contacts are simulated is the physics crate's decision
//!   (`Model::check_supported`), not the compiler's.
//! - `<actuator><motor name class joint gear ctrlrange ctrllimited>`; `gear`
//!   accepts 1 to 6 values, of which only the first acts on a joint
//!   transmission (as in MuJoCo).
//!
//! # Accepted and ignored (no effect on dynamics)
//! Listed, with their lines, by [`load_file_report`] / [`load_str_report`]
//! ([`Report`]):
//! - sections `<size>`, `<statistic>`, `<visual>`, `<custom>` (numeric,
//!   text), `<asset>` (texture, material, mesh, hfield, skin, model: a geom
//!   that uses a mesh or height field is still refused, and a geom's
//!   `material` must name an `<asset><material>`, as in MuJoCo),
//!   `<keyframe>` (Model has no keyframe fields), and empty `<tendon/>`,
//!   `<equality/>`, `<sensor/>`, `<contact/>` sections;
//! - `<site>`, `<camera>`, `<light>` in bodies and the world body;
//! - in `<default>`: `<site>`, `<camera>`, `<light>`, `<material>`,
//!   `<mesh>`, `<tendon>`, `<pair>`, `<equality>` (defaults of elements that
//!   are ignored or refused).
//!
//! Not listed in the report: the attributes `rgba` (compiled into
//! `geom_rgba`, which only the replay page reads) and `material` on geoms
//! (rendering), `group` on joints, freejoints and motors (visualisation
//! groups; they would only matter with `actuatorgroupdisable`, which is
//! rejected), `magnetic` on `<option>`. All are still checked for
//! well-formed values. XML comments and processing instructions.
//!
//! # Rejected
//! Everything else is an error naming file, line, element and attribute:
//! unknown elements and attributes; MJCF features horde does not support
//! yet (message "not supported yet": mesh, height-field and SDF geoms,
//! actuators other than `<motor>` (also as defaults, since MuJoCo shares one
//! actuator default between them), tendons, equality constraints, sensors
//! and contact pairs/excludes (sections with content), `<include>`,
//! `<extension>`, `<deformable>`, frames, mocap bodies, the implicit and
//! implicitfast integrators, the PGS and CG solvers, non-zero `density`,
//! `viscosity`, `wind`, the `o_solref`/`o_solimp`/`o_friction` overrides,
//! noslip, flags other than their default where horde has no bit for them,
//! free-joint alignment, and every dynamics-relevant attribute not listed
//! above, e.g. polynomial joint `damping`/`stiffness` (2 to 4 values),
//! `springdamper`, `forcerange`, `gravcomp`, `surfacevel`,
//! `fluidshape`); values of the wrong arity or not finite (a fixed-size
//! attribute such as `pos` must have exactly its count; MuJoCo would pad a
//! short one); a reference to a missing joint, material or default class;
//! negative mass, density or inertia (MuJoCo silently clamps a negative
//! `<inertial mass>` to 0); inertia violating A + B >= C without
//! `balanceinertia`; a zero joint axis or quaternion; repeated names;
//! documents with a DTD (so entity-expansion bombs are refused before any
//! expansion).

mod compile;
mod error;
pub mod inertia;
mod math;
mod reader;

pub use error::{ErrorKind, MjcfError};
pub use horde_physics::Model;

use std::path::Path;

/// An element the compiler accepted without effect on the compiled model
/// (see "Accepted and ignored" in the crate docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ignored {
    /// The element's tag, e.g. `"asset"`, `"site"`, `"camera"`.
    pub element: String,
    /// 1-based line of the element.
    pub line: u32,
    /// What it is and why it has no effect (for an ignored section, with a
    /// count of its children, e.g. `"... : 3 texture, 2 material"`).
    pub what: String,
}

/// What compiling a model left out, for `horde model info`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Report {
    /// The ignored elements, in document order.
    pub ignored: Vec<Ignored>,
}

/// Compile the MJCF file at `path`. Error messages use the path as given.
pub fn load_file(path: &Path) -> Result<Model, MjcfError> {
    load_file_report(path).map(|(m, _)| m)
}

/// [`load_file`], also returning the [`Report`] of ignored elements.
pub fn load_file_report(path: &Path) -> Result<(Model, Report), MjcfError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MjcfError::Io {
        file: name.clone(),
        source,
    })?;
    load_str_report(&text, &name)
}

/// Deepest element nesting horde accepts. roxmltree's tokenizer recurses
/// once per nesting level, so the document is parsed on a thread whose stack
/// is sized from a pre-scan of the nesting depth; this cap bounds that
/// stack.
pub const MAX_NESTING_DEPTH: usize = 50_000;

/// Stack bytes per nesting level that roxmltree needs, measured at 20,000
/// levels (about 6.5 KB unoptimised, 0.8 KB optimised), with margin.
const STACK_PER_LEVEL: usize = if cfg!(debug_assertions) { 8192 } else { 2048 };

/// Compile MJCF text; `filename` is only used in error messages.
pub fn load_str(xml: &str, filename: &str) -> Result<Model, MjcfError> {
    load_str_report(xml, filename).map(|(m, _)| m)
}

/// [`load_str`], also returning the [`Report`] of ignored elements.
pub fn load_str_report(xml: &str, filename: &str) -> Result<(Model, Report), MjcfError> {
    let (depth, deepest) = nesting_depth(xml);
    if depth > MAX_NESTING_DEPTH {
        let (line, _) = error::line_col(xml, deepest.0);
        return Err(MjcfError::Model {
            kind: ErrorKind::Invalid,
            file: filename.to_string(),
            line,
            element: deepest.1.to_string(),
            attribute: None,
            message: format!(
                "elements nested more than {MAX_NESTING_DEPTH} levels deep are refused"
            ),
        });
    }
    let opts = roxmltree::ParsingOptions {
        allow_dtd: false,
        ..roxmltree::ParsingOptions::default()
    };
    let parse = move || roxmltree::Document::parse_with_options(xml, opts);
    let parsed = if depth <= 64 {
        parse()
    } else {
        let stack = (1 << 22) + depth * STACK_PER_LEVEL;
        std::thread::scope(|s| {
            std::thread::Builder::new()
                .name("mjcf-parse".into())
                .stack_size(stack)
                .spawn_scoped(s, parse)
                .map_err(|e| MjcfError::Io {
                    file: filename.to_string(),
                    source: e,
                })?
                .join()
                .map_err(|_| MjcfError::Xml {
                    file: filename.to_string(),
                    line: 1,
                    column: 1,
                    message: "the XML parser failed".to_string(),
                })
        })?
    };
    let doc = parsed.map_err(|e| {
        let pos = e.pos();
        let message = match e {
            roxmltree::Error::DtdDetected => {
                "documents with a DTD (<!DOCTYPE ...>) are not accepted, so entities cannot \
                 be declared or expanded"
                    .to_string()
            }
            other => other.to_string(),
        };
        MjcfError::Xml {
            file: filename.to_string(),
            line: pos.row,
            column: pos.col,
            message,
        }
    })?;
    let ctx = reader::Ctx {
        file: filename,
        text: xml,
    };
    let mut spec = reader::read(&ctx, &doc)?;
    let model = compile::compile(&ctx, &spec)?;
    let report = Report {
        ignored: std::mem::take(&mut spec.ignored),
    };
    Ok((model, report))
}

/// Maximum element nesting depth of `xml`, and the byte offset and tag of
/// the first element that goes past [`MAX_NESTING_DEPTH`] (or of the deepest
/// one). A quick lexical scan (comments, CDATA, processing instructions and
/// quoted attribute values skipped) that is exact for well-formed XML; on
/// malformed XML it only has to be good enough to size the parser's stack
/// up to the point where the parser stops with an error.
fn nesting_depth(xml: &str) -> (usize, (usize, &str)) {
    let b = xml.as_bytes();
    let n = b.len();
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from.min(n)..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(n, |p| from + p + pat.len())
    };
    let (mut i, mut depth, mut max) = (0usize, 0usize, 0usize);
    let mut at = (0usize, "");
    while i < n {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") || rest.starts_with(b"</") {
            if rest.starts_with(b"</") {
                depth = depth.saturating_sub(1);
            }
            i = find(i + 2, b">");
        } else {
            let start = i;
            let mut j = i + 1;
            let mut quote = 0u8;
            while j < n {
                let c = b[j];
                if quote != 0 {
                    if c == quote {
                        quote = 0;
                    }
                } else if c == b'"' || c == b'\'' {
                    quote = c;
                } else if c == b'>' {
                    break;
                }
                j += 1;
            }
            let self_closing = j > start + 1 && j < n && b[j - 1] == b'/';
            if !self_closing {
                depth += 1;
                if depth > max {
                    max = depth;
                    if max <= MAX_NESTING_DEPTH + 1 {
                        let name_end = (start + 1..j.min(n))
                            .find(|&k| matches!(b[k], b' ' | b'\t' | b'\n' | b'\r' | b'/' | b'>'))
                            .unwrap_or(j.min(n));
                        at = (start, xml.get(start + 1..name_end).unwrap_or(""));
                    }
                }
            }
            i = j + 1;
        }
    }
    (max, at)
}

/// The inertia tensor about the centre of mass in the body frame,
/// `R(iquat) diag(inertia) R(iquat)^T`, with `R` computed like MuJoCo's
/// `mju_quat2Mat` (the fixtures' derived `inertia_tensor`).
pub fn inertia_tensor(iquat: &[f64; 4], inertia: &[f64; 3]) -> [[f64; 3]; 3] {
    math::inertia_tensor(iquat, inertia)
}

#[cfg(test)]
mod tests {
    use super::nesting_depth;

    /// What horde relies on from roxmltree: with its default options a DTD
    /// is an error before any entity is declared, so an entity-expansion bomb
    /// never expands. (Its other hazard, recursion once per nesting level in
    /// the tokenizer, cannot be tested directly, since a stack overflow
    /// aborts the process: `load_str` sizes the parser thread's stack from
    /// [`nesting_depth`] instead; see `tests/bad_input.rs`.)
    #[test]
    fn roxmltree_refuses_dtds_by_default() {
        let bomb =
            "<!DOCTYPE m [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;\">]><m x=\"&b;\"/>";
        assert!(matches!(
            roxmltree::Document::parse(bomb),
            Err(roxmltree::Error::DtdDetected)
        ));
        assert!(!roxmltree::ParsingOptions::default().allow_dtd);
    }

    #[test]
    fn nesting_depth_skips_comments_quotes_and_empty_tags() {
        let xml = "<?xml version=\"1.0\"?><!-- <a><b> --><a x=\"/>\"><b/><c y='>'><d></d></c></a>";
        let (depth, (off, tag)) = nesting_depth(xml);
        assert_eq!(depth, 3);
        assert_eq!(tag, "d");
        assert_eq!(&xml[off..off + 3], "<d>");
        assert_eq!(nesting_depth("").0, 0);
        assert_eq!(nesting_depth("<a").0, 1);
    }
}
