//! Dependency-free SVG charts: line/marker series on a linear or log2 x axis,
//! one or two y axes, ticks, labels, annotations and reference lines.
//!
//! Every series is one identifiable element, `<path class="series"
//! data-series="ID">`, and (when markers are on) one `<g class="markers"
//! data-series="ID">` holding one `<circle class="point">` per finite point,
//! so tests and scripts can find them. The plot area is a
//! `<g class="plot-area">` whose `data-*` attributes give the data-to-pixel
//! mapping (used by the replay page to move its iteration cursor).
//!
//! Ready-made charts: [`throughput_chart`] (the wall-clock cliff),
//! [`tradeoff_chart`] (eval return and throughput vs num_envs) and
//! [`learning_curve_chart`].

use crate::recording::IterationStats;
use crate::sweep_analysis::{fmt_rate, SweepAnalysis, SweepPoint, TradeoffRow};
use std::fmt::Write as _;

/// Errors building a chart.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlotError {
    /// The chart has no series with a finite point.
    #[error("chart {0:?} has no finite data to draw")]
    NoData(String),
    /// Log2 x axis with x <= 0.
    #[error("series {series:?} has x = {x}, which a log2 axis cannot show")]
    NonPositiveLogX {
        /// The series.
        series: String,
        /// The offending x.
        x: f64,
    },
}

/// Horizontal axis scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XScale {
    /// Linear.
    Linear,
    /// Logarithmic base 2 (ticks at powers of two).
    Log2,
}

/// Which y axis a series or annotation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YAxis {
    /// The left axis.
    Left,
    /// The right axis (drawn only when some series uses it).
    Right,
}

/// One data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Machine-readable id (`data-series`).
    pub id: String,
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// Points; a non-finite y breaks the line there and is not drawn.
    pub points: Vec<(f64, f64)>,
    /// Which y axis.
    pub axis: YAxis,
    /// CSS colour.
    pub color: String,
    /// Draw the connecting line.
    pub line: bool,
    /// Draw a circle at each point.
    pub markers: bool,
    /// Dashed line.
    pub dashed: bool,
}

impl Series {
    /// A solid line with markers on the left axis.
    pub fn new(id: &str, label: &str, points: Vec<(f64, f64)>, color: &str) -> Series {
        Series {
            id: id.into(),
            label: label.into(),
            points,
            axis: YAxis::Left,
            color: color.into(),
            line: true,
            markers: true,
            dashed: false,
        }
    }
}

/// A labelled point of interest.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    /// Data x.
    pub x: f64,
    /// Data y.
    pub y: f64,
    /// Axis of `y`.
    pub axis: YAxis,
    /// Label text.
    pub text: String,
    /// Extra CSS class / machine-readable kind (`data-kind`), e.g. `peak`.
    pub kind: String,
    /// Put the label below the point instead of above.
    pub below: bool,
    /// Draw a ring around the point.
    pub ring: bool,
}

/// A horizontal reference line (e.g. the solve threshold).
#[derive(Debug, Clone, PartialEq)]
pub struct RefLine {
    /// Data y.
    pub y: f64,
    /// Axis of `y`.
    pub axis: YAxis,
    /// Label drawn at the right end.
    pub label: String,
}

/// A shaded x range (e.g. "past the plateau").
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Start x (data).
    pub x0: f64,
    /// End x (data).
    pub x1: f64,
    /// Label drawn at the top of the band.
    pub label: String,
}

/// A chart description; [`Chart::to_svg`] renders it.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title (top left).
    pub title: String,
    /// Optional smaller line under the title.
    pub subtitle: Option<String>,
    /// X axis label.
    pub x_label: String,
    /// Left y axis label.
    pub y_label: String,
    /// Right y axis label.
    pub y2_label: String,
    /// X scale.
    pub x_scale: XScale,
    /// Width in px.
    pub width: f64,
    /// Height in px.
    pub height: f64,
    /// Start y axes at zero when all data are positive.
    pub y_from_zero: bool,
    /// Series.
    pub series: Vec<Series>,
    /// Annotations.
    pub annotations: Vec<Annotation>,
    /// Reference lines.
    pub ref_lines: Vec<RefLine>,
    /// Shaded ranges.
    pub bands: Vec<Band>,
    /// Emit a hidden `<line class="cursor">` a script can move.
    pub cursor: bool,
}

/// Series colours used by the ready-made charts.
pub const PALETTE: [&str; 4] = ["#2563eb", "#ea580c", "#16a34a", "#9333ea"];

