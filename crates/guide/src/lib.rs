//! horde's guide (`docs/guide/`): Markdown chapters whose code panels are
//! included from the source by named region and whose figures are read from
//! the committed measurement files, never typed by hand.
//!
//! - [`render`] fills every panel with its region's current code, every
//!   figure and table with the value its source holds, and writes at the end
//!   of each chapter a colophon: the SHA-256 fingerprint of every region
//!   shown and the source of every figure. It rewrites only the chapters
//!   that change, atomically (temp file + rename), and writes nothing when
//!   any panel or figure cannot be resolved.
//! - [`check`] does the same in memory and reports every difference: a panel
//!   whose region changed (or that was edited by hand), a missing file or
//!   region, a stale or missing fingerprint, a figure whose source changed
//!   or lost its key, a malformed region marker anywhere in the Rust source
//!   and a region that no chapter shows. Each problem names the chapter, the
//!   panel (its number and `file#region`) and the region.
//!
//! Chapters are `docs/guide/NN-name.md`; `docs/guide/README.md` is the
//! table of contents and must link each chapter. Syntax: [`doc`] (panels,
//! tables, figures, colophon), [`region`] (region markers), [`figure`]
//! (keys and formats). A panel names `FILE#REGION`, or `FILE` alone for a
//! whole file; paths are relative to the repository root.

pub mod doc;
pub mod figure;
pub mod region;

use doc::{BlockKind, Segment};
use figure::{Column, Csv, Format};
use region::{CommentStyle, Region};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// The guide's directory, relative to the repository root.
pub const GUIDE_DIR: &str = "docs/guide";

/// The directories whose Rust files are scanned for region markers.
pub const SCANNED_DIRS: &[&str] = &["crates", "src", "tests"];

/// The command that re-renders the guide, as the messages say it.
pub const RENDER_COMMAND: &str = "cargo run -p horde-guide -- render";

/// One thing wrong with the guide: where (a chapter, or a source file and
/// line) and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// `docs/guide/04-ppo.md`, `docs/guide/04-ppo.md:57` or `crates/ppo/src/gae.rs:12`
    pub place: String,
    /// what is wrong, naming the panel and region where there is one
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.place, self.message)
    }
}

/// Every problem found, one per line.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct Problems(pub Vec<Problem>);

impl fmt::Display for Problems {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

/// A panel's source: a file, and a region in it (`None`: the whole file).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct PanelSpec {
    /// path relative to the repository root
    pub file: String,
    /// region name
    pub region: Option<String>,
}

impl PanelSpec {
    /// Parses `FILE#REGION` or `FILE`.
    pub fn parse(spec: &str) -> Result<PanelSpec, String> {
        let (file, region) = match spec.split_once('#') {
            Some((f, r)) => (f, Some(r.to_string())),
            None => (spec, None),
        };
        check_rel_path(file)?;
        if region.as_deref() == Some("") {
            return Err(format!("panel {spec:?} names an empty region"));
        }
        Ok(PanelSpec {
            file: file.to_string(),
            region,
        })
    }
}

impl fmt::Display for PanelSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.region {
            Some(r) => write!(f, "{}#{r}", self.file),
            None => write!(f, "{} (whole file)", self.file),
        }
    }
}

/// A path inside the repository: relative, `/`-separated, no `..`.
fn check_rel_path(p: &str) -> Result<(), String> {
    let bad = p.is_empty()
        || p.starts_with('/')
        || p.contains('\\')
        || p.split('/').any(|c| c.is_empty() || c == "." || c == "..");
    if bad {
        Err(format!(
            "{p:?} is not a path relative to the repository root (no leading '/', no '.' or '..')"
        ))
    } else {
        Ok(())
    }
}

/// Reads the repository's files, caching them and their regions.
struct Sources<'a> {
    root: &'a Path,
    files: BTreeMap<String, Result<String, String>>,
}

impl<'a> Sources<'a> {
    fn new(root: &'a Path) -> Self {
        Sources {
            root,
            files: BTreeMap::new(),
        }
    }

    fn read(&mut self, rel: &str) -> Result<&str, String> {
        let root = self.root;
        self.files
            .entry(rel.to_string())
            .or_insert_with(|| {
                std::fs::read_to_string(root.join(rel))
                    .map(|t| region::normalise_newlines(&t))
                    .map_err(|e| format!("cannot read {rel}: {e}"))
            })
            .as_deref()
            .map_err(|e| e.clone())
    }

    fn regions(&mut self, rel: &str) -> Result<Vec<Region>, String> {
        let style = CommentStyle::for_path(rel).ok_or_else(|| {
            format!(
                "{rel} cannot hold regions (unknown comment style for .{}); show it whole",
                region::extension(rel)
            )
        })?;
        let text = self.read(rel)?;
        region::parse_regions(rel, text, style).map_err(|errs| {
            let list: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
            format!("malformed region markers: {}", list.join("; "))
        })
    }
}

/// What a panel shows: its code and the fingerprint of that code.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Shown {
    spec: PanelSpec,
    sha256: String,
    body: String,
}

