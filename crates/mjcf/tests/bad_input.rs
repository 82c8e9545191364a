//! One test per class of bad input: each must be rejected (never a panic or
//! a hang) with a message naming the file, the line, the element and, where
//! there is one, the attribute.

use horde_mjcf::{load_str, ErrorKind, MjcfError};
use std::time::{Duration, Instant};

const FILE: &str = "bad.xml";

/// A minimal valid model with `body` inside a moving body, `sections` after
/// the worldbody, and `head` before it.
fn model(head: &str, body: &str, sections: &str) -> String {
    format!(
        r#"<mujoco model="t">
  <compiler angle="radian"/>
  {head}
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="b">
      <joint name="j" type="hinge" axis="0 1 0"/>
      <geom type="sphere" size="0.1"/>
      {body}
    </body>
  </worldbody>
  {sections}
</mujoco>
"#
    )
}

fn line_of(xml: &str, needle: &str) -> u32 {
    let at = xml
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in test xml"));
    xml[..at].matches('\n').count() as u32 + 1
}

fn fail(xml: &str) -> MjcfError {
    match load_str(xml, FILE) {
        Ok(_) => panic!("accepted bad input:\n{xml}"),
        Err(e) => e,
    }
}

/// Assert kind, line (of `needle`), element, attribute and a message
/// fragment; returns the message.
fn expect(
    xml: &str,
    kind: ErrorKind,
    needle: &str,
    element: &str,
    attribute: Option<&str>,
    fragment: &str,
) -> String {
    let e = fail(xml);
    let msg = e.to_string();
    assert_eq!(e.kind(), Some(kind), "{msg}");
    let line = line_of(xml, needle);
    assert_eq!(e.line(), Some(line), "{msg}");
    assert_eq!(e.element(), Some(element), "{msg}");
    assert_eq!(e.attribute(), attribute, "{msg}");
    let head = match attribute {
        Some(a) => format!("{FILE}:{line}: <{element}> attribute '{a}': "),
        None => format!("{FILE}:{line}: <{element}>: "),
    };
    assert!(msg.starts_with(&head), "{msg:?} should start with {head:?}");
    assert!(
        msg.contains(fragment),
        "{msg:?} should contain {fragment:?}"
    );
    msg
}

fn unsupported(xml: &str, needle: &str, element: &str, attribute: Option<&str>) {
    expect(
        xml,
        ErrorKind::Unsupported,
        needle,
        element,
        attribute,
        "not supported yet",
    );
}

#[test]
fn the_template_itself_compiles() {
    let m = load_str(&model("", "", ""), FILE).unwrap();
    assert_eq!((m.nbody, m.njnt, m.ngeom), (2, 1, 1));
}

#[test]
fn malformed_xml() {
    let xml = "<mujoco>\n  <worldbody>\n    <body>\n  </worldbody>\n</mujoco>\n";
    let e = fail(xml);
    let msg = e.to_string();
    assert!(matches!(e, MjcfError::Xml { .. }), "{msg}");
    assert_eq!(e.line(), Some(4), "{msg}");
    assert!(msg.starts_with("bad.xml:4:"), "{msg}");
    assert!(msg.contains("malformed XML"), "{msg}");

    let e = fail("<mujoco><worldbody a='1' a='2'/></mujoco>");
    assert!(e.to_string().contains("malformed XML"));
    let e = fail("");
    assert!(e.to_string().contains("malformed XML"));
}

#[test]
fn root_must_be_mujoco() {
    expect(
        "<robot/>",
        ErrorKind::UnknownElement,
        "<robot",
        "robot",
        None,
        "root element must be <mujoco>",
    );
}

#[test]
fn unknown_element() {
    let xml = model("", "<gizmo/>", "");
    expect(
        &xml,
        ErrorKind::UnknownElement,
        "<gizmo",
        "gizmo",
        None,
        "unknown element",
    );
    let xml = model("<thing/>", "", "");
    expect(
        &xml,
        ErrorKind::UnknownElement,
        "<thing",
        "thing",
        None,
        "unknown element",
    );
}

