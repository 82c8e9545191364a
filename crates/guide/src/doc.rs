//! A chapter as a sequence of segments: prose, code panels, tables and the
//! colophon, with the figures inside the prose.
//!
//! The markers are HTML comments, which Markdown hosts do not show:
//!
//! ```text
//! <!-- panel: crates/ppo/src/gae.rs#gae -->      a whole line; then the
//! ...written by `horde-guide render`...          caption and the fenced
//! <!-- /panel -->                                code of the region
//!
//! <!-- table: docs/sweep.json#/rows num_envs env_steps_per_sec:, -->
//! ...a Markdown table...
//! <!-- /table -->
//!
//! text <!-- figure: docs/sweep.json#/analysis/peak/num_envs -->256<!-- /figure --> text
//!
//! <!-- colophon -->                              the end of every chapter
//! ...
//! <!-- /colophon -->
//! ```
//!
//! Markers inside fenced code blocks of the prose are text (so a chapter can
//! show them). A panel, table or colophon that is not closed, a closing
//! marker without an opening one and a marker inside a block are errors
//! naming the line.

/// What a block marker opens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockKind {
    /// `<!-- panel: SPEC -->`
    Panel,
    /// `<!-- table: SPEC -->`
    Table,
    /// `<!-- colophon -->`
    Colophon,
}

impl BlockKind {
    /// The word of the marker.
    pub fn word(self) -> &'static str {
        match self {
            BlockKind::Panel => "panel",
            BlockKind::Table => "table",
            BlockKind::Colophon => "colophon",
        }
    }
}

/// One piece of a chapter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    /// Prose lines (each ended by `\n`); `fenced` for the lines of a fenced
    /// code block and its fences, where figures are not read.
    Text {
        /// 1-based line of the first line
        line: usize,
        /// the lines
        text: String,
        /// inside a fenced code block
        fenced: bool,
    },
    /// A block written by the renderer.
    Block {
        /// panel, table or colophon
        kind: BlockKind,
        /// 1-based line of the opening marker
        line: usize,
        /// what the marker names (empty for the colophon)
        spec: String,
        /// the lines between the markers
        body: String,
    },
}

/// A figure inside prose: `<!-- figure: SPEC -->VALUE<!-- /figure -->`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Figure {
    /// 1-based line
    pub line: usize,
    /// what the marker names
    pub spec: String,
    /// the value shown
    pub shown: String,
}

const FIG_OPEN: &str = "<!-- figure:";
const FIG_CLOSE: &str = "<!-- /figure -->";

/// An error in a chapter's markers: its line and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyntaxError {
    /// 1-based line
    pub line: usize,
    /// what is wrong
    pub message: String,
}

fn open_marker(line: &str) -> Option<(BlockKind, String)> {
    let t = line.trim_end();
    let inner = t.strip_prefix("<!-- ")?.strip_suffix(" -->")?;
    if inner == "colophon" {
        return Some((BlockKind::Colophon, String::new()));
    }
    for kind in [BlockKind::Panel, BlockKind::Table] {
        if let Some(spec) = inner
            .strip_prefix(kind.word())
            .and_then(|s| s.strip_prefix(':'))
        {
            return Some((kind, spec.trim().to_string()));
        }
    }
    None
}

fn close_marker(line: &str) -> Option<BlockKind> {
    let t = line.trim_end();
    [BlockKind::Panel, BlockKind::Table, BlockKind::Colophon]
        .into_iter()
        .find(|k| t == format!("<!-- /{} -->", k.word()))
}

/// The fence a line opens or closes (its character and length), if any.
fn fence(line: &str) -> Option<(char, usize)> {
    let t = line.trim_start();
    if line.len() - t.len() > 3 {
        return None;
    }
    let c = t.chars().next()?;
    if c != '`' && c != '~' {
        return None;
    }
    let n = t.chars().take_while(|&x| x == c).count();
    (n >= 3).then_some((c, n))
}