fn language(path: &str) -> &'static str {
    match region::extension(path) {
        "rs" => "rust",
        "toml" => "toml",
        "xml" => "xml",
        "json" => "json",
        "py" => "python",
        "sh" => "sh",
        "csv" => "csv",
        "md" => "markdown",
        _ => "text",
    }
}

/// A panel's body for `code` (the region's text) from `spec`.
fn panel_body(spec: &PanelSpec, code: &str, sha: &str) -> String {
    let shown = region::dedent(code);
    let fence = doc::fence_for(&shown);
    let what = match &spec.region {
        Some(r) => format!("region `{r}`"),
        None => "whole file".to_string(),
    };
    format!(
        "[`{file}`](../../{file}) · {what} · sha256 `{short}…`\n\n{fence}{lang}\n{shown}{fence}\n",
        file = spec.file,
        short = &sha[..12],
        lang = language(&spec.file),
    )
}

fn resolve_panel(src: &mut Sources<'_>, spec: &PanelSpec) -> Result<Shown, String> {
    let (code, sha) = match &spec.region {
        None => {
            let text = src.read(&spec.file)?.to_string();
            if text.trim().is_empty() {
                return Err(format!("{} is empty", spec.file));
            }
            let sha = region::sha256_hex(&text);
            (text, sha)
        }
        Some(name) => {
            let regions = src.regions(&spec.file)?;
            let r = regions.iter().find(|r| &r.name == name).ok_or_else(|| {
                let names: Vec<&str> = regions.iter().map(|r| r.name.as_str()).collect();
                format!(
                    "region {name:?} is missing from {} (its regions: {})",
                    spec.file,
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                )
            })?;
            (r.text.clone(), r.sha256())
        }
    };
    Ok(Shown {
        body: panel_body(spec, &code, &sha),
        spec: spec.clone(),
        sha256: sha,
    })
}

/// A figure's or table's source: a file and a key in it.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Source {
    file: String,
    key: String,
}

fn parse_source(s: &str) -> Result<Source, String> {
    let (file, key) = s.split_once('#').unwrap_or((s, ""));
    check_rel_path(file)?;
    match region::extension(file) {
        "json" | "csv" => Ok(Source {
            file: file.to_string(),
            key: key.to_string(),
        }),
        e => Err(format!(
            "{file}: figures come from .json or .csv measurement files, not .{e}"
        )),
    }
}

/// A figure's value from `FILE#KEY [FORMAT]`.
fn resolve_figure(src: &mut Sources<'_>, spec: &str) -> Result<(Source, String), String> {
    let mut parts = spec.split_whitespace();
    let source = parse_source(parts.next().ok_or("the figure names no source")?)?;
    let format = Format::parse(parts.next().unwrap_or(""))?;
    if let Some(extra) = parts.next() {
        return Err(format!("unexpected {extra:?} after the format"));
    }
    if source.key.is_empty() {
        return Err(format!(
            "{}: the figure names no key (FILE#KEY)",
            source.file
        ));
    }
    let text = src.read(&source.file)?;
    let value = if source.file.ends_with(".csv") {
        let csv = Csv::parse(text).map_err(|e| format!("{}: {e}", source.file))?;
        let cell = csv
            .lookup(&source.key)
            .map_err(|e| format!("{}: {e}", source.file))?;
        if cell.is_empty() {
            return Err(format!("{}#{}: the cell is empty", source.file, source.key));
        }
        format.text(cell)
    } else {
        let json: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| format!("{} is not valid JSON: {e}", source.file))?;
        let v = figure::json_lookup(&json, &source.key)
            .map_err(|e| format!("{}#{}: {e}", source.file, source.key))?;
        format.value(v)
    }
    .map_err(|e| format!("{}#{}: {e}", source.file, source.key))?;
    Ok((source, value))
}

/// A table's body from `FILE[#KEY] [COLUMN[:FORMAT][=HEADER]]...`.
fn resolve_table(src: &mut Sources<'_>, spec: &str) -> Result<(Source, String), String> {
    let mut parts = spec.split_whitespace();
    let source = parse_source(parts.next().ok_or("the table names no source")?)?;
    let mut columns: Vec<Column> = parts.map(Column::parse).collect::<Result<_, _>>()?;
    let text = src.read(&source.file)?;
    let at = |e: String| format!("{}#{}: {e}", source.file, source.key);
    let rows = if source.file.ends_with(".csv") {
        if !source.key.is_empty() {
            return Err(format!(
                "{}: a CSV table takes the whole file (no #KEY)",
                source.file
            ));
        }
        let csv = Csv::parse(text).map_err(|e| format!("{}: {e}", source.file))?;
        if columns.is_empty() {
            columns = csv
                .header
                .iter()
                .map(|h| Column::parse(h))
                .collect::<Result<_, _>>()
                .map_err(at)?;
        }
        figure::csv_table_rows(&csv, &columns).map_err(at)?
    } else {
        if columns.is_empty() {
            return Err(at("a JSON table names its columns".to_string()));
        }
        let json: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| format!("{} is not valid JSON: {e}", source.file))?;
        let v = figure::json_lookup(&json, &source.key).map_err(at)?;
        figure::json_table_rows(v, &columns).map_err(at)?
    };
    Ok((source, figure::markdown_table(&columns, &rows)))
}

