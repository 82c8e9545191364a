//! Named regions of a source file and their fingerprints.
//!
//! A region is the lines between a start marker and an end marker, both
//! comment lines of the file's language:
//!
//! ```text
//! // region: gae            (Rust, C-like: `//`)
//! ...
//! // endregion              (or `// endregion: gae`)
//!
//! # region: name            (TOML, Python, shell: `#`)
//! <!-- region: name -->     (XML, HTML, Markdown)
//! ```
//!
//! The markers are not part of the region. Regions cannot nest, a name is
//! used once per file, every region is closed, and an end marker that
//! names a region must name the open one: each of these is an error naming
//! the file and line. The fingerprint of a region is the SHA-256 of its
//! lines, each ended by `\n` (line endings normalised from `\r\n`).

use sha2::{Digest, Sha256};

/// How a file's comments look, which decides its marker lines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommentStyle {
    /// `// region: NAME` ... `// endregion`
    Slashes,
    /// `# region: NAME` ... `# endregion`
    Hash,
    /// `<!-- region: NAME -->` ... `<!-- endregion -->`
    Xml,
}

impl CommentStyle {
    /// The style of a file, from its extension; `None` for files that cannot
    /// hold regions (they can still be shown whole).
    pub fn for_path(path: &str) -> Option<CommentStyle> {
        match extension(path) {
            "rs" | "c" | "h" | "cc" | "cpp" | "js" | "ts" | "go" => Some(CommentStyle::Slashes),
            "toml" | "py" | "sh" | "yml" | "yaml" => Some(CommentStyle::Hash),
            "xml" | "html" | "md" | "svg" => Some(CommentStyle::Xml),
            _ => None,
        }
    }

    /// The marker a line is, if any: `Ok(Some(Start(name)))`,
    /// `Ok(Some(End(name?)))`, or an error for a marker whose name is not
    /// `[A-Za-z0-9_.-]+`.
    fn marker(self, line: &str) -> Result<Option<Marker>, String> {
        let t = line.trim();
        let inner = match self {
            CommentStyle::Slashes => t.strip_prefix("// "),
            CommentStyle::Hash => t.strip_prefix("# "),
            CommentStyle::Xml => t
                .strip_prefix("<!-- ")
                .and_then(|s| s.strip_suffix("-->"))
                .map(str::trim_end),
        };
        let Some(inner) = inner else {
            return Ok(None);
        };
        if let Some(name) = inner.strip_prefix("region:") {
            return valid_name(name.trim()).map(|n| Some(Marker::Start(n)));
        }
        if inner == "endregion" {
            return Ok(Some(Marker::End(None)));
        }
        if let Some(name) = inner.strip_prefix("endregion:") {
            return valid_name(name.trim()).map(|n| Some(Marker::End(Some(n))));
        }
        Ok(None)
    }
}

fn valid_name(name: &str) -> Result<String, String> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(name.to_string())
    } else {
        Err(format!(
            "region name {name:?} is not made of letters, digits, '_', '-' and '.'"
        ))
    }
}

/// The extension of `path` (after the last `.` of its last component).
pub fn extension(path: &str) -> &str {
    let file = path.rsplit('/').next().unwrap_or(path);
    match file.rfind('.') {
        Some(i) if i > 0 => &file[i + 1..],
        _ => "",
    }
}

enum Marker {
    Start(String),
    End(Option<String>),
}

/// One named region of a file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Region {
    /// the region's name
    pub name: String,
    /// 1-based line of the start marker
    pub start_line: usize,
    /// 1-based line of the end marker
    pub end_line: usize,
    /// the region's lines, each ended by `\n`
    pub text: String,
}

impl Region {
    /// SHA-256 of the region's text, lower-case hex.
    pub fn sha256(&self) -> String {
        sha256_hex(&self.text)
    }
}

/// A malformed marker: `file:line: message`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct MarkerError {
    /// the file, relative to the repository root
    pub file: String,
    /// 1-based line
    pub line: usize,
    /// what is wrong
    pub message: String,
}