/// Splits a chapter into segments (every line in exactly one).
pub fn parse(text: &str) -> Result<Vec<Segment>, Vec<SyntaxError>> {
    let mut segs: Vec<Segment> = Vec::new();
    let mut errors = Vec::new();
    let mut fence_open: Option<(char, usize)> = None;
    let mut block: Option<(BlockKind, usize, String, String)> = None;
    let push_text = |segs: &mut Vec<Segment>, n: usize, l: &str, fenced: bool| {
        if let Some(Segment::Text {
            text, fenced: f, ..
        }) = segs.last_mut()
        {
            if *f == fenced {
                text.push_str(l);
                text.push('\n');
                return;
            }
        }
        segs.push(Segment::Text {
            line: n,
            text: format!("{l}\n"),
            fenced,
        });
    };
    for (i, l) in text.lines().enumerate() {
        let n = i + 1;
        if let Some((kind, at, spec, body)) = &mut block {
            if let Some(k) = close_marker(l) {
                if k != *kind {
                    errors.push(SyntaxError {
                        line: n,
                        message: format!(
                            "<!-- /{} --> inside the {} opened at line {at}",
                            k.word(),
                            kind.word()
                        ),
                    });
                    continue;
                }
                segs.push(Segment::Block {
                    kind: *kind,
                    line: *at,
                    spec: std::mem::take(spec),
                    body: std::mem::take(body),
                });
                block = None;
            } else if let Some((k, _)) = open_marker(l) {
                errors.push(SyntaxError {
                    line: n,
                    message: format!(
                        "a {} marker inside the {} opened at line {at} (is its closing marker missing?)",
                        k.word(),
                        kind.word()
                    ),
                });
            } else {
                body.push_str(l);
                body.push('\n');
            }
            continue;
        }
        if let Some((c, len)) = fence_open {
            push_text(&mut segs, n, l, true);
            if fence(l).is_some_and(|(c2, len2)| c2 == c && len2 >= len)
                && l.trim().chars().all(|x| x == c)
            {
                fence_open = None;
            }
            continue;
        }
        if let Some(f) = fence(l) {
            fence_open = Some(f);
            push_text(&mut segs, n, l, true);
        } else if let Some((kind, spec)) = open_marker(l) {
            block = Some((kind, n, spec, String::new()));
        } else if let Some(k) = close_marker(l) {
            errors.push(SyntaxError {
                line: n,
                message: format!("<!-- /{} --> without an opening marker", k.word()),
            });
        } else {
            push_text(&mut segs, n, l, false);
        }
    }
    if let Some((kind, at, _, _)) = block {
        errors.push(SyntaxError {
            line: at,
            message: format!(
                "the {} opened here is never closed (no <!-- /{} -->)",
                kind.word(),
                kind.word()
            ),
        });
    }
    if errors.is_empty() {
        Ok(segs)
    } else {
        Err(errors)
    }
}