impl Chart {
    /// An empty 720x400 chart on a linear x axis.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Chart {
        Chart {
            title: title.into(),
            subtitle: None,
            x_label: x_label.into(),
            y_label: y_label.into(),
            y2_label: String::new(),
            x_scale: XScale::Linear,
            width: 720.0,
            height: 400.0,
            y_from_zero: true,
            series: Vec::new(),
            annotations: Vec::new(),
            ref_lines: Vec::new(),
            bands: Vec::new(),
            cursor: false,
        }
    }

    /// Renders the chart as a standalone SVG document (no XML declaration, so
    /// it can also be inlined into HTML).
    pub fn to_svg(&self) -> Result<String, PlotError> {
        // Data ranges.
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let mut xs = Vec::new();
        let mut ys = [Vec::new(), Vec::new()];
        let mut any = false;
        for s in &self.series {
            // The x range covers every point with a finite x (a missing y is a
            // gap, not a shorter axis); the y range only finite points.
            for p in s.points.iter().filter(|p| p.0.is_finite()) {
                if self.x_scale == XScale::Log2 && p.0 <= 0.0 {
                    return Err(PlotError::NonPositiveLogX {
                        series: s.id.clone(),
                        x: p.0,
                    });
                }
                xs.push(p.0);
                if p.1.is_finite() {
                    any = true;
                    ys[axis_idx(s.axis)].push(p.1);
                }
            }
        }
        if !any {
            return Err(PlotError::NoData(self.title.clone()));
        }
        for r in &self.ref_lines {
            if r.y.is_finite() {
                ys[axis_idx(r.axis)].push(r.y);
            }
        }
        for a in &self.annotations {
            if a.y.is_finite() && a.x.is_finite() && (self.x_scale == XScale::Linear || a.x > 0.0) {
                ys[axis_idx(a.axis)].push(a.y);
                xs.push(a.x);
            }
        }
        let has_right = self.series.iter().any(|s| s.axis == YAxis::Right);
        let (xmin, xmax) = min_max(&xs);
        let xt = match self.x_scale {
            XScale::Linear => exact_ticks(xmin, xmax, 6),
            XScale::Log2 => log2_ticks(xmin, xmax),
        };
        let yt: Vec<Ticks> = (0..2)
            .map(|i| {
                if ys[i].is_empty() {
                    linear_ticks(0.0, 1.0, 5, true)
                } else {
                    let (a, b) = min_max(&ys[i]);
                    linear_ticks(a, b, 5, self.y_from_zero)
                }
            })
            .collect();

        // Layout.
        let w = self.width;
        let h = self.height;
        let top = if self.subtitle.is_some() { 78.0 } else { 62.0 };
        let left = 74.0;
        let right = if has_right { 80.0 } else { 28.0 };
        let bottom = 58.0;
        let pw = w - left - right;
        let ph = h - top - bottom;
        let map = Mapping {
            scale: self.x_scale,
            x0: xt.lo,
            x1: xt.hi,
            left,
            width: pw,
        };
        let ymap = |axis: YAxis, y: f64| {
            let t = &yt[axis_idx(axis)];
            top + ph - (y.clamp(-LIMIT, LIMIT) - t.lo) / (t.hi - t.lo) * ph
        };

        let mut o = String::new();
        let _ = write!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" class="horde-chart" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="{}" font-family="system-ui, -apple-system, 'Segoe UI', Roboto, Helvetica, Arial, sans-serif">"#,
            esc(&self.title)
        );
        let _ = write!(o, "<title>{}</title>", esc(&self.title));
        o.push_str(
            r##"<rect class="background" x="0" y="0" width="100%" height="100%" fill="#ffffff"/>"##,
        );
        let _ = write!(
            o,
            r##"<text class="title" x="{left}" y="26" font-size="17" font-weight="600" fill="#111827">{}</text>"##,
            esc(&self.title)
        );
        if let Some(sub) = &self.subtitle {
            let _ = write!(
                o,
                r##"<text class="subtitle" x="{left}" y="46" font-size="12.5" fill="#6b7280">{}</text>"##,
                esc(sub)
            );
        }
        // Legend (top right, one row); a series with an empty label has none.
        let mut lx = w - right;
        let ly = top - 14.0;
        for s in self.series.iter().rev().filter(|s| !s.label.is_empty()) {
            let tw = text_width(&s.label, 12.0);
            lx -= tw + 30.0;
            let _ = write!(
                o,
                r##"<g class="legend-item" data-series="{}"><line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{}" stroke-width="2.5"{}/><text x="{:.1}" y="{:.1}" font-size="12" fill="#374151">{}</text></g>"##,
                esc(&s.id),
                lx,
                lx + 18.0,
                esc(&s.color),
                if s.dashed {
                    r#" stroke-dasharray="5 3""#
                } else {
                    ""
                },
                lx + 23.0,
                ly + 4.0,
                esc(&s.label)
            );
        }

        let _ = write!(
            o,
            r#"<g class="plot-area" data-x-scale="{}" data-x-min="{}" data-x-max="{}" data-left="{left}" data-top="{top}" data-width="{pw}" data-height="{ph}">"#,
            match self.x_scale {
                XScale::Linear => "linear",
                XScale::Log2 => "log2",
            },
            xt.lo,
            xt.hi
        );
        let _ = write!(
            o,
            r##"<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="#fafafa" stroke="#e5e7eb"/>"##
        );
        // Bands.
        for b in &self.bands {
            let bx0 = map.px(b.x0.max(xt.lo)).max(left);
            let bx1 = map.px(b.x1.min(xt.hi)).min(left + pw);
            if bx1 > bx0 {
                let _ = write!(
                    o,
                    r##"<g class="band"><rect x="{bx0:.1}" y="{top}" width="{:.1}" height="{ph}" fill="#fee2e2" fill-opacity="0.55"/><text x="{:.1}" y="{:.1}" font-size="11.5" fill="#b91c1c" text-anchor="middle">{}</text></g>"##,
                    bx1 - bx0,
                    (bx0 + bx1) / 2.0,
                    top + ph - 9.0,
                    esc(&b.label)
                );
            }
        }
        // Grid + y ticks.
        o.push_str(r#"<g class="axis y-axis" data-axis="left">"#);
        for &t in &yt[0].ticks {
            let y = ymap(YAxis::Left, t);
            let _ = write!(
                o,
                r##"<line class="grid" x1="{left}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e5e7eb"/><text class="tick" x="{:.1}" y="{:.1}" font-size="11.5" fill="#4b5563" text-anchor="end">{}</text>"##,
                left + pw,
                left - 8.0,
                y + 4.0,
                fmt_tick(t, yt[0].step)
            );
        }
        o.push_str("</g>");
        if has_right {
            o.push_str(r#"<g class="axis y-axis" data-axis="right">"#);
            for &t in &yt[1].ticks {
                let y = ymap(YAxis::Right, t);
                let _ = write!(
                    o,
                    r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#9ca3af"/><text class="tick" x="{:.1}" y="{:.1}" font-size="11.5" fill="#4b5563">{}</text>"##,
                    left + pw,
                    left + pw + 5.0,
                    left + pw + 8.0,
                    y + 4.0,
                    fmt_tick(t, yt[1].step)
                );
            }
            o.push_str("</g>");
        }
        // X ticks.
        o.push_str(r#"<g class="axis x-axis">"#);
        for &t in &xt.ticks {
            let x = map.px(t);
            let _ = write!(
                o,
                r##"<line class="grid" x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{:.1}" stroke="#f0f1f3"/><line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#9ca3af"/><text class="tick" x="{x:.1}" y="{:.1}" font-size="11.5" fill="#4b5563" text-anchor="middle">{}</text>"##,
                top + ph,
                top + ph,
                top + ph + 5.0,
                top + ph + 19.0,
                fmt_tick(t, xt.step)
            );
        }
        o.push_str("</g>");
        // Reference lines.
        for r in &self.ref_lines {
            if !r.y.is_finite() {
                continue;
            }
            let y = ymap(r.axis, r.y);
            let _ = write!(
                o,
                r##"<g class="ref-line"><line x1="{left}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#16a34a" stroke-dasharray="6 4" stroke-width="1.3"/><text x="{:.1}" y="{:.1}" font-size="11.5" fill="#15803d" text-anchor="end">{}</text></g>"##,
                left + pw,
                left + pw - 6.0,
                y - 5.0,
                esc(&r.label)
            );
        }
        // Series.
        for s in &self.series {
            let mut d = String::new();
            let mut pen_down = false;
            for &(x, y) in &s.points {
                if !(x.is_finite() && y.is_finite()) {
                    pen_down = false;
                    continue;
                }
                let _ = write!(
                    d,
                    "{}{:.1} {:.1} ",
                    if pen_down { "L" } else { "M" },
                    map.px(x),
                    ymap(s.axis, y)
                );
                pen_down = true;
            }
            let n = s.points.iter().filter(finite).count();
            let _ = write!(
                o,
                r#"<path class="series" data-series="{}" data-points="{n}" d="{}" fill="none" stroke="{}" stroke-width="{}" stroke-linejoin="round" stroke-linecap="round"{}/>"#,
                esc(&s.id),
                d.trim_end(),
                esc(&s.color),
                if s.line { "2.5" } else { "0" },
                if s.dashed {
                    r#" stroke-dasharray="6 4""#
                } else {
                    ""
                }
            );
            if s.markers {
                let _ = write!(o, r#"<g class="markers" data-series="{}">"#, esc(&s.id));
                for &(x, y) in s.points.iter().filter(finite) {
                    let _ = write!(
                        o,
                        r##"<circle class="point" cx="{:.1}" cy="{:.1}" r="4" fill="#ffffff" stroke="{}" stroke-width="2" data-x="{x}" data-y="{y}"/>"##,
                        map.px(x),
                        ymap(s.axis, y),
                        esc(&s.color)
                    );
                }
                o.push_str("</g>");
            }
        }
        // Annotations.
        for a in &self.annotations {
            if !(a.x.is_finite() && a.y.is_finite()) {
                continue;
            }
            let x = map.px(a.x);
            let y = ymap(a.axis, a.y);
            let tw = text_width(&a.text, 12.0);
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let tx = clamp_or_mid(x, left + tw / 2.0 + 4.0, left + pw - tw / 2.0 - 4.0);
            let ty = if a.below { y + 24.0 } else { y - 14.0 };
            let ty = clamp_or_mid(ty, top + 14.0, top + ph - 6.0);
            let _ = write!(
                o,
                r##"<g class="annotation {}" data-kind="{}">{}<text x="{tx:.1}" y="{ty:.1}" font-size="12" font-weight="600" fill="#111827" text-anchor="middle" paint-order="stroke" stroke="#ffffff" stroke-width="4">{}</text></g>"##,
                esc(&a.kind),
                esc(&a.kind),
                if a.ring {
                    format!(
                        r##"<circle cx="{x:.1}" cy="{y:.1}" r="8" fill="none" stroke="#111827" stroke-width="1.3"/>"##
                    )
                } else {
                    String::new()
                },
                esc(&a.text)
            );
        }
        if self.cursor {
            let _ = write!(
                o,
                r##"<line class="cursor" x1="{left}" y1="{top}" x2="{left}" y2="{:.1}" stroke="#111827" stroke-width="1.5" stroke-dasharray="3 3" visibility="hidden"/>"##,
                top + ph
            );
        }
        o.push_str("</g>");
        // Axis labels.
        let _ = write!(
            o,
            r##"<text class="x-label" x="{:.1}" y="{:.1}" font-size="12.5" fill="#374151" text-anchor="middle">{}</text>"##,
            left + pw / 2.0,
            h - 14.0,
            esc(&self.x_label)
        );
        let cy = top + ph / 2.0;
        let _ = write!(
            o,
            r##"<text class="y-label" x="18" y="{cy:.1}" font-size="12.5" fill="#374151" text-anchor="middle" transform="rotate(-90 18 {cy:.1})">{}</text>"##,
            esc(&self.y_label)
        );
        if has_right {
            let rx = w - 16.0;
            let _ = write!(
                o,
                r##"<text class="y-label" x="{rx:.1}" y="{cy:.1}" font-size="12.5" fill="#374151" text-anchor="middle" transform="rotate(90 {rx:.1} {cy:.1})">{}</text>"##,
                esc(&self.y2_label)
            );
        }
        o.push_str("</svg>");
        Ok(o)
    }
}

fn axis_idx(a: YAxis) -> usize {
    match a {
        YAxis::Left => 0,
        YAxis::Right => 1,
    }
}

/// The range of the finite values, each limited to +-[`LIMIT`] so that
/// differences of extreme values stay finite.
fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            let x = x.clamp(-LIMIT, LIMIT);
            (a.min(x), b.max(x))
        })
}

