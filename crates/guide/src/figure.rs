//! Figures: values read from the committed measurement files.
//!
//! A figure names a file and a key in it, and optionally a format:
//!
//! ```text
//! docs/sweep.json#/analysis/peak/env_steps_per_sec ,
//! docs/tradeoff.json#/rows/num_envs=64/eval_return .1
//! wallclock.csv#tier=cpu-local/wall_s .2
//! ```
//!
//! - JSON keys are JSON pointers (RFC 6901), with one addition: on an array,
//!   a token `FIELD=VALUE` selects its one element whose `FIELD` reads
//!   `VALUE` (so a figure names the run it means, not a position).
//! - CSV keys are `COLUMN=VALUE/COLUMN`: the value in the second column of
//!   the one row whose first named column reads `VALUE`.
//! - Formats: none (strings as they are, numbers as JSON writes them),
//!   `.N` (N decimals), `,` (a whole number with thousands separators),
//!   `,.N`, and `%` / `%.N` (times 100; the `%` sign is the prose's).
//!
//! A missing file, key, row or column, an ambiguous selector, a null or a
//! number format on text is an error.

use serde_json::Value;

/// How a figure's value is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Format {
    /// times 100
    pub percent: bool,
    /// thousands separators
    pub group: bool,
    /// decimals; `None`: as is (or 0 with `,` / `%`)
    pub decimals: Option<usize>,
}

impl Format {
    /// Parses `.N`, `,`, `,.N`, `%`, `%.N` (empty: as is).
    pub fn parse(s: &str) -> Result<Format, String> {
        let bad = || {
            format!("format {s:?} is none of `.N`, `,`, `,.N`, `%`, `%.N` (N a number of decimals)")
        };
        let mut f = Format::default();
        let mut rest = s;
        if let Some(r) = rest.strip_prefix('%') {
            f.percent = true;
            rest = r;
        }
        if let Some(r) = rest.strip_prefix(',') {
            f.group = true;
            rest = r;
        }
        if let Some(r) = rest.strip_prefix('.') {
            f.decimals = Some(r.parse().map_err(|_| bad())?);
            if f.decimals > Some(12) {
                return Err(bad());
            }
        } else if !rest.is_empty() {
            return Err(bad());
        }
        Ok(f)
    }

    fn is_plain(self) -> bool {
        self == Format::default()
    }

    /// Writes `x` in this format.
    pub fn number(self, x: f64) -> Result<String, String> {
        if !x.is_finite() {
            return Err(format!("{x} is not a finite number"));
        }
        let x = if self.percent { x * 100.0 } else { x };
        let d = self.decimals.unwrap_or(0);
        let s = format!("{x:.d$}");
        Ok(if self.group { group_thousands(&s) } else { s })
    }

    /// Writes a JSON value in this format.
    pub fn value(self, v: &Value) -> Result<String, String> {
        match v {
            Value::Null => Err("the value is null".to_string()),
            Value::String(s) if self.is_plain() => Ok(s.clone()),
            Value::String(s) => self.text(s),
            Value::Bool(b) if self.is_plain() => Ok(b.to_string()),
            Value::Number(n) if self.is_plain() => Ok(n.to_string()),
            Value::Number(n) => self.number(n.as_f64().ok_or("not a number")?),
            Value::Array(_) | Value::Object(_) => Err(format!(
                "the value is {}, not a number or a string",
                if v.is_array() {
                    "an array"
                } else {
                    "an object"
                }
            )),
            Value::Bool(_) => Err("a number format on a boolean".to_string()),
        }
    }

    /// Writes a text cell (CSV) in this format: as is, or parsed as a number.
    pub fn text(self, s: &str) -> Result<String, String> {
        if self.is_plain() {
            return Ok(s.to_string());
        }
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("{s:?} is not a number"))?;
        self.number(x)
    }
}

