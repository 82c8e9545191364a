//! The guide's drift check, in the default test suite: the real guide must be
//! exactly what `horde-guide render` writes from the real source and
//! measurement files; and on a temporary copy of the repository, a
//! one-character change to a shown region must fail the check (naming the
//! chapter, the panel and the region) until the guide is re-rendered.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root: two levels above this crate.
fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("the repository root exists")
}

/// A copy of the files the check reads, in a fresh temp directory that is
/// removed on drop.
struct Copy {
    root: PathBuf,
}

impl Copy {
    fn new(name: &str) -> Copy {
        let real = repo_root();
        let root = std::env::temp_dir().join(format!(
            "horde-guide-{name}-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos())
        ));
        let files = horde_guide::inputs(&real).unwrap_or_else(|p| panic!("{p}"));
        for f in files
            .iter()
            .chain(std::iter::once(&"Cargo.toml".to_string()))
        {
            let to = root.join(f);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::copy(real.join(f), &to).unwrap_or_else(|e| panic!("copy {f}: {e}"));
        }
        Copy { root }
    }

    fn read(&self, rel: &str) -> String {
        std::fs::read_to_string(self.root.join(rel)).unwrap()
    }

    fn write(&self, rel: &str, text: &str) {
        std::fs::write(self.root.join(rel), text).unwrap();
    }
}

impl Drop for Copy {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

#[test]
fn the_guide_matches_the_source_and_the_measurements() {
    if let Err(p) = horde_guide::check(&repo_root()) {
        panic!(
            "the guide (docs/guide) is out of date:\n{p}\n\
             re-render it with `{}` and commit the chapters",
            horde_guide::RENDER_COMMAND
        );
    }
}

/// The first panel of the guide that shows a region of a Rust file:
/// (chapter, panel number, file, region).
fn first_rust_region_panel(root: &Path) -> (String, usize, String, String) {
    for ch in horde_guide::chapters(root).unwrap() {
        let text = std::fs::read_to_string(root.join(&ch)).unwrap();
        let mut n = 0;
        for l in text.lines() {
            if let Some(spec) = l
                .strip_prefix("<!-- panel: ")
                .and_then(|s| s.strip_suffix(" -->"))
            {
                n += 1;
                if let Some((file, region)) = spec.split_once('#') {
                    if file.ends_with(".rs") {
                        return (ch, n, file.to_string(), region.to_string());
                    }
                }
            }
        }
    }
    panic!("no chapter shows a region of a Rust file");
}

#[test]
fn a_one_character_change_to_a_shown_region_fails_until_rendered() {
    let real = repo_root();
    let copy = Copy::new("drift");
    horde_guide::check(&copy.root).unwrap_or_else(|p| panic!("the copy starts clean:\n{p}"));
    let (chapter, panel, file, region) = first_rust_region_panel(&copy.root);

    // Change one character inside the region (not in its markers).
    let src = copy.read(&file);
    let start = src
        .find(&format!("// region: {region}\n"))
        .expect("the region's start marker");
    let body = start + src[start..].find('\n').unwrap() + 1;
    let end = body + src[body..].find("// endregion").unwrap();
    let at = body
        + src[body..end]
            .find(|c: char| c.is_ascii_alphabetic())
            .expect("a letter in the region");
    let old = src.as_bytes()[at] as char;
    let new = if old == 'x' { 'y' } else { 'x' };
    let mut changed = src.clone();
    changed.replace_range(at..at + 1, &new.to_string());
    assert_eq!(changed.len(), src.len());
    copy.write(&file, &changed);

    let problems = horde_guide::check(&copy.root)
        .expect_err("a changed region must fail the check")
        .to_string();
    let panel_named = format!("panel {panel} ({file}#{region})");
    assert!(
        problems.contains(&chapter),
        "names the chapter {chapter}: {problems}"
    );
    assert!(
        problems.contains(&format!("{panel_named} does not match the source")),
        "names the panel and region: {problems}"
    );
    assert!(
        problems.contains(&format!("stale fingerprint for {panel_named}")),
        "names the stale fingerprint: {problems}"
    );

    // The binary says the same and exits non-zero.
    let out = Command::new(env!("CARGO_BIN_EXE_horde-guide"))
        .args(["check", "--root"])
        .arg(&copy.root)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&chapter) && stderr.contains(&panel_named),
        "{stderr}"
    );

    // Re-rendering brings the guide back in line, and only that chapter changes.
    let changed_chapters = horde_guide::render(&copy.root).unwrap_or_else(|p| panic!("{p}"));
    assert!(changed_chapters.contains(&chapter), "{changed_chapters:?}");
    horde_guide::check(&copy.root).unwrap_or_else(|p| panic!("after render:\n{p}"));
    let rendered = copy.read(&chapter);
    assert!(
        rendered.contains(&horde_guide::region::sha256_hex(&region_text(
            &changed, &region
        ))),
        "the colophon records the new fingerprint"
    );

    // The real tree was not touched.
    assert_eq!(std::fs::read_to_string(real.join(&file)).unwrap(), src);
}

fn region_text(src: &str, name: &str) -> String {
    let regions =
        horde_guide::region::parse_regions("x.rs", src, horde_guide::region::CommentStyle::Slashes)
            .unwrap();
    regions.into_iter().find(|r| r.name == name).unwrap().text
}

#[test]
fn a_missing_region_or_figure_source_fails_and_render_writes_nothing() {
    let copy = Copy::new("missing");
    let (chapter, panel, file, region) = first_rust_region_panel(&copy.root);
    let before = copy.read(&chapter);

    // Remove the region's markers: the panel's region is missing.
    let src = copy.read(&file);
    let mut lines: Vec<&str> = src.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.trim() == format!("// region: {region}"))
        .unwrap();
    let end = start
        + lines[start..]
            .iter()
            .position(|l| l.trim() == "// endregion")
            .unwrap();
    lines.remove(end);
    lines.remove(start);
    let unmarked: String = lines.iter().map(|l| format!("{l}\n")).collect();
    copy.write(&file, &unmarked);
    let e = horde_guide::render(&copy.root)
        .expect_err("render refuses a missing region")
        .to_string();
    assert!(
        e.contains(&format!(
            "panel {panel} ({file}#{region}): region \"{region}\" is missing from {file}"
        )),
        "{e}"
    );
    assert!(e.contains(&chapter), "{e}");
    assert_eq!(copy.read(&chapter), before, "render wrote nothing");
    copy.write(&file, &src);
    horde_guide::check(&copy.root).unwrap_or_else(|p| panic!("{p}"));

    // A measurement file without the key a figure reads.
    let sweep = copy.read("docs/sweep.json");
    copy.write("docs/sweep.json", &sweep.replace("\"peak\"", "\"summit\""));
    let e = horde_guide::render(&copy.root)
        .expect_err("render refuses a missing key")
        .to_string();
    assert!(e.contains("docs/sweep.json#/analysis/peak"), "{e}");
    assert!(e.contains("has no key \"peak\""), "{e}");
    // And without the file at all.
    std::fs::remove_file(copy.root.join("docs/sweep.json")).unwrap();
    let e = horde_guide::check(&copy.root).unwrap_err().to_string();
    assert!(e.contains("cannot read docs/sweep.json"), "{e}");
    assert_eq!(copy.read(&chapter), before);
}
