//! `wallclock.csv`: the measured end-to-end wall-clock of training runs, one
//! row per tier (machine class) and run.
//!
//! Columns: `tier,device,run,wall_s,status,measured_at,horde_version`. `run`
//! is what was measured: [`DEFAULT_RUN`] for `horde train` with its defaults
//! (cartpole), else the arguments given to `horde train` (`--task hopper
//! --config configs/hopper.toml`); a file without the column (written before
//! it existed) holds default runs. A row is either `measured` (with `wall_s`
//! and `measured_at`) or `pending` (with `wall_s` empty: pending tiers are
//! never estimated). Updating one row keeps every other row exactly as it
//! was. Writes are atomic.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The `run` of the default training run (`horde train` without arguments).
pub const DEFAULT_RUN: &str = "default";

/// The CSV header, in column order.
pub const HEADER: [&str; 7] = [
    "tier",
    "device",
    "run",
    "wall_s",
    "status",
    "measured_at",
    "horde_version",
];

/// Errors reading, validating or writing the wall-clock table.
#[derive(Debug, thiserror::Error)]
pub enum WallclockError {
    /// File system error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (part of the message, not a chained source, so it is
        /// printed once).
        cause: std::io::Error,
    },
    /// Malformed CSV.
    #[error("line {line}: {msg}")]
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A row that breaks the rules (e.g. a pending row with a number).
    #[error("tier {tier:?}: {msg}")]
    InvalidRow {
        /// The tier.
        tier: String,
        /// What is wrong.
        msg: String,
    },
    /// An error about the table in a file, naming the file once.
    #[error("{path}: {cause}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        cause: Box<WallclockError>,
    },
    /// A marker missing from a document being spliced.
    #[error("marker {0:?} not found (or out of order) in the document")]
    MissingMarker(String),
}

/// Whether a tier has been measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Measured on real hardware.
    Measured,
    /// Not yet measured; no number is given.
    Pending,
}

impl Status {
    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Measured => "measured",
            Status::Pending => "pending",
        }
    }
}

/// One tier's row.
#[derive(Debug, Clone, PartialEq)]
pub struct WallclockRow {
    /// Tier id, e.g. `cpu-local` or `gpu-h100`.
    pub tier: String,
    /// Human description of the device.
    pub device: String,
    /// What was measured: [`DEFAULT_RUN`] or the `horde train` arguments.
    pub run: String,
    /// Seconds end to end (`None` exactly when pending).
    pub wall_s: Option<f64>,
    /// Measured or pending.
    pub status: Status,
    /// UTC timestamp of the measurement (empty when pending).
    pub measured_at: String,
    /// horde version that measured it (empty when pending).
    pub horde_version: String,
}

impl WallclockRow {
    /// A measured row.
    pub fn measured(
        tier: &str,
        device: &str,
        run: &str,
        wall_s: f64,
        measured_at: &str,
        horde_version: &str,
    ) -> WallclockRow {
        WallclockRow {
            tier: tier.into(),
            device: device.into(),
            run: run.into(),
            wall_s: Some(wall_s),
            status: Status::Measured,
            measured_at: measured_at.into(),
            horde_version: horde_version.into(),
        }
    }

    /// A pending row of the default run: no number, never estimated.
    pub fn pending(tier: &str, device: &str) -> WallclockRow {
        WallclockRow {
            tier: tier.into(),
            device: device.into(),
            run: DEFAULT_RUN.into(),
            wall_s: None,
            status: Status::Pending,
            measured_at: String::new(),
            horde_version: String::new(),
        }
    }

    /// Checks the row's rules.
    pub fn validate(&self) -> Result<(), WallclockError> {
        let bad = |msg: &str| {
            Err(WallclockError::InvalidRow {
                tier: self.tier.clone(),
                msg: msg.into(),
            })
        };
        if self.tier.trim().is_empty() {
            return bad("the tier name is empty");
        }
        if self.run.trim().is_empty() {
            return bad("the run is empty (the default run is \"default\")");
        }
        match self.status {
            Status::Measured => match self.wall_s {
                Some(w) if w.is_finite() && w > 0.0 => {}
                _ => return bad("a measured row needs a positive wall_s"),
            },
            Status::Pending => {
                if self.wall_s.is_some() {
                    return bad(
                        "a pending row must leave wall_s empty (pending tiers are never estimated)",
                    );
                }
            }
        }
        if self.status == Status::Measured && self.measured_at.trim().is_empty() {
            return bad("a measured row needs measured_at");
        }
        Ok(())
    }
}