/// Largest magnitude an axis spans (larger values are drawn at its edge).
const LIMIT: f64 = 1e300;

/// `x` limited to `[lo, hi]`; the middle of the two where they cross (a
/// label wider than the plot), never a panic.
fn clamp_or_mid(x: f64, lo: f64, hi: f64) -> f64 {
    if lo <= hi {
        x.clamp(lo, hi)
    } else {
        0.5 * (lo + hi)
    }
}

/// A value for a label: one decimal, or scientific notation when that
/// would be long (`1.0e300`).
pub fn fmt_value(v: f64) -> String {
    if v.is_finite() && v.abs() < 1e9 {
        format!("{v:.1}")
    } else if v.is_finite() {
        format!("{v:.2e}")
    } else {
        format!("{v}")
    }
}

/// Rough width of `s` at `size` px (for layout only).
fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * 0.56
}

struct Mapping {
    scale: XScale,
    x0: f64,
    x1: f64,
    left: f64,
    width: f64,
}

impl Mapping {
    fn px(&self, x: f64) -> f64 {
        let t = match self.scale {
            XScale::Linear => (x - self.x0) / (self.x1 - self.x0),
            XScale::Log2 => (x.log2() - self.x0.log2()) / (self.x1.log2() - self.x0.log2()),
        };
        self.left + t * self.width
    }
}