/// `-1234567.25` to `-1,234,567.25`.
fn group_thousands(s: &str) -> String {
    let (sign, s) = match s.strip_prefix('-') {
        Some(r) => ("-", r),
        None => ("", s),
    };
    let (int, frac) = match s.find('.') {
        Some(i) => (&s[..i], &s[i..]),
        None => (s, ""),
    };
    let mut out = String::new();
    for (i, c) in int.chars().enumerate() {
        if i > 0 && (int.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    format!("{sign}{out}{frac}")
}

/// The text a value has when compared against a selector's `VALUE`.
fn selector_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

/// The value at `pointer` in `root` (see the module docs).
pub fn json_lookup<'a>(root: &'a Value, pointer: &str) -> Result<&'a Value, String> {
    if pointer.is_empty() {
        return Ok(root);
    }
    let Some(rest) = pointer.strip_prefix('/') else {
        return Err(format!(
            "key {pointer:?} is not a JSON pointer (it starts with '/')"
        ));
    };
    let mut v = root;
    let mut at = String::new();
    for raw in rest.split('/') {
        let token = raw.replace("~1", "/").replace("~0", "~");
        let here = if at.is_empty() { "/" } else { at.as_str() };
        v = match v {
            Value::Object(m) => m
                .get(&token)
                .ok_or_else(|| format!("{here} has no key {token:?}"))?,
            Value::Array(a) => {
                if let Ok(i) = token.parse::<usize>() {
                    a.get(i)
                        .ok_or_else(|| format!("{here} has {} elements, no element {i}", a.len()))?
                } else if let Some((field, want)) = token.split_once('=') {
                    let hits: Vec<&Value> = a
                        .iter()
                        .filter(|e| e.get(field).and_then(selector_text).as_deref() == Some(want))
                        .collect();
                    match hits.len() {
                        1 => hits[0],
                        0 => return Err(format!("no element of {here} has {field} = {want}")),
                        k => return Err(format!("{k} elements of {here} have {field} = {want}")),
                    }
                } else {
                    return Err(format!(
                        "{here} is an array: {token:?} is neither an index nor FIELD=VALUE"
                    ));
                }
            }
            _ => return Err(format!("{here} is not an object or an array")),
        };
        at.push('/');
        at.push_str(raw);
    }
    Ok(v)
}

/// A parsed CSV file: the header and the rows (quoted fields, `""` escapes).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Csv {
    /// column names
    pub header: Vec<String>,
    /// rows, each as long as the header
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Parses CSV text; rows with another number of fields than the header
    /// are errors naming the line.
    pub fn parse(text: &str) -> Result<Csv, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, head) = lines.next().ok_or("the file is empty")?;
        let header = split_csv_line(head).map_err(|e| format!("line 1: {e}"))?;
        let mut rows = Vec::new();
        for (i, l) in lines {
            let row = split_csv_line(l).map_err(|e| format!("line {}: {e}", i + 1))?;
            if row.len() != header.len() {
                return Err(format!(
                    "line {}: {} fields, the header has {}",
                    i + 1,
                    row.len(),
                    header.len()
                ));
            }
            rows.push(row);
        }
        Ok(Csv { header, rows })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Result<usize, String> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("no column {name:?} (columns: {})", self.header.join(", ")))
    }

    /// The cell of key `COLUMN=VALUE/COLUMN`.
    pub fn lookup(&self, key: &str) -> Result<&str, String> {
        let bad = || format!("key {key:?} is not COLUMN=VALUE/COLUMN");
        let (sel, col) = key.rsplit_once('/').ok_or_else(bad)?;
        let (sel_col, want) = sel.split_once('=').ok_or_else(bad)?;
        let (si, ci) = (self.column(sel_col)?, self.column(col)?);
        let hits: Vec<&Vec<String>> = self.rows.iter().filter(|r| r[si] == want).collect();
        match hits.len() {
            1 => Ok(&hits[0][ci]),
            0 => Err(format!("no row has {sel_col} = {want}")),
            k => Err(format!("{k} rows have {sel_col} = {want}")),
        }
    }
}