/// The colophon of a chapter.
fn colophon(panels: &[Shown], sources: &[(String, Source, String)]) -> String {
    let mut out = String::from(
        "## Colophon\n\n\
         The code on this page is not pasted: each panel is included by region from the \
         source, and the figures are read from the committed measurement files. \
         `horde-guide render` wrote this colophon; the fingerprints are the sha256 of each \
         region shown, and `cargo test --release --workspace` (`crates/guide/tests/drift.rs`) \
         re-checks them: edit a shown region without re-rendering and it fails, naming this \
         chapter, the panel and the region.\n\n",
    );
    if panels.is_empty() {
        out.push_str("No code panels.\n");
    } else {
        out.push_str("| panel | file | region | sha256 |\n|---:|---|---|---|\n");
        for (i, p) in panels.iter().enumerate() {
            out.push_str(&format!(
                "| {} | `{}` | {} | `{}` |\n",
                i + 1,
                p.spec.file,
                p.spec
                    .region
                    .as_deref()
                    .map_or("(whole file)".to_string(), |r| format!("`{r}`")),
                p.sha256
            ));
        }
    }
    if !sources.is_empty() {
        out.push_str("\n| figure | source | key | shown |\n|---|---|---|---|\n");
        for (label, s, shown) in sources {
            let key = if s.key.is_empty() {
                "(whole file)".to_string()
            } else {
                format!("`{}`", s.key)
            };
            out.push_str(&format!(
                "| {label} | `{}` | {key} | {} |\n",
                s.file,
                shown.replace('|', "\\|")
            ));
        }
    }
    out
}

/// The fingerprints a colophon records: panel number to (file, region, sha256).
fn recorded_fingerprints(body: &str) -> BTreeMap<usize, (String, String, String)> {
    let mut out = BTreeMap::new();
    for l in body.lines() {
        let cells: Vec<&str> = l
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells.len() != 4 {
            continue;
        }
        let Ok(n) = cells[0].parse::<usize>() else {
            continue;
        };
        let unquote = |s: &str| s.trim_matches('`').to_string();
        out.insert(n, (unquote(cells[1]), unquote(cells[2]), unquote(cells[3])));
    }
    out
}

/// One chapter, read and resolved against the repository.
struct Chapter {
    /// path relative to the root
    rel: String,
    /// the file as it is
    text: String,
    /// the file as `render` writes it, where it could be resolved
    rendered: Option<String>,
    /// what is wrong (resolution errors and differences)
    problems: Vec<Problem>,
    /// what stops the chapter from being rendered (also in `problems`)
    unresolved: Vec<Problem>,
    /// the panels' sources, for the orphan check
    shown: Vec<PanelSpec>,
    /// files read
    inputs: BTreeSet<String>,
}