struct Ticks {
    lo: f64,
    hi: f64,
    step: f64,
    ticks: Vec<f64>,
}

fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nf = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 2.5 {
        2.5
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nf * mag
}

fn linear_ticks(mut a: f64, mut b: f64, n: usize, from_zero: bool) -> Ticks {
    if from_zero && a > 0.0 {
        a = 0.0;
    }
    if from_zero && b < 0.0 {
        b = 0.0;
    }
    if b - a <= f64::EPSILON * a.abs().max(1.0) {
        let pad = if a == 0.0 { 1.0 } else { a.abs() * 0.1 };
        a -= pad;
        b += pad;
        if from_zero && a < 0.0 && b > 0.0 && a.abs() < b {
            a = 0.0;
        }
    }
    let step = nice_step((b - a) / n as f64);
    let lo = (a / step).floor() * step;
    let hi = (b / step).ceil() * step;
    let count = (((hi - lo) / step).round() as usize).min(4 * n + 4);
    let ticks = (0..=count).map(|i| lo + i as f64 * step).collect();
    Ticks {
        lo,
        hi,
        step,
        ticks,
    }
}

/// Ticks inside `[a, b]`; the axis spans the data plus 2 % each side, not a
/// rounded-out range.
fn exact_ticks(a: f64, b: f64, n: usize) -> Ticks {
    if b - a <= f64::EPSILON * a.abs().max(1.0) {
        return linear_ticks(a, b, n, false);
    }
    let step = nice_step((b - a) / n as f64);
    let first = (a / step).ceil() as i64;
    let last = (b / step).floor() as i64;
    // A little room so the end markers are not cut by the frame.
    let pad = (b - a) * 0.02;
    Ticks {
        lo: a - pad,
        hi: b + pad,
        step,
        ticks: (first..=last).map(|k| k as f64 * step).collect(),
    }
}