fn split_csv_line(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut was_quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() && !was_quoted => {
                quoted = true;
                was_quoted = true;
            }
            (false, ',') => {
                out.push(std::mem::take(&mut field));
                was_quoted = false;
            }
            (false, c) => field.push(c),
        }
    }
    if quoted {
        return Err("a quoted field is not closed".to_string());
    }
    out.push(field);
    Ok(out)
}

/// One column of a table: a field (JSON) or column (CSV), its format and
/// its header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Column {
    /// field or column name
    pub field: String,
    /// how its cells are written
    pub format: Format,
    /// the header shown
    pub header: String,
}

impl Column {
    /// Parses `FIELD[:FORMAT][=HEADER]`.
    pub fn parse(s: &str) -> Result<Column, String> {
        let (spec, header) = match s.split_once('=') {
            Some((a, h)) => (a, Some(h)),
            None => (s, None),
        };
        let (field, format) = match spec.split_once(':') {
            Some((f, fmt)) => (f, Format::parse(fmt)?),
            None => (spec, Format::default()),
        };
        if field.is_empty() {
            return Err(format!("column {s:?} names no field"));
        }
        Ok(Column {
            field: field.to_string(),
            format,
            header: header.unwrap_or(field).to_string(),
        })
    }
}

/// Renders rows (as cell texts) as a Markdown table; numeric-format
/// columns are right-aligned.
pub fn markdown_table(columns: &[Column], rows: &[Vec<String>]) -> String {
    let mut out = String::new();
    let line = |cells: &mut dyn Iterator<Item = String>| {
        let cells: Vec<String> = cells.collect();
        format!("| {} |\n", cells.join(" | "))
    };
    out.push_str(&line(&mut columns.iter().map(|c| c.header.clone())));
    out.push_str(&line(&mut columns.iter().map(|c| {
        if c.format.is_plain() {
            "---".to_string()
        } else {
            "---:".to_string()
        }
    })));
    for r in rows {
        out.push_str(&line(&mut r.iter().map(|c| c.replace('|', "\\|"))));
    }
    out
}