fn process_chapter(src: &mut Sources<'_>, rel: &str) -> Chapter {
    let mut ch = Chapter {
        rel: rel.to_string(),
        text: String::new(),
        rendered: None,
        problems: Vec::new(),
        unresolved: Vec::new(),
        shown: Vec::new(),
        inputs: BTreeSet::new(),
    };
    let at = |line: usize| format!("{rel}:{line}");
    let text = match src.read(rel) {
        Ok(t) => t.to_string(),
        Err(e) => {
            ch.unresolved.push(Problem {
                place: rel.to_string(),
                message: e,
            });
            ch.problems = ch.unresolved.clone();
            return ch;
        }
    };
    ch.text = text.clone();
    let segs = match doc::parse(&text) {
        Ok(s) => s,
        Err(errs) => {
            for e in errs {
                ch.unresolved.push(Problem {
                    place: at(e.line),
                    message: e.message,
                });
            }
            ch.problems = ch.unresolved.clone();
            return ch;
        }
    };
    let mut panels: Vec<Shown> = Vec::new();
    let mut npanel = 0usize;
    let mut sources: Vec<(String, Source, String)> = Vec::new();
    let mut out_segs: Vec<Segment> = Vec::new();
    let mut old_colophon: Option<(usize, String)> = None;
    let mut after_colophon = false;
    let (mut nfig, mut ntab) = (0usize, 0usize);
    for seg in segs {
        if old_colophon.is_some() {
            let blank = matches!(&seg, Segment::Text { text, .. } if text.trim().is_empty());
            if !blank {
                after_colophon = true;
            }
        }
        match seg {
            Segment::Text {
                line,
                text,
                fenced: false,
            } => {
                let figs = match doc::figures(&text, line) {
                    Ok(f) => f,
                    Err(errs) => {
                        for e in errs {
                            ch.unresolved.push(Problem {
                                place: at(e.line),
                                message: e.message,
                            });
                        }
                        out_segs.push(Segment::Text {
                            line,
                            text,
                            fenced: false,
                        });
                        continue;
                    }
                };
                let mut values = Vec::new();
                for f in figs {
                    nfig += 1;
                    let label = format!("figure {nfig}");
                    match resolve_figure(src, &f.spec) {
                        Ok((s, v)) => {
                            ch.inputs.insert(s.file.clone());
                            if v != f.shown {
                                ch.problems.push(Problem {
                                    place: at(f.line),
                                    message: format!(
                                        "{label} ({}) shows {:?} but its source says {v:?}; run `{RENDER_COMMAND}`",
                                        f.spec, f.shown
                                    ),
                                });
                            }
                            sources.push((label, s, v.clone()));
                            values.push(v);
                        }
                        Err(e) => {
                            if let Ok(s) =
                                parse_source(f.spec.split_whitespace().next().unwrap_or(""))
                            {
                                ch.inputs.insert(s.file);
                            }
                            ch.unresolved.push(Problem {
                                place: at(f.line),
                                message: format!("{label} ({}): {e}", f.spec),
                            });
                            values.push(f.shown.clone());
                        }
                    }
                }
                let text = doc::replace_figures(&text, &mut values.into_iter());
                out_segs.push(Segment::Text {
                    line,
                    text,
                    fenced: false,
                });
            }
            t @ Segment::Text { .. } => out_segs.push(t),
            Segment::Block {
                kind: BlockKind::Colophon,
                line,
                body,
                ..
            } => {
                if old_colophon.is_some() {
                    ch.problems.push(Problem {
                        place: at(line),
                        message: "a second colophon".to_string(),
                    });
                }
                old_colophon = Some((line, body));
            }
            Segment::Block {
                kind: BlockKind::Panel,
                line,
                spec,
                body,
            } => {
                npanel += 1;
                let n = npanel;
                let parsed = PanelSpec::parse(&spec);
                let res = parsed.clone().and_then(|p| {
                    ch.inputs.insert(p.file.clone());
                    ch.shown.push(p.clone());
                    resolve_panel(src, &p)
                });
                match res {
                    Ok(shown) => {
                        if shown.body != body {
                            ch.problems.push(Problem {
                                place: at(line),
                                message: format!(
                                    "panel {n} ({}) does not match the source: the region changed \
                                     since the guide was rendered, or the panel was edited by hand; \
                                     run `{RENDER_COMMAND}`",
                                    shown.spec
                                ),
                            });
                        }
                        out_segs.push(Segment::Block {
                            kind: BlockKind::Panel,
                            line,
                            spec,
                            body: shown.body.clone(),
                        });
                        panels.push(shown);
                    }
                    Err(e) => {
                        let what = parsed.map_or(spec.clone(), |p| p.to_string());
                        ch.unresolved.push(Problem {
                            place: at(line),
                            message: format!("panel {n} ({what}): {e}"),
                        });
                        out_segs.push(Segment::Block {
                            kind: BlockKind::Panel,
                            line,
                            spec,
                            body,
                        });
                    }
                }
            }
            Segment::Block {
                kind: BlockKind::Table,
                line,
                spec,
                body,
            } => {
                ntab += 1;
                let label = format!("table {ntab}");
                match resolve_table(src, &spec) {
                    Ok((s, table)) => {
                        ch.inputs.insert(s.file.clone());
                        if table != body {
                            ch.problems.push(Problem {
                                place: at(line),
                                message: format!(
                                    "{label} ({spec}) differs from its source; run `{RENDER_COMMAND}`"
                                ),
                            });
                        }
                        sources.push((label, s, "table".to_string()));
                        out_segs.push(Segment::Block {
                            kind: BlockKind::Table,
                            line,
                            spec,
                            body: table,
                        });
                    }
                    Err(e) => {
                        ch.unresolved.push(Problem {
                            place: at(line),
                            message: format!("{label} ({spec}): {e}"),
                        });
                        out_segs.push(Segment::Block {
                            kind: BlockKind::Table,
                            line,
                            spec,
                            body,
                        });
                    }
                }
            }
        }
    }
    if !ch.unresolved.is_empty() {
        ch.problems.extend(ch.unresolved.iter().cloned());
        return ch;
    }
    // The colophon goes last, after the prose's trailing blank lines are
    // trimmed to one.
    let mut rendered = doc::write(&out_segs);
    while rendered.ends_with("\n\n") {
        rendered.pop();
    }
    let expected = colophon(&panels, &sources);
    rendered.push('\n');
    rendered.push_str(&doc::write(&[Segment::Block {
        kind: BlockKind::Colophon,
        line: 0,
        spec: String::new(),
        body: expected.clone(),
    }]));
    match &old_colophon {
        None => ch.problems.push(Problem {
            place: rel.to_string(),
            message: format!("the chapter has no colophon; run `{RENDER_COMMAND}`"),
        }),
        Some((line, body)) => {
            let recorded = recorded_fingerprints(body);
            for (i, p) in panels.iter().enumerate() {
                let n = i + 1;
                let region = p.spec.region.clone().unwrap_or("(whole file)".to_string());
                match recorded.get(&n) {
                    None => ch.problems.push(Problem {
                        place: at(*line),
                        message: format!(
                            "the colophon has no fingerprint for panel {n} ({}); run `{RENDER_COMMAND}`",
                            p.spec
                        ),
                    }),
                    Some((file, reg, sha)) => {
                        if *file != p.spec.file || *reg != region {
                            ch.problems.push(Problem {
                                place: at(*line),
                                message: format!(
                                    "the colophon's panel {n} is {file}#{reg}, the chapter's is {}; run `{RENDER_COMMAND}`",
                                    p.spec
                                ),
                            });
                        } else if *sha != p.sha256 {
                            ch.problems.push(Problem {
                                place: at(*line),
                                message: format!(
                                    "stale fingerprint for panel {n} ({}): the colophon records sha256 {sha}, \
                                     the region's is {}; run `{RENDER_COMMAND}`",
                                    p.spec, p.sha256
                                ),
                            });
                        }
                    }
                }
            }
            if recorded.len() > panels.len() {
                ch.problems.push(Problem {
                    place: at(*line),
                    message: format!(
                        "the colophon lists {} panels, the chapter has {}; run `{RENDER_COMMAND}`",
                        recorded.len(),
                        panels.len()
                    ),
                });
            }
            if after_colophon {
                ch.problems.push(Problem {
                    place: at(*line),
                    message: "the colophon must end the chapter (there is text after it)"
                        .to_string(),
                });
            }
        }
    }
    if ch.problems.is_empty() && rendered != ch.text {
        ch.problems.push(Problem {
            place: rel.to_string(),
            message: format!("the chapter differs from its rendering; run `{RENDER_COMMAND}`"),
        });
    }
    ch.rendered = Some(rendered);
    ch
}