/// The whole table, rows in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WallclockTable {
    /// The rows.
    pub rows: Vec<WallclockRow>,
}

fn split_csv_line(line: &str, lineno: usize) -> Result<Vec<String>, WallclockError> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut at_start = true;
    while let Some(c) = chars.next() {
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cur.push('"');
                } else {
                    quoted = false;
                    if !matches!(chars.peek(), None | Some(',')) {
                        return Err(WallclockError::Parse {
                            line: lineno,
                            msg: "text after a closing quote".into(),
                        });
                    }
                }
            } else {
                cur.push(c);
            }
        } else if c == ',' {
            fields.push(std::mem::take(&mut cur));
            at_start = true;
            continue;
        } else if c == '"' && at_start {
            quoted = true;
        } else {
            cur.push(c);
        }
        at_start = false;
    }
    if quoted {
        return Err(WallclockError::Parse {
            line: lineno,
            msg: "unterminated quote".into(),
        });
    }
    fields.push(cur);
    Ok(fields)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

impl WallclockTable {
    /// Parses CSV text (header required, columns in any order; `run` may be
    /// missing: every row is then a default run).
    pub fn parse(text: &str) -> Result<WallclockTable, WallclockError> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((hl, header)) = lines.next() else {
            return Err(WallclockError::Parse {
                line: 1,
                msg: format!("empty file, expected the header {}", HEADER.join(",")),
            });
        };
        let cols = split_csv_line(header.trim_start_matches('\u{feff}'), hl + 1)?;
        let mut idx = [None; 7];
        for (k, name) in HEADER.iter().enumerate() {
            idx[k] = cols.iter().position(|c| c.trim() == *name);
            if idx[k].is_some() || *name == "run" {
                continue;
            }
            return Err({
                WallclockError::Parse {
                    line: hl + 1,
                    msg: format!(
                        "missing column {name:?} (header must name {})",
                        HEADER.join(",")
                    ),
                }
            });
        }
        let mut table = WallclockTable::default();
        for (i, line) in lines {
            let f = split_csv_line(line, i + 1)?;
            if f.len() != cols.len() {
                return Err(WallclockError::Parse {
                    line: i + 1,
                    msg: format!("{} fields, expected {}", f.len(), cols.len()),
                });
            }
            let get = |k: usize| idx[k].map_or_else(String::new, |i| f[i].trim().to_string());
            let status = match get(4).as_str() {
                "measured" => Status::Measured,
                "pending" => Status::Pending,
                other => {
                    return Err(WallclockError::Parse {
                        line: i + 1,
                        msg: format!("status {other:?} is neither \"measured\" nor \"pending\""),
                    })
                }
            };
            let w = get(3);
            let wall_s = if w.is_empty() {
                None
            } else {
                Some(w.parse::<f64>().map_err(|_| WallclockError::Parse {
                    line: i + 1,
                    msg: format!("wall_s {w:?} is not a number"),
                })?)
            };
            let run = match idx[2] {
                Some(_) => get(2),
                None => DEFAULT_RUN.to_string(),
            };
            let row = WallclockRow {
                tier: get(0),
                device: get(1),
                run,
                wall_s,
                status,
                measured_at: get(5),
                horde_version: get(6),
            };
            row.validate().map_err(|e| WallclockError::Parse {
                line: i + 1,
                msg: e.to_string(),
            })?;
            if table.get(&row.tier, &row.run).is_some() {
                return Err(WallclockError::Parse {
                    line: i + 1,
                    msg: format!("tier {:?} run {:?} appears twice", row.tier, row.run),
                });
            }
            table.rows.push(row);
        }
        Ok(table)
    }

    /// Reads a table file.
    pub fn read(path: &Path) -> Result<WallclockTable, WallclockError> {
        let text = std::fs::read_to_string(path).map_err(|cause| WallclockError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        WallclockTable::parse(&text).map_err(|cause| WallclockError::InFile {
            path: path.to_path_buf(),
            cause: Box::new(cause),
        })
    }

    /// Reads a table file, or returns an empty table when it does not exist.
    pub fn read_or_empty(path: &Path) -> Result<WallclockTable, WallclockError> {
        if path.exists() {
            WallclockTable::read(path)
        } else {
            Ok(WallclockTable::default())
        }
    }

    /// The row of `tier` and `run`, if any.
    pub fn get(&self, tier: &str, run: &str) -> Option<&WallclockRow> {
        self.rows.iter().find(|r| r.tier == tier && r.run == run)
    }

    /// Replaces the row of `row.tier` and `row.run` in place, or appends it.
    /// Other rows are untouched.
    pub fn upsert(&mut self, row: WallclockRow) -> Result<(), WallclockError> {
        row.validate()?;
        match self
            .rows
            .iter_mut()
            .find(|r| r.tier == row.tier && r.run == row.run)
        {
            Some(r) => *r = row,
            None => self.rows.push(row),
        }
        Ok(())
    }

    /// Adds a pending default-run row for `tier` unless the tier already has
    /// one (a measured tier is never demoted).
    pub fn ensure_pending(&mut self, tier: &str, device: &str) {
        if self.get(tier, DEFAULT_RUN).is_none() {
            self.rows.push(WallclockRow::pending(tier, device));
        }
    }

    /// The CSV text (header + rows, `\n` line ends).
    pub fn to_csv(&self) -> String {
        let mut o = HEADER.join(",");
        o.push('\n');
        for r in &self.rows {
            let fields = [
                csv_field(&r.tier),
                csv_field(&r.device),
                csv_field(&r.run),
                r.wall_s.map(|w| format!("{w:.3}")).unwrap_or_default(),
                r.status.as_str().to_string(),
                csv_field(&r.measured_at),
                csv_field(&r.horde_version),
            ];
            o.push_str(&fields.join(","));
            o.push('\n');
        }
        o
    }

    /// Writes the CSV atomically.
    pub fn write(&self, path: &Path) -> Result<(), WallclockError> {
        crate::write_atomic(path, self.to_csv().as_bytes()).map_err(|cause| WallclockError::Io {
            path: path.to_path_buf(),
            cause,
        })
    }

    /// The table as Markdown (for the README).
    pub fn to_markdown(&self) -> String {
        let mut o = String::from("| tier | device | run | wall-clock | status | measured at | horde |\n|---|---|---|---:|---|---|---|\n");
        for r in &self.rows {
            let wall = match r.wall_s {
                Some(w) if w >= 60.0 => format!("{w:.1} s ({:.2} min)", w / 60.0),
                Some(w) => format!("{w:.1} s"),
                None => "not yet measured".to_string(),
            };
            let run = match r.run.as_str() {
                DEFAULT_RUN => "`horde train`".to_string(),
                args => format!("`horde train {}`", md_cell(args).replace('`', "'")),
            };
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} | {} | {} |",
                md_cell(&r.tier),
                md_cell(&r.device),
                run,
                wall,
                r.status.as_str(),
                md_cell(&r.measured_at),
                md_cell(&r.horde_version)
            );
        }
        o
    }
}

