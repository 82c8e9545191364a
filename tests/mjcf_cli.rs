//! `horde model info`: JSON keys and values against the conformance
//! fixtures, the human summary, and errors on bad files.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn horde(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run horde")
}

fn model_path(name: &str) -> String {
    root()
        .join("assets/models")
        .join(name)
        .display()
        .to_string()
}

/// Compare JSON values: same structure, numbers equal to 1e-12 relative
/// (scaled by the largest entry of their array).
fn same(path: &str, got: &Value, want: &Value, scale: f64) {
    match (got, want) {
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
            let tol = 1e-12 * g.abs().max(w.abs()).max(scale);
            assert!((g - w).abs() <= tol, "{path}: got {g:e}, want {w:e}");
        }
        (Value::Array(g), Value::Array(w)) => {
            assert_eq!(g.len(), w.len(), "{path}: length");
            let s = w
                .iter()
                .flat_map(|v| match v {
                    Value::Array(inner) => inner.clone(),
                    other => vec![other.clone()],
                })
                .filter_map(|v| v.as_f64())
                .fold(0.0f64, |m, x| m.max(x.abs()));
            for (k, (gv, wv)) in g.iter().zip(w).enumerate() {
                same(&format!("{path}[{k}]"), gv, wv, s);
            }
        }
        (Value::Object(g), Value::Object(w)) => {
            // every key of the fixture; `model info` may add the format-2
            // fields (a joint's limited/range/margin/solref/solimp/stiffness)
            for k in w.keys() {
                assert!(g.contains_key(k), "{path}: missing key {k}");
            }
            for (k, wv) in w {
                same(&format!("{path}.{k}"), &g[k], wv, 0.0);
            }
        }
        _ => assert_eq!(got, want, "{path}"),
    }
}

#[test]
fn json_matches_every_fixture_static_section() {
    let dir = root().join("tests/data/conformance");
    let mut fixtures: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    fixtures.sort();
    assert!(fixtures.len() >= 4);
    for f in fixtures {
        let fx: Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
        let name = fx["model"].as_str().unwrap();
        let out = horde(&["model", "info", &model_path(name), "--json"]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
        let obj = got.as_object().unwrap();

        // exactly the static keys plus the sizes and options, and the
        // format-2 fields, the ignored elements and what is simulated
        let mut want_keys: Vec<String> =
            fx["static"].as_object().unwrap().keys().cloned().collect();
        for k in [
            "nq",
            "nv",
            "nu",
            "nbody",
            "timestep",
            "gravity",
            "dof_frictionloss",
            "qpos0",
            "qpos_spring",
            "option",
            "ignored",
            "simulated",
        ] {
            if !want_keys.iter().any(|w| w == k) {
                want_keys.push(k.to_string());
            }
        }
        want_keys.sort();
        let mut got_keys: Vec<String> = obj.keys().cloned().collect();
        got_keys.sort();
        assert_eq!(got_keys, want_keys, "{name}: top-level keys");

        for (k, v) in fx["static"].as_object().unwrap() {
            same(&format!("{name}.{k}"), &got[k], v, 0.0);
        }
        for k in ["nq", "nv", "nu", "nbody", "timestep", "gravity"] {
            same(&format!("{name}.{k}"), &got[k], &fx[k], 0.0);
        }
    }
}

#[test]
fn summary_is_short_and_readable() {
    let out = horde(&["model", "info", &model_path("cartpole.xml")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("model cartpole"), "{text}");
    assert!(text.contains("nq 2  nv 2  nu 1  nbody 3"), "{text}");
    assert!(text.contains("slider (slide)"), "{text}");
    assert!(text.contains("motor on joint slider  gear 10"), "{text}");
    assert!(text.lines().count() < 20, "{text}");
}

#[test]
fn bad_file_exits_non_zero_with_the_message() {
    let dir = std::env::temp_dir().join(format!("horde-mjcf-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    std::fs::write(
        &bad,
        "<mujoco>\n<worldbody>\n<body>\n<joint armature=\"a b\"/>\n</body>\n</worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let out = horde(&["model", "info", bad.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "nothing on stdout");
    assert!(
        stderr.contains("bad.xml:4: <joint> attribute 'armature': expected 1 number, got \"a b\""),
        "{stderr}"
    );

    let unsupported = dir.join("hfield.xml");
    std::fs::write(
        &unsupported,
        "<mujoco>\n<worldbody>\n<body>\n<geom type=\"hfield\" size=\"1\"/>\n</body>\n</worldbody>\n</mujoco>\n",
    )
    .unwrap();
    let out = horde(&["model", "info", unsupported.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success());
    assert!(
        stderr.contains("hfield.xml:4: <geom> attribute 'type'"),
        "{stderr}"
    );
    assert!(stderr.contains("not supported yet"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();

    let out = horde(&["model", "info", "/nonexistent/horde/model.xml"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/nonexistent/horde/model.xml: cannot read"),
        "{stderr}"
    );
}