/// The chapters of the guide (`docs/guide/NN-*.md`), sorted.
pub fn chapters(root: &Path) -> Result<Vec<String>, Problems> {
    let dir = root.join(GUIDE_DIR);
    let entries = std::fs::read_dir(&dir).map_err(|e| {
        Problems(vec![Problem {
            place: GUIDE_DIR.to_string(),
            message: format!("cannot read the guide's directory {}: {e}", dir.display()),
        }])
    })?;
    let mut out: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| is_chapter_name(n))
        .map(|n| format!("{GUIDE_DIR}/{n}"))
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(Problems(vec![Problem {
            place: GUIDE_DIR.to_string(),
            message: "no chapters (files named NN-name.md)".to_string(),
        }]));
    }
    Ok(out)
}

fn is_chapter_name(n: &str) -> bool {
    let b = n.as_bytes();
    n.ends_with(".md")
        && b.len() > 6
        && b[0].is_ascii_digit()
        && b[1].is_ascii_digit()
        && b[2] == b'-'
}

/// The Rust files under [`SCANNED_DIRS`] (no `target`, hidden or `data`
/// directories), relative to `root`, sorted.
pub fn scanned_files(root: &Path) -> Vec<String> {
    fn walk(root: &Path, rel: &str, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(root.join(rel)) else {
            return;
        };
        for e in entries.filter_map(|e| e.ok()) {
            let Ok(name) = e.file_name().into_string() else {
                continue;
            };
            let path = format!("{rel}/{name}");
            let Ok(ft) = e.file_type() else { continue };
            if ft.is_dir() {
                if !(name.starts_with('.') || name == "target" || name == "data") {
                    walk(root, &path, out);
                }
            } else if ft.is_file() && name.ends_with(".rs") {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    for d in SCANNED_DIRS {
        walk(root, d, &mut out);
    }
    out.sort();
    out
}

/// The result of processing the whole guide.
struct Run {
    chapters: Vec<Chapter>,
    problems: Vec<Problem>,
    inputs: BTreeSet<String>,
}

fn run(root: &Path) -> Result<Run, Problems> {
    let names = chapters(root)?;
    let mut src = Sources::new(root);
    let chapters: Vec<Chapter> = names.iter().map(|n| process_chapter(&mut src, n)).collect();
    let mut problems = Vec::new();
    let mut inputs: BTreeSet<String> = names.iter().cloned().collect();
    for ch in &chapters {
        inputs.extend(ch.inputs.iter().cloned());
    }
    // The table of contents links every chapter; the README links the guide.
    let index = format!("{GUIDE_DIR}/README.md");
    inputs.insert(index.clone());
    match src.read(&index) {
        Err(e) => problems.push(Problem {
            place: index.clone(),
            message: e,
        }),
        Ok(text) => {
            for n in &names {
                let file = n.rsplit('/').next().unwrap_or(n);
                if !text.contains(&format!("({file})")) {
                    problems.push(Problem {
                        place: index.clone(),
                        message: format!("the table of contents does not link {file}"),
                    });
                }
            }
        }
    }
    inputs.insert("README.md".to_string());
    match src.read("README.md") {
        Err(e) => problems.push(Problem {
            place: "README.md".to_string(),
            message: e,
        }),
        Ok(text) if !text.contains(&format!("({GUIDE_DIR}/")) => problems.push(Problem {
            place: "README.md".to_string(),
            message: format!("README.md does not link the guide ({GUIDE_DIR}/)"),
        }),
        Ok(_) => {}
    }
    // Every region marker in the source is well formed and every region is
    // shown by some chapter.
    let shown: BTreeSet<(String, String)> = chapters
        .iter()
        .flat_map(|c| c.shown.iter())
        .filter_map(|p| p.region.clone().map(|r| (p.file.clone(), r)))
        .collect();
    let mut scanned: BTreeSet<String> = scanned_files(root).into_iter().collect();
    scanned.extend(
        chapters
            .iter()
            .flat_map(|c| c.shown.iter())
            .filter(|p| p.region.is_some())
            .map(|p| p.file.clone()),
    );
    for file in &scanned {
        let Some(style) = CommentStyle::for_path(file) else {
            continue;
        };
        let Ok(text) = src.read(file) else { continue };
        if !(text.contains("region:") || text.contains("endregion")) {
            continue;
        }
        inputs.insert(file.clone());
        match region::parse_regions(file, text, style) {
            Err(errs) => {
                for e in errs {
                    problems.push(Problem {
                        place: format!("{}:{}", e.file, e.line),
                        message: e.message,
                    });
                }
            }
            Ok(regions) => {
                for r in regions {
                    if !shown.contains(&(file.clone(), r.name.clone())) {
                        problems.push(Problem {
                            place: format!("{file}:{}", r.start_line),
                            message: format!(
                                "region {:?} is shown by no chapter (add a panel \
                                 `<!-- panel: {file}#{} -->` or remove the markers)",
                                r.name, r.name
                            ),
                        });
                    }
                }
            }
        }
    }
    Ok(Run {
        chapters,
        problems,
        inputs,
    })
}

// region: check
/// Checks the guide under `root` against the source and the measurement
/// files; `Ok` when every chapter is exactly what [`render`] writes.
pub fn check(root: &Path) -> Result<(), Problems> {
    let r = run(root)?;
    let mut all: Vec<Problem> = r.chapters.into_iter().flat_map(|c| c.problems).collect();
    all.extend(r.problems);
    if all.is_empty() {
        Ok(())
    } else {
        Err(Problems(all))
    }
}
// endregion

/// Renders every chapter under `root` in place; returns the chapters that
/// changed. Writes nothing if any panel, table or figure cannot be
/// resolved, or a marker is malformed (the problems are returned).
/// Orphaned regions do not stop rendering ([`check`] reports them).
pub fn render(root: &Path) -> Result<Vec<String>, Problems> {
    let r = run(root)?;
    let mut unresolved = Vec::new();
    for c in &r.chapters {
        if c.rendered.is_none() {
            unresolved.extend(c.unresolved.iter().cloned());
        }
    }
    if !unresolved.is_empty() {
        return Err(Problems(unresolved));
    }
    let mut changed = Vec::new();
    for c in &r.chapters {
        let new = c.rendered.as_deref().unwrap_or_default();
        if new != c.text {
            write_atomic(&root.join(&c.rel), new).map_err(|e| {
                Problems(vec![Problem {
                    place: c.rel.clone(),
                    message: format!("cannot write: {e}"),
                }])
            })?;
            changed.push(c.rel.clone());
        }
    }
    Ok(changed)
}

/// Every file that [`check`] reads under `root` (relative paths, sorted):
/// the chapters, the index, README.md, the panels' and figures' sources and
/// the Rust files that hold region markers.
pub fn inputs(root: &Path) -> Result<Vec<String>, Problems> {
    Ok(run(root)?.inputs.into_iter().collect())
}

/// Writes `text` to `path` through a temp file in the same directory and a
/// rename, so that a reader sees the old file or the new one.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp: PathBuf = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// The repository root: the nearest directory at or above `start` holding
/// `docs/guide` and a `Cargo.toml`.
pub fn find_root(start: &Path) -> Option<PathBuf> {
    start
        .ancestors()
        .find(|d| d.join(GUIDE_DIR).is_dir() && d.join("Cargo.toml").is_file())
        .map(Path::to_path_buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A throwaway repository under the system temp dir, removed on drop.
    struct TempRepo(PathBuf);

    impl TempRepo {
        fn new(files: &[(&str, &str)]) -> TempRepo {
            use std::sync::atomic::{AtomicUsize, Ordering};
            static N: AtomicUsize = AtomicUsize::new(0);
            let dir = std::env::temp_dir().join(format!(
                "horde-guide-unit-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            let _ = std::fs::remove_dir_all(&dir);
            let t = TempRepo(dir);
            for (p, text) in files {
                t.write(p, text);
            }
            t
        }
        fn write(&self, rel: &str, text: &str) {
            let p = self.0.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        fn read(&self, rel: &str) -> String {
            std::fs::read_to_string(self.0.join(rel)).unwrap()
        }
    }

    impl Drop for TempRepo {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    const SRC: &str = "fn main() {}\n\n// region: add\npub fn add(a: u32, b: u32) -> u32 {\n    a + b\n}\n// endregion\n";

    fn repo() -> TempRepo {
        TempRepo::new(&[
            ("Cargo.toml", "[workspace]\n"),
            ("README.md", "See [the guide](docs/guide/README.md).\n"),
            ("docs/guide/README.md", "1. [One](01-one.md)\n"),
            (
                "docs/guide/01-one.md",
                "# One\n\nThe peak is <!-- figure: docs/m.json#/rows/n=64/rate , -->?<!-- /figure --> steps/s \
                 at <!-- figure: w.csv#tier=cpu/wall_s .1 -->?<!-- /figure --> s.\n\n\
                 <!-- panel: crates/a/src/lib.rs#add -->\n<!-- /panel -->\n\n\
                 <!-- table: docs/m.json#/rows n rate:,=steps/s -->\n<!-- /table -->\n",
            ),
            ("crates/a/src/lib.rs", SRC),
            (
                "docs/m.json",
                r#"{"rows": [{"n": 16, "rate": 1234.6}, {"n": 64, "rate": 543675.49}]}"#,
            ),
            ("w.csv", "tier,device,wall_s\ncpu,\"Xeon, 2 cores\",0.729\ngpu,H100,\n"),
        ])
    }

    #[test]
    fn render_fills_panels_figures_tables_and_colophon_and_is_idempotent() {
        let t = repo();
        assert!(check(&t.0).is_err());
        let changed = render(&t.0).unwrap();
        assert_eq!(changed, vec!["docs/guide/01-one.md"]);
        let ch = t.read("docs/guide/01-one.md");
        assert!(ch.contains("The peak is <!-- figure: docs/m.json#/rows/n=64/rate , -->543,675<!-- /figure --> steps/s at <!-- figure: w.csv#tier=cpu/wall_s .1 -->0.7<!-- /figure --> s."), "{ch}");
        let sha = region::sha256_hex("pub fn add(a: u32, b: u32) -> u32 {\n    a + b\n}\n");
        assert!(ch.contains(&format!(
            "<!-- panel: crates/a/src/lib.rs#add -->\n[`crates/a/src/lib.rs`](../../crates/a/src/lib.rs) · region `add` · sha256 `{}…`\n\n```rust\npub fn add(a: u32, b: u32) -> u32 {{\n    a + b\n}}\n```\n<!-- /panel -->\n",
            &sha[..12]
        )), "{ch}");
        assert!(
            ch.contains("| n | steps/s |\n| --- | ---: |\n| 16 | 1,235 |\n| 64 | 543,675 |\n"),
            "{ch}"
        );
        assert!(
            ch.contains(&format!("| 1 | `crates/a/src/lib.rs` | `add` | `{sha}` |")),
            "{ch}"
        );
        assert!(
            ch.contains("| figure 1 | `docs/m.json` | `/rows/n=64/rate` | 543,675 |"),
            "{ch}"
        );
        assert!(ch.trim_end().ends_with("<!-- /colophon -->"), "{ch}");
        check(&t.0).unwrap();
        assert!(render(&t.0).unwrap().is_empty(), "render is idempotent");
        // No temp files are left behind.
        let left: Vec<_> = std::fs::read_dir(t.0.join(GUIDE_DIR))
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
            .collect();
        assert!(left.is_empty());
    }

    fn problems(t: &TempRepo) -> String {
        check(&t.0).unwrap_err().to_string()
    }

    #[test]
    fn a_changed_region_names_chapter_panel_and_region() {
        let t = repo();
        render(&t.0).unwrap();
        t.write("crates/a/src/lib.rs", &SRC.replace("a + b", "a - b"));
        let p = problems(&t);
        assert!(p.contains("docs/guide/01-one.md:5: panel 1 (crates/a/src/lib.rs#add) does not match the source"), "{p}");
        assert!(
            p.contains("stale fingerprint for panel 1 (crates/a/src/lib.rs#add)"),
            "{p}"
        );
        render(&t.0).unwrap();
        check(&t.0).unwrap();
        // Re-indenting the region changes its fingerprint, not its display.
        t.write(
            "crates/a/src/lib.rs",
            &SRC.replace("    a + b", "     a + b")
                .replace("pub fn", " pub fn")
                .replace("\n}\n//", "\n }\n//"),
        );
        let p = problems(&t);
        assert!(p.contains("stale fingerprint for panel 1"), "{p}");
    }

    #[test]
    fn hand_edits_are_caught() {
        let t = repo();
        render(&t.0).unwrap();
        let ch = t.read("docs/guide/01-one.md");
        t.write(
            "docs/guide/01-one.md",
            &ch.replace("    a + b", "    a + b // pasted"),
        );
        assert!(problems(&t).contains("panel 1 (crates/a/src/lib.rs#add) does not match"));
        t.write(
            "docs/guide/01-one.md",
            &ch.replace("-->543,675<", "-->550,000<"),
        );
        assert!(problems(&t).contains("figure 1 (docs/m.json#/rows/n=64/rate ,) shows \"550,000\" but its source says \"543,675\""));
        t.write(
            "docs/guide/01-one.md",
            &ch.replace("| 16 | 1,235 |\n| 64", "| 16 | 1 |\n| 64"),
        );
        assert!(problems(&t).contains("table 1"));
        let (body, _) = ch.split_once("<!-- colophon -->").unwrap();
        t.write("docs/guide/01-one.md", body);
        assert!(problems(&t).contains("no colophon"));
        t.write("docs/guide/01-one.md", &format!("{ch}\nmore\n"));
        assert!(problems(&t).contains("must end the chapter"));
    }

    #[test]
    fn missing_sources_are_errors_and_render_writes_nothing() {
        let t = repo();
        let before = t.read("docs/guide/01-one.md");
        t.write("crates/a/src/lib.rs", "fn main() {}\n");
        let e = render(&t.0).unwrap_err().to_string();
        assert!(e.contains("docs/guide/01-one.md:5: panel 1 (crates/a/src/lib.rs#add): region \"add\" is missing from crates/a/src/lib.rs (its regions: none)"), "{e}");
        assert_eq!(t.read("docs/guide/01-one.md"), before);
        std::fs::remove_file(t.0.join("crates/a/src/lib.rs")).unwrap();
        let e = render(&t.0).unwrap_err().to_string();
        assert!(
            e.contains("panel 1 (crates/a/src/lib.rs#add): cannot read crates/a/src/lib.rs"),
            "{e}"
        );
        t.write("crates/a/src/lib.rs", SRC);
        t.write("docs/m.json", r#"{"rows": [{"n": 16, "rate": 1}]}"#);
        let e = render(&t.0).unwrap_err().to_string();
        assert!(e.contains("figure 1 (docs/m.json#/rows/n=64/rate ,): docs/m.json#/rows/n=64/rate: no element of /rows has n = 64"), "{e}");
        std::fs::remove_file(t.0.join("w.csv")).unwrap();
        let e = render(&t.0).unwrap_err().to_string();
        assert!(
            e.contains("figure 2 (w.csv#tier=cpu/wall_s .1): cannot read w.csv"),
            "{e}"
        );
        assert_eq!(t.read("docs/guide/01-one.md"), before);
    }

    #[test]
    fn marker_errors_orphans_and_links() {
        let t = repo();
        render(&t.0).unwrap();
        t.write(
            "src/other.rs",
            "// region: lonely\nfn x() {}\n// endregion\n",
        );
        t.write("tests/bad.rs", "// region: open\nfn y() {}\n");
        let p = problems(&t);
        assert!(
            p.contains("src/other.rs:1: region \"lonely\" is shown by no chapter"),
            "{p}"
        );
        assert!(
            p.contains("tests/bad.rs:1: region \"open\" is never closed"),
            "{p}"
        );
        std::fs::remove_file(t.0.join("src/other.rs")).unwrap();
        std::fs::remove_file(t.0.join("tests/bad.rs")).unwrap();
        check(&t.0).unwrap();
        t.write("docs/guide/README.md", "nothing\n");
        assert!(problems(&t).contains("does not link 01-one.md"));
        t.write("docs/guide/README.md", "1. [One](01-one.md)\n");
        t.write("README.md", "no guide\n");
        assert!(problems(&t).contains("README.md does not link the guide"));
        t.write("README.md", "See [the guide](docs/guide/README.md).\n");
        let inputs = inputs(&t.0).unwrap();
        assert_eq!(
            inputs,
            vec![
                "README.md",
                "crates/a/src/lib.rs",
                "docs/guide/01-one.md",
                "docs/guide/README.md",
                "docs/m.json",
                "w.csv"
            ]
        );
    }

    #[test]
    fn specs_stay_inside_the_repository() {
        for bad in ["/etc/passwd", "../x.rs", "a/../b.rs", "a//b.rs", ""] {
            assert!(PanelSpec::parse(bad).is_err(), "{bad}");
        }
        assert!(PanelSpec::parse("a.rs#").is_err());
        assert_eq!(
            PanelSpec::parse("a/b.rs#r").unwrap().to_string(),
            "a/b.rs#r"
        );
        assert_eq!(
            PanelSpec::parse("m.xml").unwrap().to_string(),
            "m.xml (whole file)"
        );
        assert!(parse_source("docs/x.svg#/a").is_err());
    }

    #[test]
    fn whole_file_panels() {
        let t = repo();
        t.write("assets/m.xml", "<mujoco/>\n");
        let ch = t.read("docs/guide/01-one.md");
        t.write(
            "docs/guide/01-one.md",
            &format!("{ch}\n<!-- panel: assets/m.xml -->\n<!-- /panel -->\n"),
        );
        render(&t.0).unwrap();
        let ch = t.read("docs/guide/01-one.md");
        assert!(ch.contains("· whole file · sha256"), "{ch}");
        assert!(ch.contains("```xml\n<mujoco/>\n```"), "{ch}");
        assert!(
            ch.contains(&format!(
                "| 2 | `assets/m.xml` | (whole file) | `{}` |",
                region::sha256_hex("<mujoco/>\n")
            )),
            "{ch}"
        );
        check(&t.0).unwrap();
    }
}