/// Replaces the text between the lines holding `begin` and `end` markers
/// (e.g. `<!-- wallclock:begin -->` / `<!-- wallclock:end -->`) with `content`,
/// keeping the marker lines.
pub fn replace_marked_section(
    text: &str,
    begin: &str,
    end: &str,
    content: &str,
) -> Result<String, WallclockError> {
    let b = text
        .find(begin)
        .ok_or_else(|| WallclockError::MissingMarker(begin.into()))?;
    let after_begin = b + begin.len();
    let e = text[after_begin..]
        .find(end)
        .map(|i| i + after_begin)
        .ok_or_else(|| WallclockError::MissingMarker(end.into()))?;
    let mut o = String::with_capacity(text.len() + content.len());
    o.push_str(&text[..after_begin]);
    o.push('\n');
    o.push_str(content);
    if !content.ends_with('\n') {
        o.push('\n');
    }
    o.push_str(&text[e..]);
    Ok(o)
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format_utc(secs)
}

/// Formats seconds since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn format_utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil-from-days (Howard Hinnant's algorithm), proleptic Gregorian.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "tier,device,run,wall_s,status,measured_at,horde_version\n\
cpu-local,\"2-core x86_64, 8 GiB\",default,29.400,measured,2026-12-12T05:50:00Z,0.1.0\n\
gpu-h100,NVIDIA H100,default,,pending,,\n\
gpu-4090,RTX 4090,default,,pending,,\n";

    /// The same table as written before the `run` column existed.
    const SAMPLE_V1: &str = "tier,device,wall_s,status,measured_at,horde_version\n\
cpu-local,\"2-core x86_64, 8 GiB\",29.400,measured,2026-12-12T05:50:00Z,0.1.0\n\
gpu-h100,NVIDIA H100,,pending,,\n\
gpu-4090,RTX 4090,,pending,,\n";

    #[test]
    fn parse_and_write_roundtrip() {
        let t = WallclockTable::parse(SAMPLE).unwrap();
        assert_eq!(t.rows.len(), 3);
        assert_eq!(t.rows[0].device, "2-core x86_64, 8 GiB");
        assert_eq!(t.rows[0].wall_s, Some(29.4));
        assert_eq!(t.rows[1].status, Status::Pending);
        assert_eq!(t.rows[1].wall_s, None);
        assert_eq!(t.to_csv(), SAMPLE);
        // a table without the run column holds default runs
        assert_eq!(WallclockTable::parse(SAMPLE_V1).unwrap(), t);
    }

    #[test]
    fn upsert_touches_only_its_tier() {
        let dir = std::env::temp_dir().join(format!("horde-lab-wc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("wallclock.csv");
        std::fs::write(&path, SAMPLE).unwrap();
        let mut t = WallclockTable::read(&path).unwrap();
        t.upsert(WallclockRow::measured(
            "cpu-local",
            "16-core",
            DEFAULT_RUN,
            12.5,
            "2026-12-13T00:00:00Z",
            "0.2.0",
        ))
        .unwrap();
        t.upsert(WallclockRow::measured(
            "cpu-local",
            "16-core",
            "--task hopper --config configs/hopper.toml",
            250.0,
            "2026-12-13T00:00:00Z",
            "0.2.0",
        ))
        .unwrap();
        t.upsert(WallclockRow::measured(
            "cpu-arm",
            "M2",
            DEFAULT_RUN,
            20.0,
            "2026-12-13T00:00:00Z",
            "0.2.0",
        ))
        .unwrap();
        t.ensure_pending("gpu-h100", "ignored");
        t.ensure_pending("cpu-local", "ignored");
        t.ensure_pending("gpu-t4", "T4");
        t.write(&path).unwrap();
        let back = WallclockTable::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let tiers: Vec<&str> = back.rows.iter().map(|r| r.tier.as_str()).collect();
        assert_eq!(
            tiers,
            [
                "cpu-local",
                "gpu-h100",
                "gpu-4090",
                "cpu-local",
                "cpu-arm",
                "gpu-t4"
            ]
        );
        assert_eq!(back.rows[0].wall_s, Some(12.5));
        assert_eq!(
            back.get("cpu-local", "--task hopper --config configs/hopper.toml")
                .unwrap()
                .wall_s,
            Some(250.0)
        );
        assert_eq!(back.rows[0].device, "16-core");
        let orig = WallclockTable::parse(SAMPLE).unwrap();
        assert_eq!(back.rows[1], orig.rows[1]);
        assert_eq!(back.rows[2], orig.rows[2]);
        assert_eq!(back.rows[5].status, Status::Pending);
        assert!(back.rows[1..3].iter().all(|r| r.wall_s.is_none()));
    }

    #[test]
    fn pending_is_never_estimated() {
        let mut t = WallclockTable::default();
        let mut r = WallclockRow::pending("gpu", "H100");
        r.wall_s = Some(3.0);
        let e = t.upsert(r).unwrap_err().to_string();
        assert!(e.contains("never estimated"), "{e}");
        let e = WallclockTable::parse(
            "tier,device,wall_s,status,measured_at,horde_version\ngpu,H100,3.0,pending,,\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 2") && e.contains("never estimated"), "{e}");
        assert!(t
            .upsert(WallclockRow::measured(
                "cpu",
                "x",
                DEFAULT_RUN,
                f64::NAN,
                "now",
                "v"
            ))
            .is_err());
        assert!(t
            .upsert(WallclockRow::measured(
                "cpu",
                "x",
                DEFAULT_RUN,
                1.0,
                "",
                "v"
            ))
            .is_err());
        assert!(t
            .upsert(WallclockRow::measured("cpu", "x", " ", 1.0, "now", "v"))
            .is_err());
        assert!(t.rows.is_empty());
    }

    #[test]
    fn parse_errors_are_clear() {
        let cases = [
            ("", "empty file"),
            ("tier,device,wall_s,status\n", "missing column \"measured_at\""),
            ("tier,device,wall_s,status,measured_at,horde_version\na,b,,maybe,,\n", "neither"),
            ("tier,device,wall_s,status,measured_at,horde_version\na,b,fast,measured,t,v\n", "not a number"),
            ("tier,device,wall_s,status,measured_at,horde_version\na,b,,pending\n", "4 fields, expected 6"),
            ("tier,device,wall_s,status,measured_at,horde_version\na,\"b,,pending,,\n", "unterminated quote"),
            (
                "tier,device,wall_s,status,measured_at,horde_version\na,b,,pending,,\na,c,,pending,,\n",
                "tier \"a\" run \"default\" appears twice",
            ),
        ];
        for (text, want) in cases {
            let e = WallclockTable::parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        // Columns may come in another order; quotes with escaped quotes parse.
        let t = WallclockTable::parse(
            "status,tier,device,wall_s,measured_at,horde_version\nmeasured,cpu,\"say \"\"hi\"\"\",61,t,v\n",
        )
        .unwrap();
        assert_eq!(t.rows[0].device, "say \"hi\"");
        assert!(t.to_csv().contains("\"say \"\"hi\"\"\""));
    }

    #[test]
    fn markdown_rendering() {
        let mut t = WallclockTable::parse(SAMPLE).unwrap();
        t.upsert(WallclockRow::measured(
            "cpu|odd",
            "a|b",
            DEFAULT_RUN,
            90.0,
            "t",
            "v",
        ))
        .unwrap();
        t.upsert(WallclockRow::measured(
            "cpu",
            "x",
            "--task ant",
            1.0,
            "t",
            "v",
        ))
        .unwrap();
        let md = t.to_markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(
            lines[0],
            "| tier | device | run | wall-clock | status | measured at | horde |"
        );
        assert_eq!(
            lines[2],
            "| cpu-local | 2-core x86_64, 8 GiB | `horde train` | 29.4 s | measured | 2026-12-12T05:50:00Z | 0.1.0 |"
        );
        assert_eq!(
            lines[3],
            "| gpu-h100 | NVIDIA H100 | `horde train` | not yet measured | pending |  |  |"
        );
        assert!(
            lines[5].starts_with("| cpu\\|odd | a\\|b | `horde train` | 90.0 s (1.50 min) |"),
            "{}",
            lines[5]
        );
        assert!(
            lines[6].contains("| `horde train --task ant` | 1.0 s |"),
            "{}",
            lines[6]
        );
    }

    #[test]
    fn marked_sections_and_time() {
        let doc = "# x\n<!-- wc:begin -->\nold\n<!-- wc:end -->\ntail\n";
        let new =
            replace_marked_section(doc, "<!-- wc:begin -->", "<!-- wc:end -->", "| t |").unwrap();
        assert_eq!(
            new,
            "# x\n<!-- wc:begin -->\n| t |\n<!-- wc:end -->\ntail\n"
        );
        assert_eq!(
            replace_marked_section(&new, "<!-- wc:begin -->", "<!-- wc:end -->", "| t |").unwrap(),
            new
        );
        assert!(replace_marked_section("no markers", "<a>", "<b>", "x").is_err());
        assert_eq!(format_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(format_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(format_utc(1_797_054_600), "2026-12-12T05:50:00Z");
        assert_eq!(utc_now_rfc3339().len(), 20);
    }
}