fn log2_ticks(a: f64, b: f64) -> Ticks {
    let la = a.log2();
    let lb = b.log2();
    let span = (lb - la).max(1.0);
    let pad = span * 0.06;
    let lo = 2f64.powf(la - pad);
    let hi = 2f64.powf(lb + pad);
    let e0 = la.ceil() as i32;
    let e1 = lb.floor() as i32;
    let every = ((e1 - e0) / 8 + 1).max(1);
    let ticks = (e0..=e1)
        .filter(|e| (e - e0) % every == 0)
        .map(|e| 2f64.powi(e))
        .collect();
    Ticks {
        lo,
        hi,
        step: 1.0,
        ticks,
    }
}

/// Formats a tick value compactly: `40000` -> `40k`, `1500000` -> `1.5M`,
/// `0.25` -> `0.25`.
pub fn fmt_tick(v: f64, step: f64) -> String {
    let a = v.abs();
    if a >= 1e12 || !v.is_finite() {
        return format!("{v:.1e}");
    }
    let (div, suffix) = if a >= 1e6 && step >= 1e5 {
        (1e6, "M")
    } else if a >= 1e3 && step >= 100.0 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let x = v / div;
    let s = step / div;
    let decimals = (0..6)
        .find(|&d| {
            let k = s * 10f64.powi(d);
            (k - k.round()).abs() < 1e-6 * k.abs().max(1.0)
        })
        .unwrap_or(6) as usize;
    let mut t = format!("{x:.decimals$}");
    if t.contains('.') {
        t = t.trim_end_matches('0').trim_end_matches('.').to_string();
    }
    if t == "-0" {
        t = "0".into();
    }
    format!("{t}{suffix}")
}

/// Escapes text for XML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// The wall-clock cliff: throughput vs num_envs on a log2 axis, with the peak,
/// the plateau (shaded from where growth stops) and the fall annotated.
pub fn throughput_chart(
    points: &[SweepPoint],
    analysis: &SweepAnalysis,
    subtitle: Option<&str>,
) -> Result<String, PlotError> {
    let mut pts: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.num_envs as f64, p.env_steps_per_sec))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut c = Chart::new(
        "The wall-clock cliff: throughput vs num_envs",
        "num_envs (parallel environments, log2 scale)",
        "env-steps / sec",
    );
    c.subtitle = subtitle.map(str::to_string);
    c.x_scale = XScale::Log2;
    c.series.push(Series::new(
        "env_steps_per_sec",
        "env-steps/sec (whole PPO iterations)",
        pts.clone(),
        PALETTE[0],
    ));
    c.annotations.push(Annotation {
        x: analysis.peak.num_envs as f64,
        y: analysis.peak.env_steps_per_sec,
        axis: YAxis::Left,
        text: format!(
            "peak {}/s at {}",
            fmt_rate(analysis.peak.env_steps_per_sec),
            analysis.peak.num_envs
        ),
        kind: "peak".into(),
        below: false,
        ring: true,
    });
    let xmax = pts.last().map(|p| p.0).unwrap_or(1.0);
    if let Some(n) = analysis.plateau_at {
        if (n as f64) < xmax {
            c.bands.push(Band {
                x0: n as f64,
                x1: f64::INFINITY,
                label: if analysis.cliff.is_some() {
                    "plateau, then the cliff".into()
                } else {
                    "plateau: more envs buy little".into()
                },
            });
        }
    }
    if let Some(cl) = &analysis.cliff {
        c.annotations.push(Annotation {
            x: cl.num_envs as f64,
            y: cl.env_steps_per_sec,
            axis: YAxis::Left,
            text: format!("falls {:.0}% at {}", cl.drop_from_peak * 100.0, cl.num_envs),
            kind: "cliff".into(),
            below: true,
            ring: true,
        });
    }
    c.to_svg()
}