#[test]
fn unknown_attribute() {
    let xml = model("", r#"<geom type="box" size="1 1 1" colour="red"/>"#, "");
    expect(
        &xml,
        ErrorKind::UnknownAttribute,
        "colour",
        "geom",
        Some("colour"),
        "unknown attribute",
    );
    // in a default class too, and `name` is not allowed there
    let xml = model(r#"<default><joint dampning="1"/></default>"#, "", "");
    expect(
        &xml,
        ErrorKind::UnknownAttribute,
        "dampning",
        "joint",
        Some("dampning"),
        "unknown attribute",
    );
    let xml = model(r#"<default><joint name="x"/></default>"#, "", "");
    expect(
        &xml,
        ErrorKind::UnknownAttribute,
        "name=\"x\"",
        "joint",
        Some("name"),
        "not allowed in a <default>",
    );
}

#[test]
fn wrong_arity() {
    let xml = model("", r#"<joint name="k" armature="a b"/>"#, "");
    let msg = expect(
        &xml,
        ErrorKind::BadValue,
        "armature=",
        "joint",
        Some("armature"),
        "expected 1 number",
    );
    let line = line_of(&xml, "armature=");
    assert_eq!(
        msg,
        format!("bad.xml:{line}: <joint> attribute 'armature': expected 1 number, got \"a b\"")
    );
    let xml = model("", r#"<body pos="1 2"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "pos=\"1 2\"",
        "body",
        Some("pos"),
        "expected 3 numbers",
    );
    let xml = model("", r#"<geom size="1 2 3 4"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "size=\"1 2 3 4\"",
        "geom",
        Some("size"),
        "expected 1 to 3 numbers",
    );
    let xml = model(
        "",
        "",
        r#"<actuator><motor joint="j" ctrlrange="-1"/></actuator>"#,
    );
    expect(
        &xml,
        ErrorKind::BadValue,
        "ctrlrange",
        "motor",
        Some("ctrlrange"),
        "expected 2 numbers",
    );
}

#[test]
fn not_a_number_or_not_finite() {
    let xml = model("", r#"<joint name="k" armature="1x"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "armature",
        "joint",
        Some("armature"),
        "expected a number",
    );
    for bad in ["inf", "-inf", "NaN", "1e999"] {
        let xml = model("", &format!(r#"<body pos="0 {bad} 0"/>"#), "");
        expect(
            &xml,
            ErrorKind::BadValue,
            "pos=\"0",
            "body",
            Some("pos"),
            "finite",
        );
    }
    let xml = model(r#"<option timestep="nan"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "timestep",
        "option",
        Some("timestep"),
        "finite",
    );
    let xml = model("", r#"<geom contype="0.5" conaffinity="0" size="1"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "contype=\"0.5\"",
        "geom",
        Some("contype"),
        "expected an integer",
    );
    let xml = model("", r#"<joint name="k" limited="yes"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "limited",
        "joint",
        Some("limited"),
        "false|true|auto",
    );
}

#[test]
fn missing_joint_reference() {
    let xml = model(
        "",
        "",
        r#"<actuator><motor name="m" joint="nope"/></actuator>"#,
    );
    expect(
        &xml,
        ErrorKind::MissingReference,
        "joint=\"nope\"",
        "motor",
        Some("joint"),
        "unknown joint \"nope\"",
    );
    let xml = model("", "", r#"<actuator><motor name="m"/></actuator>"#);
    expect(
        &xml,
        ErrorKind::MissingReference,
        "<motor",
        "motor",
        Some("joint"),
        "missing transmission target",
    );
}

#[test]
fn missing_class() {
    let xml = model("", r#"<geom class="ghost" size="1"/>"#, "");
    expect(
        &xml,
        ErrorKind::MissingReference,
        "class=\"ghost\"",
        "geom",
        Some("class"),
        "unknown default class \"ghost\"",
    );
    let xml = model("", r#"<body childclass="ghost"/>"#, "");
    expect(
        &xml,
        ErrorKind::MissingReference,
        "childclass",
        "body",
        Some("childclass"),
        "unknown default class",
    );
    let xml = model(
        "",
        "",
        r#"<actuator><motor class="ghost" joint="j"/></actuator>"#,
    );
    expect(
        &xml,
        ErrorKind::MissingReference,
        "class=\"ghost\"",
        "motor",
        Some("class"),
        "unknown default class",
    );
    // a nested default needs a name, and names are unique
    let xml = model(r#"<default><default/></default>"#, "", "");
    expect(
        &xml,
        ErrorKind::MissingReference,
        "<default/>",
        "default",
        Some("class"),
        "needs a class name",
    );
    let xml = model(
        r#"<default><default class="a"/><default class="a"/></default>"#,
        "",
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<default class=\"a\"/><default",
        "default",
        Some("class"),
        "repeated default class name",
    );
}

#[test]
fn negative_mass() {
    let xml = model("", r#"<geom size="1" mass="-1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "mass=\"-1\"",
        "geom",
        Some("mass"),
        "mass cannot be negative",
    );
    let xml = model("", r#"<body><inertial pos="0 0 0" mass="-2"/></body>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "mass=\"-2\"",
        "inertial",
        Some("mass"),
        "mass cannot be negative",
    );
    let xml = model("", r#"<geom size="1" density="-5"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "density",
        "geom",
        Some("density"),
        "density cannot be negative",
    );
    // a moving body without mass
    let xml = model("", r#"<body name="empty"><joint name="k"/></body>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<body name=\"empty\"",
        "body",
        None,
        "mass and inertia of moving bodies",
    );
}

#[test]
fn zero_axis_and_zero_quaternion() {
    let xml = model("", r#"<joint name="k" axis="0 0 0"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"k\"",
        "joint",
        Some("axis"),
        "axis too small",
    );
    let xml = model("", r#"<body quat="0 0 0 0"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "quat=\"0 0 0 0\"",
        "body",
        Some("quat"),
        "zero quaternion",
    );
}

#[test]
fn other_invalid_values() {
    // both quat and euler
    let xml = model("", r#"<body quat="1 0 0 0" euler="0 0 1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<body quat",
        "body",
        Some("euler"),
        "multiple orientation specifiers",
    );
    // limited joint with an empty range
    let xml = model("", r#"<joint name="k" limited="true" range="1 -1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"k\"",
        "joint",
        Some("range"),
        "range[0] should be smaller",
    );
    // autolimits off: a range needs an explicit limited
    let xml = model(
        r#"<compiler autolimits="false"/>"#,
        r#"<joint name="k" range="-1 1"/>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"k\"",
        "joint",
        Some("range"),
        "autolimits",
    );
    let xml = model(
        "",
        "",
        r#"<actuator><motor joint="j" ctrllimited="true" ctrlrange="1 1"/></actuator>"#,
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<motor",
        "motor",
        Some("ctrlrange"),
        "invalid control range",
    );
    // sizes must be positive; fromto needs an elongated shape
    let xml = model("", r#"<geom type="box" size="1 0 1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<geom type=\"box\"",
        "geom",
        Some("size"),
        "size 1 must be positive",
    );
    let xml = model(
        "",
        r#"<geom type="sphere" size="1" fromto="0 0 0 0 0 1"/>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<geom type=\"sphere\" size=\"1\" fromto",
        "geom",
        Some("fromto"),
        "fromto requires",
    );
    // repeated names
    let xml = model("", r#"<joint name="j"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"j\"/>",
        "joint",
        Some("name"),
        "repeated joint name",
    );
    // stray text
    let xml = model("", "hello", "");
    expect(
        &xml,
        ErrorKind::UnknownElement,
        "hello",
        "body",
        None,
        "unexpected text",
    );
}

#[test]
fn free_and_ball_joint_rules() {
    // free joints only in children of the world, and alone in their body
    let xml = model(
        "",
        r#"<body><freejoint name="f"/><geom size="1"/></body>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<freejoint",
        "freejoint",
        None,
        "only be used on top level",
    );
    let xml = model(
        "",
        r#"<body><joint name="f" type="free"/><geom size="1"/></body>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"f\"",
        "joint",
        None,
        "only be used on top level",
    );
    // (a free joint with another joint is more than 6 dofs, which MuJoCo
    // checks first)
    let xml = "<mujoco>\n<worldbody>\n<body>\n<joint name=\"a\"/>\n<freejoint/>\n\
               <geom size=\"1\"/>\n</body>\n</worldbody>\n</mujoco>\n";
    expect(
        xml,
        ErrorKind::Invalid,
        "<body>",
        "body",
        None,
        "more than 6 dofs",
    );
    let xml = "<mujoco>\n<worldbody>\n<freejoint/>\n</worldbody>\n</mujoco>\n";
    expect(
        xml,
        ErrorKind::Invalid,
        "<freejoint",
        "freejoint",
        None,
        "world body cannot have joints",
    );
    // <freejoint> takes only name, group and align
    let xml = "<mujoco>\n<worldbody>\n<body>\n<freejoint damping=\"1\"/>\n\
               <geom size=\"1\"/>\n</body>\n</worldbody>\n</mujoco>\n";
    expect(
        xml,
        ErrorKind::UnknownAttribute,
        "damping",
        "freejoint",
        Some("damping"),
        "unknown attribute",
    );
    let xml = "<mujoco>\n<worldbody>\n<body>\n<freejoint align=\"true\"/>\n\
               <geom size=\"1\"/>\n</body>\n</worldbody>\n</mujoco>\n";
    unsupported(xml, "align", "freejoint", Some("align"));
    // a limited ball joint's range is (0, max angle)
    let xml = model(
        "",
        r#"<body><joint name="b" type="ball" range="-1 1"/><geom size="1"/></body>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"b\"",
        "joint",
        Some("range"),
        "range[0] should be 0 in a ball joint",
    );
    let xml = model(
        "",
        r#"<body><joint name="b" type="ball"/><joint name="h"/><geom size="1"/></body>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<joint name=\"h\"",
        "joint",
        Some("type"),
        "ball followed by rotation",
    );
    let slides: String = (0..7)
        .map(|k| format!(r#"<joint name="s{k}" type="slide"/>"#))
        .collect();
    let xml = model(
        "",
        &format!(r#"<body name="many">{slides}<geom size="1"/></body>"#),
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<body name=\"many\"",
        "body",
        None,
        "more than 6 dofs",
    );
}

#[test]
fn joint_constraint_attributes() {
    let xml = model("", r#"<joint name="k" solreflimit="0.02 1 3"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "solreflimit",
        "joint",
        Some("solreflimit"),
        "expected 1 to 2 numbers",
    );
    let xml = model("", r#"<joint name="k" solimpfriction="1 2 3 4 5 6"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "solimpfriction",
        "joint",
        Some("solimpfriction"),
        "expected 1 to 5 numbers",
    );
    let xml = model("", r#"<joint name="k" margin="x"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "margin",
        "joint",
        Some("margin"),
        "expected a number",
    );
    let xml = model("", r#"<joint name="k" damping="1 0.5"/>"#, "");
    unsupported(&xml, "damping=", "joint", Some("damping"));
    let xml = model("", r#"<joint name="k" stiffness="1 2 3 4"/>"#, "");
    unsupported(&xml, "stiffness=", "joint", Some("stiffness"));
    let xml = model("", r#"<joint name="k" springdamper="1 1"/>"#, "");
    unsupported(&xml, "springdamper", "joint", Some("springdamper"));
    let xml = model("", r#"<joint name="k" actuatorfrcrange="-1 1"/>"#, "");
    unsupported(&xml, "actuatorfrcrange", "joint", Some("actuatorfrcrange"));
    let xml = model("", r#"<joint name="k" type="screw"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "screw",
        "joint",
        Some("type"),
        "free|ball|slide|hinge",
    );
}

#[test]
fn geom_rules() {
    // planes only in static bodies
    let xml = model("", r#"<geom type="plane" size="1 1 1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "<geom type=\"plane\"",
        "geom",
        Some("type"),
        "only allowed in static bodies",
    );
    let xml =
        "<mujoco>\n<worldbody>\n<geom type=\"plane\" size=\"1 1 0\"/>\n</worldbody>\n</mujoco>\n";
    expect(
        xml,
        ErrorKind::Invalid,
        "<geom",
        "geom",
        Some("size"),
        "plane size 2",
    );
    let xml = model("", r#"<geom size="1" condim="2"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "condim",
        "geom",
        Some("condim"),
        "invalid condim",
    );
    let xml = model(r#"<default><geom condim="5"/></default>"#, "", "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "condim",
        "geom",
        Some("condim"),
        "invalid condim",
    );
    let xml = model("", r#"<geom size="1" contype="-1"/>"#, "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "contype=\"-1\"",
        "geom",
        Some("contype"),
        "non-negative",
    );
    let xml = model("", r#"<geom size="1" friction="1 2 3 4"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "friction",
        "geom",
        Some("friction"),
        "expected 1 to 3 numbers",
    );
    let xml = model("", r#"<geom size="1" priority="99999999999"/>"#, "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "priority",
        "geom",
        Some("priority"),
        "32-bit",
    );
    // a material must exist (MuJoCo: "material 'x' not found in geom")
    let xml = model("", r#"<geom size="1" material="nope"/>"#, "");
    expect(
        &xml,
        ErrorKind::MissingReference,
        "material=",
        "geom",
        Some("material"),
        "material \"nope\" not found",
    );
    let xml = model(
        "",
        r#"<geom size="1" material="m"/>"#,
        r#"<asset><material name="m"/></asset>"#,
    );
    load_str(&xml, FILE).unwrap();
    // still refused
    let xml = model("", r#"<geom type="mesh" mesh="m"/>"#, "");
    unsupported(&xml, "type=\"mesh\"", "geom", Some("type"));
    let xml = model("", r#"<geom type="hfield" size="1"/>"#, "");
    unsupported(&xml, "type=\"hfield\"", "geom", Some("type"));
    let xml = model("", r#"<geom type="sdf" size="1"/>"#, "");
    unsupported(&xml, "type=\"sdf\"", "geom", Some("type"));
    let xml = model("", r#"<geom size="1" mesh="m"/>"#, "");
    unsupported(&xml, "mesh=", "geom", Some("mesh"));
    let xml = model("", r#"<geom size="1" surfacevel="1 0 0"/>"#, "");
    unsupported(&xml, "surfacevel", "geom", Some("surfacevel"));
    let xml = model("", r#"<geom size="1" fluidshape="ellipsoid"/>"#, "");
    unsupported(&xml, "fluidshape", "geom", Some("fluidshape"));
}

#[test]
fn option_flag_and_compiler_refusals() {
    for integrator in ["implicit", "implicitfast"] {
        let xml = model(&format!(r#"<option integrator="{integrator}"/>"#), "", "");
        unsupported(&xml, "integrator", "option", Some("integrator"));
    }
    let xml = model(r#"<option integrator="Verlet"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "integrator",
        "option",
        Some("integrator"),
        "Euler|RK4",
    );
    for solver in ["PGS", "CG"] {
        let xml = model(&format!(r#"<option solver="{solver}"/>"#), "", "");
        unsupported(&xml, "solver", "option", Some("solver"));
    }
    let xml = model(r#"<option cone="round"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "cone",
        "option",
        Some("cone"),
        "pyramidal|elliptic",
    );
    for (attr, v) in [("density", "1.2"), ("viscosity", "0.1"), ("wind", "1 0 0")] {
        let xml = model(&format!(r#"<option {attr}="{v}"/>"#), "", "");
        unsupported(&xml, &format!("{attr}="), "option", Some(attr));
    }
    let xml = model(r#"<option density="0 0"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "density",
        "option",
        Some("density"),
        "expected 1 number",
    );
    let xml = model(r#"<option iterations="-3"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "iterations",
        "option",
        Some("iterations"),
        "non-negative",
    );
    let xml = model(r#"<option noslip_iterations="3"/>"#, "", "");
    unsupported(
        &xml,
        "noslip_iterations",
        "option",
        Some("noslip_iterations"),
    );
    let xml = model(r#"<option o_solref="0.02 1"/>"#, "", "");
    unsupported(&xml, "o_solref", "option", Some("o_solref"));
    // flags: disable flags without a horde bit only at their default, enable
    // flags likewise
    for (flag, v) in [
        ("sensor", "disable"),
        ("midphase", "disable"),
        ("nativeccd", "disable"),
        ("energy", "enable"),
        ("override", "enable"),
        ("sleep", "enable"),
    ] {
        let xml = model(&format!(r#"<option><flag {flag}="{v}"/></option>"#), "", "");
        unsupported(&xml, &format!("{flag}="), "flag", Some(flag));
    }
    let xml = model(r#"<option><flag gravity="off"/></option>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "gravity=",
        "flag",
        Some("gravity"),
        "disable|enable",
    );
    let xml = model(r#"<option><flag levitation="enable"/></option>"#, "", "");
    expect(
        &xml,
        ErrorKind::UnknownAttribute,
        "levitation",
        "flag",
        Some("levitation"),
        "unknown attribute",
    );
    // compiler
    let xml = model(r#"<compiler coordinate="global"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::Invalid,
        "coordinate",
        "compiler",
        Some("coordinate"),
        "global coordinates are no longer supported",
    );
    let xml = model(r#"<compiler fusestatic="true"/>"#, "", "");
    unsupported(&xml, "fusestatic", "compiler", Some("fusestatic"));
    let xml = model(r#"<compiler inertiagrouprange="0 3"/>"#, "", "");
    unsupported(
        &xml,
        "inertiagrouprange",
        "compiler",
        Some("inertiagrouprange"),
    );
    let xml = model(r#"<compiler settotalmass="heavy"/>"#, "", "");
    expect(
        &xml,
        ErrorKind::BadValue,
        "settotalmass",
        "compiler",
        Some("settotalmass"),
        "expected a number",
    );
    // unbalanced inertia without balanceinertia
    let xml = model(
        "",
        r#"<body name="u"><joint name="k"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 3"/></body>"#,
        "",
    );
    expect(
        &xml,
        ErrorKind::Invalid,
        "<inertial pos",
        "inertial",
        None,
        "use balanceinertia",
    );
}

#[test]
fn unsupported_actuators_tendons_sections_and_more() {
    let xml = model("", "", r#"<actuator><position joint="j"/></actuator>"#);
    unsupported(&xml, "<position", "position", None);
    let xml = model(
        "",
        "",
        r#"<actuator><motor joint="j" forcerange="-1 1"/></actuator>"#,
    );
    unsupported(&xml, "forcerange", "motor", Some("forcerange"));
    // tendon, equality, sensor and contact sections only when empty
    for (section, inner, element) in [
        (
            "tendon",
            r#"<fixed name="t"><joint joint="j" coef="1"/></fixed>"#,
            "fixed",
        ),
        ("equality", r#"<joint joint1="j"/>"#, "joint"),
        ("sensor", r#"<jointpos joint="j"/>"#, "jointpos"),
        (
            "contact",
            r#"<exclude body1="world" body2="b"/>"#,
            "exclude",
        ),
        ("contact", r#"<pair geom1="a" geom2="b"/>"#, "pair"),
    ] {
        let xml = model("", "", &format!("<{section}>\n{inner}</{section}>"));
        unsupported(&xml, &format!("\n{inner}")[1..], element, None);
    }
    for section in ["include", "extension", "deformable"] {
        let xml = model("", "", &format!("<{section}/>"));
        unsupported(&xml, &format!("<{section}"), section, None);
    }
    let xml = model("", "", "<asset><poster/></asset>");
    expect(
        &xml,
        ErrorKind::UnknownElement,
        "<poster",
        "poster",
        None,
        "not allowed in <asset>",
    );
    let xml = model("", r#"<frame pos="0 0 1"/>"#, "");
    unsupported(&xml, "<frame", "frame", None);
    let xml = model(r#"<default><position kp="1"/></default>"#, "", "");
    unsupported(&xml, "<position", "position", None);
    let xml = model("", r#"<body gravcomp="1"/>"#, "");
    unsupported(&xml, "gravcomp", "body", Some("gravcomp"));
    let xml = model("", r#"<body mocap="true"/>"#, "");
    unsupported(&xml, "mocap", "body", Some("mocap"));
}

/// `depth` nested bodies, each with a hinge and a sphere.
fn deep_bodies(depth: usize) -> String {
    let mut s = String::from(
        "<mujoco>\n<default><geom contype=\"0\" conaffinity=\"0\" size=\"0.1\"/></default>\n<worldbody>\n",
    );
    for _ in 0..depth {
        s.push_str("<body pos=\"0 0 0.1\"><joint/><geom/>\n");
    }
    for _ in 0..depth {
        s.push_str("</body>");
    }
    s.push_str("\n</worldbody>\n</mujoco>\n");
    s
}

#[test]
fn deep_nesting_is_handled_quickly() {
    let depth = 20_000;
    let xml = deep_bodies(depth);
    let t = Instant::now();
    let m = load_str(&xml, FILE).unwrap();
    let dt = t.elapsed();
    eprintln!("compiled {depth}-deep body chain in {dt:?}");
    assert!(dt < Duration::from_secs(2), "took {dt:?}");
    assert_eq!(m.nbody, depth + 1);
    assert_eq!(m.nv, depth);
    assert_eq!(m.body_parentid[depth], depth - 1);
    assert_eq!(m.dof_parentid[depth - 1], Some(depth - 2));
    assert_eq!(m.body_rootid[depth], 1);

    // deep default classes too
    let mut d = String::from("<mujoco>\n<default>\n");
    for k in 0..depth {
        d.push_str(&format!("<default class=\"c{k}\">"));
    }
    d.push_str("<geom contype=\"0\" conaffinity=\"0\" size=\"0.2\"/>");
    for _ in 0..depth {
        d.push_str("</default>");
    }
    d.push_str(&format!(
        "\n</default>\n<worldbody><body><joint/><geom class=\"c{}\"/></body></worldbody>\n</mujoco>\n",
        depth - 1
    ));
    let t = Instant::now();
    let m = load_str(&d, FILE).unwrap();
    let dt = t.elapsed();
    eprintln!("compiled {depth}-deep default classes in {dt:?}");
    assert!(dt < Duration::from_secs(2), "took {dt:?}");
    assert_eq!(m.geom_size[0][0], 0.2);
}

#[test]
fn deep_nesting_error_has_the_right_line() {
    // an error at the bottom of a deep chain is reported, not a crash
    let mut xml = deep_bodies(5_000);
    xml = xml.replacen("<joint/>", "<joint damping=\"x\"/>", 1);
    let e = fail(&xml);
    assert_eq!(e.kind(), Some(ErrorKind::BadValue));
    assert_eq!(e.line(), Some(4));
}

#[test]
fn entity_bomb_is_rejected_fast() {
    let mut xml =
        String::from("<?xml version=\"1.0\"?>\n<!DOCTYPE mujoco [\n<!ENTITY lol \"lol\">\n");
    for k in 1..10 {
        let prev = if k == 1 {
            "lol".to_string()
        } else {
            format!("lol{}", k - 1)
        };
        xml.push_str(&format!(
            "<!ENTITY lol{k} \"{}\">\n",
            format!("&{prev};").repeat(10)
        ));
    }
    xml.push_str("]>\n<mujoco model=\"&lol9;\"/>\n");
    let t = Instant::now();
    let e = fail(&xml);
    let dt = t.elapsed();
    assert!(dt < Duration::from_millis(500), "took {dt:?}");
    let msg = e.to_string();
    assert!(matches!(e, MjcfError::Xml { .. }), "{msg}");
    assert!(msg.starts_with("bad.xml:"), "{msg}");
    assert!(msg.contains("DTD"), "{msg}");

    // an entity reference without a DTD is just unknown
    let e = fail("<mujoco model=\"&lol9;\"/>");
    assert!(e.to_string().contains("unknown entity reference"), "{e}");
}

#[test]
fn io_error_names_the_file() {
    let e = horde_mjcf::load_file("/nonexistent/dir/model.xml".as_ref()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("/nonexistent/dir/model.xml: cannot read"),
        "{msg}"
    );
}