/// The cells of a table over a JSON array of objects.
pub fn json_table_rows(array: &Value, columns: &[Column]) -> Result<Vec<Vec<String>>, String> {
    let Value::Array(items) = array else {
        return Err("a table's key must name an array of objects".to_string());
    };
    let mut rows = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let mut row = Vec::new();
        for c in columns {
            let v = item
                .get(&c.field)
                .ok_or_else(|| format!("element {i} has no field {:?}", c.field))?;
            row.push(if v.is_null() {
                String::new()
            } else {
                c.format
                    .value(v)
                    .map_err(|e| format!("element {i}, field {:?}: {e}", c.field))?
            });
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The cells of a table over a CSV file (all columns when `columns` is empty).
pub fn csv_table_rows(csv: &Csv, columns: &[Column]) -> Result<Vec<Vec<String>>, String> {
    let idx: Vec<usize> = columns
        .iter()
        .map(|c| csv.column(&c.field))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    for (r, row) in csv.rows.iter().enumerate() {
        let mut cells = Vec::new();
        for (c, &i) in columns.iter().zip(&idx) {
            let cell = &row[i];
            cells.push(if cell.is_empty() {
                String::new()
            } else {
                c.format
                    .text(cell)
                    .map_err(|e| format!("row {}, column {:?}: {e}", r + 1, c.field))?
            });
        }
        rows.push(cells);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn formats() {
        let f = |s: &str, x: f64| Format::parse(s).unwrap().number(x).unwrap();
        assert_eq!(f(".1", 317.671875), "317.7");
        assert_eq!(f(",", 543675.4942203204), "543,675");
        assert_eq!(f(",", 999.6), "1,000");
        assert_eq!(f(",.2", -1234567.255), "-1,234,567.25");
        assert_eq!(f("%", 0.13505825392008763), "14");
        assert_eq!(f("%.1", 0.13505825392008763), "13.5");
        assert_eq!(f(".0", 36.0), "36");
        for bad in ["x", ".", ".a", ",,", "%%", ".99"] {
            assert!(Format::parse(bad).is_err(), "{bad}");
        }
        let plain = Format::default();
        assert_eq!(plain.value(&json!(64)).unwrap(), "64");
        assert_eq!(plain.value(&json!(0.5)).unwrap(), "0.5");
        assert_eq!(plain.value(&json!("f32")).unwrap(), "f32");
        assert!(plain.value(&json!(null)).unwrap_err().contains("null"));
        assert!(plain.value(&json!([1])).unwrap_err().contains("array"));
        assert!(Format::parse(".1").unwrap().text("abc").is_err());
        assert_eq!(Format::parse(".2").unwrap().text("0.729").unwrap(), "0.73");
    }

    #[test]
    fn json_pointers_with_selectors() {
        let v = json!({"rows": [{"n": 16, "r": 1.5}, {"n": 64, "r": 2.5}, {"n": 64, "r": 3}],
                       "a/b": {"~": 7}});
        assert_eq!(json_lookup(&v, "/rows/0/r").unwrap(), &json!(1.5));
        assert_eq!(json_lookup(&v, "/rows/n=16/r").unwrap(), &json!(1.5));
        assert_eq!(json_lookup(&v, "/a~1b/~0").unwrap(), &json!(7));
        let e = |p: &str| json_lookup(&v, p).unwrap_err();
        assert!(e("/rows/n=64/r").contains("2 elements of /rows have n = 64"));
        assert!(e("/rows/n=1/r").contains("no element of /rows has n = 1"));
        assert!(e("/rows/5").contains("no element 5"));
        assert!(e("/nope").contains("/ has no key \"nope\""));
        assert!(e("/rows/0/r/x").contains("/rows/0/r is not an object"));
        assert!(e("rows").contains("JSON pointer"));
        assert!(e("/rows/x").contains("neither an index"));
    }

    #[test]
    fn csv_with_quotes() {
        let text = "tier,device,wall_s\ngpu,\"1 GPU, \"\"big\"\"\",\ncpu,\"Xeon, 2 cores\",0.729\n";
        let c = Csv::parse(text).unwrap();
        assert_eq!(c.rows[0], vec!["gpu", "1 GPU, \"big\"", ""]);
        assert_eq!(c.lookup("tier=cpu/wall_s").unwrap(), "0.729");
        assert_eq!(c.lookup("tier=cpu/device").unwrap(), "Xeon, 2 cores");
        assert!(c.lookup("tier=tpu/wall_s").unwrap_err().contains("no row"));
        assert!(c
            .lookup("tier=cpu/speed")
            .unwrap_err()
            .contains("no column"));
        assert!(c.lookup("wall_s").is_err());
        assert!(Csv::parse("a,b\n1\n").unwrap_err().contains("line 2"));
        assert!(Csv::parse("a\n\"x\n").is_err());
        let cols = [
            Column::parse("tier").unwrap(),
            Column::parse("wall_s:.1=s").unwrap(),
        ];
        let rows = csv_table_rows(&c, &cols).unwrap();
        assert_eq!(rows, vec![vec!["gpu", ""], vec!["cpu", "0.7"]]);
        assert_eq!(
            markdown_table(&cols, &rows),
            "| tier | s |\n| --- | ---: |\n| gpu |  |\n| cpu | 0.7 |\n"
        );
    }

    #[test]
    fn json_tables() {
        let v = json!([{"n": 16, "r": 1.25}, {"n": 64, "r": null}]);
        let cols = [
            Column::parse("n:,").unwrap(),
            Column::parse("r:.1").unwrap(),
        ];
        assert_eq!(
            json_table_rows(&v, &cols).unwrap(),
            vec![vec!["16", "1.2"], vec!["64", ""]]
        );
        let missing = [Column::parse("x").unwrap()];
        assert!(json_table_rows(&v, &missing)
            .unwrap_err()
            .contains("no field \"x\""));
        assert!(json_table_rows(&json!({}), &cols).is_err());
        assert!(Column::parse(":.1").is_err());
    }
}