/// The figures of a prose text starting at line `first_line`.
pub fn figures(text: &str, first_line: usize) -> Result<Vec<Figure>, Vec<SyntaxError>> {
    let mut out = Vec::new();
    let mut errors = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let n = first_line + i;
        let mut rest = l;
        while let Some(p) = rest.find(FIG_OPEN) {
            let after = &rest[p + FIG_OPEN.len()..];
            let Some(e) = after.find("-->") else {
                errors.push(SyntaxError {
                    line: n,
                    message: "a figure marker without its closing -->".to_string(),
                });
                break;
            };
            let spec = after[..e].trim().to_string();
            let value_start = &after[e + 3..];
            let Some(c) = value_start.find(FIG_CLOSE) else {
                errors.push(SyntaxError {
                    line: n,
                    message: format!("figure {spec:?} has no {FIG_CLOSE} on its line"),
                });
                break;
            };
            out.push(Figure {
                line: n,
                spec,
                shown: value_start[..c].to_string(),
            });
            rest = &value_start[c + FIG_CLOSE.len()..];
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

/// `text` with the values of its figures replaced, in order, by `values`.
pub fn replace_figures(text: &str, values: &mut impl Iterator<Item = String>) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(p) = rest.find(FIG_OPEN) {
        let after = &rest[p..];
        let (Some(e), Some(c)) = (after.find("-->"), after.find(FIG_CLOSE)) else {
            break;
        };
        if c < e {
            break;
        }
        out.push_str(&rest[..p]);
        out.push_str(&after[..e + 3]);
        match values.next() {
            Some(v) => out.push_str(&v),
            None => out.push_str(&after[e + 3..c]),
        }
        out.push_str(FIG_CLOSE);
        rest = &after[c + FIG_CLOSE.len()..];
    }
    out.push_str(rest);
    out
}

/// A chapter written back from segments.
pub fn write(segs: &[Segment]) -> String {
    let mut out = String::new();
    for s in segs {
        match s {
            Segment::Text { text, .. } => out.push_str(text),
            Segment::Block {
                kind, spec, body, ..
            } => {
                if *kind == BlockKind::Colophon {
                    out.push_str("<!-- colophon -->\n");
                } else {
                    out.push_str(&format!("<!-- {}: {spec} -->\n", kind.word()));
                }
                out.push_str(body);
                out.push_str(&format!("<!-- /{} -->\n", kind.word()));
            }
        }
    }
    out
}

/// A code fence longer than any run of backticks in `code` (at least 3).
pub fn fence_for(code: &str) -> String {
    let mut longest = 0;
    let mut run = 0;
    for c in code.chars() {
        if c == '`' {
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    "`".repeat((longest + 1).max(3))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHAPTER: &str = "# T\n\
        A <!-- figure: a.json#/x -->1<!-- /figure --> and <!-- figure: b.csv#k=v/c .1 -->2.0<!-- /figure -->.\n\
        \n\
        <!-- panel: src/a.rs#one -->\n\
        old\n\
        <!-- /panel -->\n\
        ```text\n\
        <!-- panel: not/a.rs#panel -->\n\
        <!-- figure: not.json#/a -->x<!-- /figure -->\n\
        ```\n\
        <!-- table: t.csv -->\n\
        | a |\n\
        <!-- /table -->\n\
        <!-- colophon -->\n\
        c\n\
        <!-- /colophon -->\n";

    #[test]
    fn segments_round_trip() {
        let segs = parse(CHAPTER).unwrap();
        assert_eq!(write(&segs), CHAPTER);
        let blocks: Vec<(BlockKind, usize, &str)> = segs
            .iter()
            .filter_map(|s| match s {
                Segment::Block {
                    kind, line, spec, ..
                } => Some((*kind, *line, spec.as_str())),
                _ => None,
            })
            .collect();
        assert_eq!(
            blocks,
            vec![
                (BlockKind::Panel, 4, "src/a.rs#one"),
                (BlockKind::Table, 11, "t.csv"),
                (BlockKind::Colophon, 14, ""),
            ]
        );
        // The fenced lines are text, markers and all.
        assert!(segs.iter().any(|s| matches!(
            s,
            Segment::Text { fenced: true, text, line: 7 } if text.contains("not/a.rs")
        )));
    }

    #[test]
    fn figures_are_found_and_replaced() {
        let line = "A <!-- figure: a.json#/x -->1<!-- /figure --> and <!-- figure: b.csv#k=v/c .1 -->2.0<!-- /figure -->.\n";
        let f = figures(line, 2).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(
            (f[0].line, f[0].spec.as_str(), f[0].shown.as_str()),
            (2, "a.json#/x", "1")
        );
        assert_eq!(
            (f[1].spec.as_str(), f[1].shown.as_str()),
            ("b.csv#k=v/c .1", "2.0")
        );
        let mut vals = vec!["10".to_string(), "20.5".to_string()].into_iter();
        assert_eq!(
            replace_figures(line, &mut vals),
            "A <!-- figure: a.json#/x -->10<!-- /figure --> and <!-- figure: b.csv#k=v/c .1 -->20.5<!-- /figure -->.\n"
        );
        assert!(figures("x <!-- figure: a.json#/x -->1\n", 1).is_err());
        assert!(figures("x <!-- figure: a.json#/x\n", 1).is_err());
    }

    #[test]
    fn unbalanced_markers_are_errors_with_lines() {
        let e = parse("a\n<!-- panel: x.rs#a -->\nb\n").unwrap_err();
        assert_eq!(e[0].line, 2);
        assert!(e[0].message.contains("never closed"), "{e:?}");
        let e = parse("a\n<!-- /panel -->\n").unwrap_err();
        assert!(e[0].message.contains("without an opening"), "{e:?}");
        let e =
            parse("<!-- panel: x.rs#a -->\n<!-- panel: y.rs#b -->\n<!-- /panel -->\n").unwrap_err();
        assert!(
            e[0].message.contains("inside the panel opened at line 1"),
            "{e:?}"
        );
        let e = parse("<!-- table: x.csv -->\n<!-- /panel -->\n<!-- /table -->\n").unwrap_err();
        assert_eq!(e[0].line, 2);
    }

    #[test]
    fn fences() {
        assert_eq!(fence_for("let a = 1;"), "```");
        assert_eq!(fence_for("/// ```\n/// x\n/// ```"), "````");
        // A longer fence is closed only by a fence at least as long.
        let t = "````\n```\n<!-- panel: a.rs#b -->\n````\nafter\n";
        let segs = parse(t).unwrap();
        assert_eq!(segs.len(), 2);
        assert_eq!(
            segs[1],
            Segment::Text {
                line: 5,
                text: "after\n".into(),
                fenced: false
            }
        );
    }
}