/// The tradeoff at a fixed env-step budget: eval return (left axis) and
/// throughput (right axis) vs num_envs, with the solve threshold if given.
pub fn tradeoff_chart(
    rows: &[TradeoffRow],
    solve_threshold: Option<f64>,
    subtitle: Option<&str>,
) -> Result<String, PlotError> {
    let mut rows = rows.to_vec();
    rows.sort_by_key(|r| r.num_envs);
    let mut c = Chart::new(
        "Throughput is not learning: a fixed env-step budget",
        "num_envs (parallel environments, log2 scale)",
        "eval return",
    );
    c.subtitle = subtitle.map(str::to_string);
    c.x_scale = XScale::Log2;
    c.y2_label = "env-steps / sec".into();
    c.series.push(Series::new(
        "eval_return",
        "eval return",
        rows.iter()
            .map(|r| (r.num_envs as f64, r.eval_return))
            .collect(),
        PALETTE[2],
    ));
    let mut tput = Series::new(
        "env_steps_per_sec",
        "env-steps/sec",
        rows.iter()
            .map(|r| (r.num_envs as f64, r.env_steps_per_sec))
            .collect(),
        PALETTE[0],
    );
    tput.axis = YAxis::Right;
    tput.dashed = true;
    c.series.push(tput);
    for r in &rows {
        c.annotations.push(Annotation {
            x: r.num_envs as f64,
            y: r.eval_return,
            axis: YAxis::Left,
            text: format!("{} updates", r.gradient_updates),
            kind: "updates".into(),
            below: true,
            ring: false,
        });
    }
    if let Some(t) = solve_threshold {
        c.ref_lines.push(RefLine {
            y: t,
            axis: YAxis::Left,
            label: format!("solved at {t}"),
        });
    }
    c.to_svg()
}

/// Whether a series has a finite point with no finite neighbour: a line
/// through gaps draws nothing there, so such a series needs markers.
pub(crate) fn has_isolated_points(points: &[(f64, f64)]) -> bool {
    let finite = |i: usize| {
        points
            .get(i)
            .is_some_and(|p| p.0.is_finite() && p.1.is_finite())
    };
    (0..points.len()).any(|i| finite(i) && !(i > 0 && finite(i - 1)) && !finite(i + 1))
}