/// SHA-256 of `text`, lower-case hex.
pub fn sha256_hex(text: &str) -> String {
    let digest = Sha256::digest(text.as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// `\r\n` to `\n`.
pub fn normalise_newlines(text: &str) -> String {
    text.replace("\r\n", "\n")
}

/// Every region of `text` (the contents of `file`), in order, or every
/// marker error found.
pub fn parse_regions(
    file: &str,
    text: &str,
    style: CommentStyle,
) -> Result<Vec<Region>, Vec<MarkerError>> {
    let mut regions: Vec<Region> = Vec::new();
    let mut errors = Vec::new();
    let mut open: Option<(String, usize, String)> = None;
    let err = |line: usize, message: String| MarkerError {
        file: file.to_string(),
        line,
        message,
    };
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        match style.marker(line) {
            Err(m) => errors.push(err(n, m)),
            Ok(None) => {
                if let Some((_, _, body)) = &mut open {
                    body.push_str(line);
                    body.push('\n');
                }
            }
            Ok(Some(Marker::Start(name))) => {
                if let Some((outer, at, _)) = &open {
                    errors.push(err(
                        n,
                        format!(
                            "region {name:?} starts inside region {outer:?} (opened at line {at}); \
                             regions cannot nest"
                        ),
                    ));
                    continue;
                }
                if let Some(r) = regions.iter().find(|r| r.name == name) {
                    errors.push(err(
                        n,
                        format!(
                            "region {name:?} is defined twice (first at line {})",
                            r.start_line
                        ),
                    ));
                }
                open = Some((name, n, String::new()));
            }
            Ok(Some(Marker::End(name))) => match open.take() {
                None => errors.push(err(n, "endregion without an open region".to_string())),
                Some((open_name, at, body)) => {
                    if let Some(name) = name.filter(|x| *x != open_name) {
                        errors.push(err(
                            n,
                            format!(
                                "endregion names {name:?} but the open region is {open_name:?} \
                                 (opened at line {at})"
                            ),
                        ));
                    }
                    if body.trim().is_empty() {
                        errors.push(err(at, format!("region {open_name:?} is empty")));
                    }
                    regions.push(Region {
                        name: open_name,
                        start_line: at,
                        end_line: n,
                        text: body,
                    });
                }
            },
        }
    }
    if let Some((name, at, _)) = open {
        errors.push(err(
            at,
            format!("region {name:?} is never closed (no endregion before the end of the file)"),
        ));
    }
    if errors.is_empty() {
        Ok(regions)
    } else {
        Err(errors)
    }
}

/// `text` with the indentation common to its non-blank lines removed and
/// blank lines emptied (for display; fingerprints use the source as is).
pub fn dedent(text: &str) -> String {
    let indent = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.len() - l.trim_start_matches(' ').len())
        .min()
        .unwrap_or(0);
    let mut out = String::with_capacity(text.len());
    for l in text.lines() {
        if l.trim().is_empty() {
            out.push('\n');
        } else {
            out.push_str(&l[indent..]);
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rs(lines: &[&str]) -> String {
        lines.iter().map(|l| format!("{l}\n")).collect()
    }

    #[test]
    fn regions_are_the_lines_between_markers() {
        let text = rs(&[
            "fn a() {}",
            "    // region: one",
            "    fn b() {}",
            "",
            "    // endregion",
            "// region: two",
            "const X: u8 = 1;",
            "// endregion: two",
        ]);
        let r = parse_regions("x.rs", &text, CommentStyle::Slashes).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].name, "one");
        assert_eq!((r[0].start_line, r[0].end_line), (2, 5));
        assert_eq!(r[0].text, "    fn b() {}\n\n");
        assert_eq!(r[1].text, "const X: u8 = 1;\n");
        assert_eq!(dedent(&r[0].text), "fn b() {}\n\n");
        // The fingerprint is of the source text, indentation included.
        assert_eq!(r[0].sha256(), sha256_hex("    fn b() {}\n\n"));
        assert_ne!(r[0].sha256(), sha256_hex("fn b() {}\n\n"));
    }

    #[test]
    fn sha256_is_the_standard_one() {
        assert_eq!(
            sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn malformed_markers_are_errors_with_file_and_line() {
        let cases: &[(&[&str], &str, usize)] = &[
            (
                &["// region: a", "x", "// region: b", "y", "// endregion"],
                "cannot nest",
                3,
            ),
            (
                &[
                    "// region: a",
                    "x",
                    "// endregion",
                    "// region: a",
                    "y",
                    "// endregion",
                ],
                "defined twice",
                4,
            ),
            (&["// region: a", "x"], "never closed", 1),
            (&["x", "// endregion"], "without an open region", 2),
            (
                &["// region: a", "x", "// endregion: b"],
                "open region is \"a\"",
                3,
            ),
            (&["// region: a", "", "// endregion"], "is empty", 1),
            (&["// region: a b", "x", "// endregion"], "not made of", 1),
        ];
        for (lines, needle, line) in cases {
            let errs = parse_regions("src/f.rs", &rs(lines), CommentStyle::Slashes).unwrap_err();
            let e = errs
                .iter()
                .find(|e| e.message.contains(needle))
                .unwrap_or_else(|| panic!("{needle}: {errs:?}"));
            assert_eq!(e.line, *line, "{e}");
            assert!(
                e.to_string().starts_with(&format!("src/f.rs:{line}: ")),
                "{e}"
            );
        }
    }

    #[test]
    fn other_comment_styles() {
        let xml = "<a>\n  <!-- region: body -->\n  <b/>\n  <!-- endregion -->\n</a>\n";
        let r = parse_regions("m.xml", xml, CommentStyle::Xml).unwrap();
        assert_eq!(r[0].text, "  <b/>\n");
        let toml = "# region: k\nx = 1\n# endregion\n";
        let r = parse_regions("c.toml", toml, CommentStyle::Hash).unwrap();
        assert_eq!(r[0].text, "x = 1\n");
        assert_eq!(
            CommentStyle::for_path("a/b.rs"),
            Some(CommentStyle::Slashes)
        );
        assert_eq!(CommentStyle::for_path("wallclock.csv"), None);
        assert_eq!(extension("a.b/c"), "");
    }

    #[test]
    fn lookalike_comments_are_not_markers() {
        let text = rs(&[
            "/// // region: doc",
            "// regions: many",
            "// endregions are fine",
            "let s = \"// region: x\";",
        ]);
        assert!(parse_regions("x.rs", &text, CommentStyle::Slashes)
            .unwrap()
            .is_empty());
    }
}