/// The learning curve: mean training episode return per iteration, evaluation
/// returns as markers, the final eval and solve threshold as reference lines.
/// Carries a hidden cursor line (see the module docs).
pub fn learning_curve_chart(
    iterations: &[IterationStats],
    final_eval: Option<f64>,
    solve_threshold: Option<f64>,
) -> Result<String, PlotError> {
    let mut c = Chart::new("Learning curve", "training iteration", "episode return");
    c.cursor = true;
    c.width = 640.0;
    c.height = 300.0;
    let mut train = Series::new(
        "episode_return",
        "train return (mean of finished episodes)",
        iterations
            .iter()
            .map(|s| {
                (
                    s.iteration as f64,
                    s.episode_return_mean.unwrap_or(f64::NAN),
                )
            })
            .collect(),
        PALETTE[0],
    );
    // An iteration in which no episode ended breaks the line (short rollouts
    // without terminations, e.g. HalfCheetah at 20 steps per iteration, end
    // episodes only every 50th iteration): such lone returns get markers.
    train.markers = iterations.len() <= 60 || has_isolated_points(&train.points);
    c.series.push(train);
    if iterations.iter().any(|s| s.eval_return.is_some()) {
        let mut ev = Series::new(
            "eval_return",
            "deterministic eval",
            iterations
                .iter()
                .filter_map(|s| s.eval_return.map(|r| (s.iteration as f64, r)))
                .collect(),
            PALETTE[1],
        );
        ev.line = false;
        c.series.push(ev);
    }
    if let Some(t) = solve_threshold {
        c.ref_lines.push(RefLine {
            y: t,
            axis: YAxis::Left,
            label: format!("solve · {t}"),
        });
    }
    if let (Some(e), Some(last)) = (final_eval, iterations.last()) {
        let point = (last.iteration as f64, e);
        match c.series.iter_mut().find(|s| s.id == "eval_return") {
            Some(s) => s.points.push(point),
            None => {
                let mut ev =
                    Series::new("eval_return", "deterministic eval", vec![point], PALETTE[1]);
                ev.line = false;
                c.series.push(ev);
            }
        }
        c.annotations.push(Annotation {
            x: last.iteration as f64,
            y: e,
            axis: YAxis::Left,
            text: format!("final eval {}", fmt_value(e)),
            kind: "final-eval".into(),
            below: false,
            ring: true,
        });
    }
    c.to_svg()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep_analysis::analyse;

    fn doc(svg: &str) -> roxmltree::Document<'_> {
        roxmltree::Document::parse(svg).expect("valid XML")
    }

    fn series<'a>(d: &'a roxmltree::Document<'a>, id: &str) -> Vec<roxmltree::Node<'a, 'a>> {
        d.descendants()
            .filter(|n| {
                n.attribute("class") == Some("series") && n.attribute("data-series") == Some(id)
            })
            .collect()
    }

    fn vertices(path: &roxmltree::Node) -> usize {
        path.attribute("d")
            .unwrap()
            .chars()
            .filter(|c| *c == 'M' || *c == 'L')
            .count()
    }

    fn markers(d: &roxmltree::Document, id: &str) -> usize {
        d.descendants()
            .filter(|n| {
                n.attribute("class") == Some("markers") && n.attribute("data-series") == Some(id)
            })
            .flat_map(|g| {
                g.children()
                    .filter(|c| c.attribute("class") == Some("point"))
            })
            .count()
    }

    fn texts(d: &roxmltree::Document, class: &str) -> Vec<String> {
        d.descendants()
            .filter(|n| n.attribute("class") == Some(class))
            .map(|n| n.text().unwrap_or("").to_string())
            .collect()
    }

    fn sweep() -> Vec<SweepPoint> {
        [
            (16, 50_154.0),
            (64, 83_638.0),
            (256, 104_544.0),
            (1024, 76_387.0),
        ]
        .iter()
        .map(|&(num_envs, env_steps_per_sec)| SweepPoint {
            num_envs,
            env_steps_per_sec,
        })
        .collect()
    }

    #[test]
    fn throughput_chart_is_valid_with_annotations() {
        let p = sweep();
        let a = analyse(&p).unwrap();
        let svg = throughput_chart(&p, &a, Some("this machine <2 cores> & \"noisy\"")).unwrap();
        let d = doc(&svg);
        assert_eq!(d.root_element().tag_name().name(), "svg");
        let s = series(&d, "env_steps_per_sec");
        assert_eq!(s.len(), 1);
        assert_eq!(vertices(&s[0]), 4);
        assert_eq!(s[0].attribute("data-points"), Some("4"));
        assert_eq!(markers(&d, "env_steps_per_sec"), 4);
        // Log2 ticks at the powers of two of the data.
        let x_ticks: Vec<String> = d
            .descendants()
            .filter(|n| n.attribute("class") == Some("axis x-axis"))
            .flat_map(|g| {
                g.children()
                    .filter(|c| c.attribute("class") == Some("tick"))
            })
            .map(|n| n.text().unwrap().to_string())
            .collect();
        assert_eq!(x_ticks, ["16", "32", "64", "128", "256", "512", "1024"]);
        let y_ticks: Vec<String> = d
            .descendants()
            .filter(|n| n.attribute("data-axis") == Some("left"))
            .flat_map(|g| {
                g.children()
                    .filter(|c| c.attribute("class") == Some("tick"))
            })
            .map(|n| n.text().unwrap().to_string())
            .collect();
        assert_eq!(y_ticks.first().map(String::as_str), Some("0"));
        assert!(y_ticks.iter().any(|t| t.ends_with('k')), "{y_ticks:?}");
        assert!(texts(&d, "title")[0].contains("cliff"));
        assert_eq!(
            texts(&d, "subtitle")[0],
            "this machine <2 cores> & \"noisy\""
        );
        let kinds: Vec<&str> = d
            .descendants()
            .filter_map(|n| n.attribute("data-kind"))
            .collect();
        assert_eq!(kinds, ["peak", "cliff"]);
        assert!(svg.contains("peak 104,544/s at 256"));
        assert_eq!(
            d.descendants()
                .filter(|n| n.attribute("class") == Some("band"))
                .count(),
            1
        );
        // Points increase left to right on a log axis: 16->64 and 64->256 equal spacing.
        let cx: Vec<f64> = d
            .descendants()
            .filter(|n| n.attribute("class") == Some("point"))
            .map(|n| n.attribute("cx").unwrap().parse().unwrap())
            .collect();
        assert!((cx[1] - cx[0] - (cx[2] - cx[1])).abs() < 0.2);
    }

    #[test]
    fn tradeoff_chart_has_two_axes_and_series() {
        let rows: Vec<TradeoffRow> = [
            (16, 50_154.0, 146, 210.0),
            (64, 83_638.0, 36, 407.2),
            (256, 104_544.0, 9, 90.4),
        ]
        .iter()
        .map(|&(n, t, u, e)| TradeoffRow {
            num_envs: n,
            env_steps_per_sec: t,
            gradient_updates: u,
            eval_return: e,
        })
        .collect();
        let svg = tradeoff_chart(&rows, Some(350.0), None).unwrap();
        let d = doc(&svg);
        assert_eq!(vertices(&series(&d, "eval_return")[0]), 3);
        assert_eq!(vertices(&series(&d, "env_steps_per_sec")[0]), 3);
        assert_eq!(markers(&d, "eval_return"), 3);
        assert!(d
            .descendants()
            .any(|n| n.attribute("data-axis") == Some("right")));
        assert_eq!(texts(&d, "y-label").len(), 2);
        assert!(svg.contains("36 updates") && svg.contains("solved at 350"));
    }

    #[test]
    fn learning_curve_breaks_on_missing_returns() {
        let its: Vec<IterationStats> = (0..10)
            .map(|i| IterationStats {
                iteration: i,
                env_steps: u64::from(i) * 1000,
                episode_return_mean: if i == 4 {
                    None
                } else {
                    Some(10.0 + 40.0 * f64::from(i))
                },
                eval_return: if i % 5 == 4 {
                    Some(50.0 * f64::from(i))
                } else {
                    None
                },
                env_steps_per_sec: 1e4,
                policy_loss: None,
                value_loss: None,
                entropy: None,
                approx_kl: None,
            })
            .collect();
        let svg = learning_curve_chart(&its, Some(407.2), Some(350.0)).unwrap();
        let d = doc(&svg);
        let s = series(&d, "episode_return");
        assert_eq!(vertices(&s[0]), 9);
        // The gap starts a new sub-path.
        assert_eq!(s[0].attribute("d").unwrap().matches('M').count(), 2);
        // Two evals during training plus the final one.
        assert_eq!(markers(&d, "eval_return"), 3);
        assert_eq!(
            series(&d, "eval_return")[0].attribute("stroke-width"),
            Some("0")
        );
        let area = d
            .descendants()
            .find(|n| n.attribute("class") == Some("plot-area"))
            .unwrap();
        assert_eq!(area.attribute("data-x-scale"), Some("linear"));
        let xmin: f64 = area.attribute("data-x-min").unwrap().parse().unwrap();
        let xmax: f64 = area.attribute("data-x-max").unwrap().parse().unwrap();
        assert!(
            (xmin + 0.18).abs() < 1e-9 && (xmax - 9.18).abs() < 1e-9,
            "{xmin} {xmax}"
        );
        assert!(d
            .descendants()
            .any(|n| n.attribute("class") == Some("cursor")));
        // Iteration 9 has a return, but the axis must still cover all 10 iterations.
        let mut its = its;
        its[9].episode_return_mean = None;
        its[9].eval_return = None;
        let svg2 = learning_curve_chart(&its, None, None).unwrap();
        let d2 = doc(&svg2);
        let area = d2
            .descendants()
            .find(|n| n.attribute("class") == Some("plot-area"))
            .unwrap();
        let xmax: f64 = area.attribute("data-x-max").unwrap().parse().unwrap();
        assert!(xmax > 9.0 && xmax < 9.5, "{xmax}");
        assert!(svg.contains("final eval 407.2"));
        // Returns only every 50th iteration (no terminations, short
        // rollouts): each is a marker, as the line has no segment to draw.
        let sparse: Vec<IterationStats> = (1..=200)
            .map(|i| IterationStats {
                iteration: i,
                env_steps: u64::from(i) * 1000,
                episode_return_mean: (i % 50 == 0).then(|| f64::from(i)),
                eval_return: None,
                env_steps_per_sec: 1e4,
                policy_loss: None,
                value_loss: None,
                entropy: None,
                approx_kl: None,
            })
            .collect();
        let svg3 = learning_curve_chart(&sparse, None, None).unwrap();
        let d3 = doc(&svg3);
        assert_eq!(markers(&d3, "episode_return"), 4);
        // A dense curve over more than 60 iterations keeps its line alone.
        let mut dense = sparse;
        for s in &mut dense {
            s.episode_return_mean = Some(f64::from(s.iteration));
        }
        let svg4 = learning_curve_chart(&dense, None, None).unwrap();
        let d4 = doc(&svg4);
        assert_eq!(markers(&d4, "episode_return"), 0);
    }

    #[test]
    fn errors_and_edge_cases() {
        let mut c = Chart::new("empty", "x", "y");
        assert_eq!(c.to_svg(), Err(PlotError::NoData("empty".into())));
        c.series
            .push(Series::new("s", "s", vec![(f64::NAN, 1.0)], "red"));
        assert!(c.to_svg().is_err());
        c.series[0].points = vec![(0.0, 5.0)];
        c.x_scale = XScale::Log2;
        assert!(matches!(c.to_svg(), Err(PlotError::NonPositiveLogX { .. })));
        // A single point on a linear axis still renders (degenerate range padded).
        c.x_scale = XScale::Linear;
        let svg = c.to_svg().unwrap();
        assert_eq!(markers(&doc(&svg), "s"), 1);
    }

    #[test]
    fn tick_formatting() {
        assert_eq!(fmt_tick(40_000.0, 20_000.0), "40k");
        assert_eq!(fmt_tick(1_500_000.0, 500_000.0), "1.5M");
        assert_eq!(fmt_tick(120_000.0, 20_000.0), "120k");
        assert_eq!(fmt_tick(350.0, 50.0), "350");
        assert_eq!(fmt_tick(0.25, 0.25), "0.25");
        assert_eq!(fmt_tick(0.5, 0.1), "0.5");
        assert_eq!(fmt_tick(2500.0, 500.0), "2.5k");
        let t = linear_ticks(3.0, 97.0, 5, true);
        assert_eq!(t.ticks, [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(esc("a<b>&\"'"), "a&lt;b&gt;&amp;&quot;&#39;");
    }
}
