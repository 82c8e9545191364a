//! Reading a throughput sweep and a fixed-budget tradeoff: the peak, where
//! throughput stops growing (the plateau), whether it falls after the peak
//! (the wall-clock cliff), and the text tables / JSON reports the `horde sweep`
//! and `horde tradeoff` commands print and save.

use serde::{Deserialize, Serialize};

/// Default relative gain below which throughput counts as "no longer growing".
pub const DEFAULT_PLATEAU_GAIN: f64 = 0.10;
/// Default relative drop below the peak that counts as a fall (the cliff).
pub const DEFAULT_CLIFF_DROP: f64 = 0.10;

/// Errors for sweep and tradeoff data.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SweepError {
    /// No points were given.
    #[error("the sweep has no points")]
    Empty,
    /// A point has `num_envs == 0`.
    #[error("num_envs must be at least 1")]
    ZeroEnvs,
    /// The same `num_envs` appears twice.
    #[error("num_envs {0} appears more than once in the sweep")]
    Duplicate(usize),
    /// A throughput or timing that is NaN, infinite or negative.
    #[error("{what} for num_envs {num_envs} is not a finite non-negative number ({value})")]
    BadValue {
        /// Which quantity.
        what: &'static str,
        /// The row it belongs to.
        num_envs: usize,
        /// The offending value.
        value: f64,
    },
    /// A threshold outside (0, 1).
    #[error("threshold {0} must lie strictly between 0 and 1")]
    BadThreshold(f64),
}

/// One measured point: throughput at a number of parallel envs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Number of parallel environments.
    pub num_envs: usize,
    /// Environment steps per second of whole PPO iterations.
    pub env_steps_per_sec: f64,
}

/// A later point whose throughput fell clearly below the peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cliff {
    /// The first num_envs after the peak whose throughput is below
    /// `(1 - drop) * peak`.
    pub num_envs: usize,
    /// Its throughput.
    pub env_steps_per_sec: f64,
    /// Fraction lost relative to the peak (0.27 = 27 % slower than the peak).
    pub drop_from_peak: f64,
}

/// What a sweep shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepAnalysis {
    /// The point of highest throughput.
    pub peak: SweepPoint,
    /// The first num_envs that no larger num_envs beats by `plateau_gain`
    /// (relative) or more; `None` when even the second-largest point is beaten
    /// by that much, i.e. the sweep did not reach the plateau.
    pub plateau_at: Option<usize>,
    /// The relative gain threshold that defined the plateau.
    pub plateau_gain: f64,
    /// The first point after the peak that fell more than `cliff_drop` below
    /// it, if any.
    pub cliff: Option<Cliff>,
    /// The relative drop threshold that defined the cliff.
    pub cliff_drop: f64,
    /// True when the largest num_envs measured is the peak (still climbing, or
    /// flat at the top).
    pub peak_is_last: bool,
}

fn check_value(what: &'static str, num_envs: usize, value: f64) -> Result<(), SweepError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SweepError::BadValue {
            what,
            num_envs,
            value,
        })
    }
}

/// Sorts points by num_envs and rejects empty, zero, duplicate or non-finite data.
pub fn sorted_points(points: &[SweepPoint]) -> Result<Vec<SweepPoint>, SweepError> {
    if points.is_empty() {
        return Err(SweepError::Empty);
    }
    let mut v = points.to_vec();
    for p in &v {
        if p.num_envs == 0 {
            return Err(SweepError::ZeroEnvs);
        }
        check_value("env_steps_per_sec", p.num_envs, p.env_steps_per_sec)?;
    }
    v.sort_by_key(|p| p.num_envs);
    if let Some(w) = v.windows(2).find(|w| w[0].num_envs == w[1].num_envs) {
        return Err(SweepError::Duplicate(w[0].num_envs));
    }
    Ok(v)
}

/// Analyses a sweep with the default thresholds (10 % gain, 10 % drop).
pub fn analyse(points: &[SweepPoint]) -> Result<SweepAnalysis, SweepError> {
    analyse_with(points, DEFAULT_PLATEAU_GAIN, DEFAULT_CLIFF_DROP)
}

/// Analyses a sweep: the peak, the plateau (first N that no larger N beats by
/// `plateau_gain` or more), and the cliff (first N after the peak more than
/// `cliff_drop` below it). Points may come in any order.
pub fn analyse_with(
    points: &[SweepPoint],
    plateau_gain: f64,
    cliff_drop: f64,
) -> Result<SweepAnalysis, SweepError> {
    for t in [plateau_gain, cliff_drop] {
        if !(t > 0.0 && t < 1.0) {
            return Err(SweepError::BadThreshold(t));
        }
    }
    let v = sorted_points(points)?;
    let mut peak_idx = 0;
    for (i, p) in v.iter().enumerate() {
        if p.env_steps_per_sec > v[peak_idx].env_steps_per_sec {
            peak_idx = i;
        }
    }
    let peak = v[peak_idx];
    // The first point that no larger num_envs beats by `plateau_gain` or
    // more (not just its successor: one noisy flat step followed by a real
    // rise is not a plateau).
    let plateau_at = (0..v.len().saturating_sub(1))
        .find(|&i| {
            let limit = v[i].env_steps_per_sec * (1.0 + plateau_gain);
            v[i + 1..].iter().all(|p| p.env_steps_per_sec < limit)
        })
        .map(|i| v[i].num_envs);
    let cliff = v[peak_idx + 1..]
        .iter()
        .find(|p| p.env_steps_per_sec < peak.env_steps_per_sec * (1.0 - cliff_drop))
        .map(|p| Cliff {
            num_envs: p.num_envs,
            env_steps_per_sec: p.env_steps_per_sec,
            drop_from_peak: if peak.env_steps_per_sec > 0.0 {
                1.0 - p.env_steps_per_sec / peak.env_steps_per_sec
            } else {
                0.0
            },
        });
    Ok(SweepAnalysis {
        peak,
        plateau_at,
        plateau_gain,
        cliff,
        cliff_drop,
        peak_is_last: peak_idx + 1 == v.len(),
    })
}

impl SweepAnalysis {
    /// A one-line reading of the sweep for humans.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "peak: {} env-steps/sec at num_envs {}",
            fmt_thousands(self.peak.env_steps_per_sec.round() as u64),
            self.peak.num_envs
        );
        match self.plateau_at {
            Some(n) => s.push_str(&format!(
                "; throughput stops growing (<{:.0}% gain) after num_envs {n}",
                self.plateau_gain * 100.0
            )),
            None => s.push_str("; still growing at the largest num_envs measured"),
        }
        if let Some(c) = &self.cliff {
            s.push_str(&format!(
                "; falls {:.0}% below the peak by num_envs {} (the wall-clock cliff)",
                c.drop_from_peak * 100.0,
                c.num_envs
            ));
        }
        s
    }
}

/// Formats an integer with `,` thousands separators: `104544` -> `104,544`.
pub fn fmt_thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Formats a non-negative float rounded to an integer with thousands separators
/// (`"-"` for non-finite or negative values).
pub fn fmt_rate(x: f64) -> String {
    if x.is_finite() && x >= 0.0 {
        fmt_thousands(x.round() as u64)
    } else {
        "-".to_string()
    }
}

/// One row of `horde sweep`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Number of parallel environments.
    pub num_envs: usize,
    /// Median env-steps per second over the timed iterations.
    pub env_steps_per_sec: f64,
    /// Median seconds per whole PPO iteration (rollout + GAE + update).
    pub sec_per_iter: f64,
}

impl SweepRow {
    /// The (num_envs, throughput) point of this row.
    pub fn point(&self) -> SweepPoint {
        SweepPoint {
            num_envs: self.num_envs,
            env_steps_per_sec: self.env_steps_per_sec,
        }
    }
}

/// The JSON document `horde sweep --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepReport {
    /// Always `"horde-sweep"`.
    pub format: String,
    /// Format version, currently 1.
    pub version: u32,
    /// Task name, e.g. `"cartpole"`.
    pub task: String,
    /// Free-form description of how it was measured (machine, threads,
    /// repeats, num_steps...).
    #[serde(default)]
    pub meta: serde_json::Value,
    /// The measured rows, sorted by num_envs.
    pub rows: Vec<SweepRow>,
    /// The reading of the rows.
    pub analysis: SweepAnalysis,
}

impl SweepReport {
    /// Builds a report from measured rows (sorted and analysed here).
    pub fn new(
        task: &str,
        meta: serde_json::Value,
        rows: &[SweepRow],
    ) -> Result<SweepReport, SweepError> {
        for r in rows {
            check_value("sec_per_iter", r.num_envs, r.sec_per_iter)?;
        }
        let points: Vec<SweepPoint> = rows.iter().map(SweepRow::point).collect();
        let analysis = analyse(&points)?;
        let mut rows = rows.to_vec();
        rows.sort_by_key(|r| r.num_envs);
        Ok(SweepReport {
            format: "horde-sweep".into(),
            version: 1,
            task: task.into(),
            meta,
            rows,
            analysis,
        })
    }

    /// The (num_envs, throughput) series.
    pub fn points(&self) -> Vec<SweepPoint> {
        self.rows.iter().map(SweepRow::point).collect()
    }

    /// The text table (see [`format_sweep_table`]).
    pub fn table(&self) -> String {
        format_sweep_table(&self.rows, &self.analysis)
    }

    /// The throughput-vs-num_envs SVG (see [`crate::svg::throughput_chart`]),
    /// with the analysis as subtitle unless one is given.
    pub fn svg(&self, subtitle: Option<&str>) -> Result<String, crate::svg::PlotError> {
        let summary = self.analysis.summary();
        crate::svg::throughput_chart(
            &self.points(),
            &self.analysis,
            Some(subtitle.unwrap_or(&summary)),
        )
    }
}

/// The `horde sweep` table:
///
/// ```text
///  num_envs   env-steps/sec   sec/iter
///        16          50,154      0.041
///       256         104,544      0.313   <- peak
/// ```
///
/// with markers on the peak, the plateau start and the first point of the fall.
pub fn format_sweep_table(rows: &[SweepRow], analysis: &SweepAnalysis) -> String {
    let mut rows = rows.to_vec();
    rows.sort_by_key(|r| r.num_envs);
    let mut out = format!(
        "{:>9}   {:>13}   {:>8}\n",
        "num_envs", "env-steps/sec", "sec/iter"
    );
    for r in &rows {
        let mut marks = Vec::new();
        if r.num_envs == analysis.peak.num_envs {
            marks.push("peak".to_string());
        }
        if Some(r.num_envs) == analysis.plateau_at && r.num_envs != analysis.peak.num_envs {
            marks.push("plateau: more envs gain little".to_string());
        }
        if let Some(c) = &analysis.cliff {
            if c.num_envs == r.num_envs {
                marks.push(format!(
                    "throughput FALLS ({:.0}% below peak)",
                    c.drop_from_peak * 100.0
                ));
            }
        }
        let line = format!(
            "{:>9}   {:>13}   {:>8.3}",
            r.num_envs,
            fmt_rate(r.env_steps_per_sec),
            r.sec_per_iter
        );
        if marks.is_empty() {
            out.push_str(&line);
        } else {
            out.push_str(&format!("{line}   <- {}", marks.join(", ")));
        }
        out.push('\n');
    }
    out
}

/// One row of `horde tradeoff`: a full training run at a fixed env-step budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TradeoffRow {
    /// Number of parallel environments.
    pub num_envs: usize,
    /// Training throughput of the run.
    pub env_steps_per_sec: f64,
    /// PPO iterations (gradient updates of the policy) the budget allowed.
    pub gradient_updates: u64,
    /// Mean return of the final deterministic evaluation.
    pub eval_return: f64,
}

/// The JSON document `horde tradeoff --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TradeoffReport {
    /// Always `"horde-tradeoff"`.
    pub format: String,
    /// Format version, currently 1.
    pub version: u32,
    /// Task name.
    pub task: String,
    /// The env-step budget every run got.
    pub total_steps: u64,
    /// The seed of every run.
    pub seed: u64,
    /// Return at which the task counts as solved, if it has one.
    pub solve_threshold: Option<f64>,
    /// Free-form description of the runs.
    #[serde(default)]
    pub meta: serde_json::Value,
    /// Rows sorted by num_envs.
    pub rows: Vec<TradeoffRow>,
}

impl TradeoffReport {
    /// Builds a report; rows are validated and sorted by num_envs.
    pub fn new(
        task: &str,
        total_steps: u64,
        seed: u64,
        solve_threshold: Option<f64>,
        meta: serde_json::Value,
        rows: &[TradeoffRow],
    ) -> Result<TradeoffReport, SweepError> {
        if rows.is_empty() {
            return Err(SweepError::Empty);
        }
        for r in rows {
            if r.num_envs == 0 {
                return Err(SweepError::ZeroEnvs);
            }
            check_value("env_steps_per_sec", r.num_envs, r.env_steps_per_sec)?;
            if !r.eval_return.is_finite() {
                return Err(SweepError::BadValue {
                    what: "eval_return",
                    num_envs: r.num_envs,
                    value: r.eval_return,
                });
            }
        }
        let mut rows = rows.to_vec();
        rows.sort_by_key(|r| r.num_envs);
        if let Some(w) = rows.windows(2).find(|w| w[0].num_envs == w[1].num_envs) {
            return Err(SweepError::Duplicate(w[0].num_envs));
        }
        Ok(TradeoffReport {
            format: "horde-tradeoff".into(),
            version: 1,
            task: task.into(),
            total_steps,
            seed,
            solve_threshold,
            meta,
            rows,
        })
    }

    /// The text table (see [`format_tradeoff_table`]).
    pub fn table(&self) -> String {
        format_tradeoff_table(&self.rows, self.solve_threshold)
    }

    /// The eval-return-and-throughput SVG (see [`crate::svg::tradeoff_chart`]);
    /// the default subtitle names the task, budget and seed.
    pub fn svg(&self, subtitle: Option<&str>) -> Result<String, crate::svg::PlotError> {
        let default = format!(
            "{} · {} env-steps per run · seed {}",
            self.task,
            fmt_thousands(self.total_steps),
            self.seed
        );
        crate::svg::tradeoff_chart(
            &self.rows,
            self.solve_threshold,
            Some(subtitle.unwrap_or(&default)),
        )
    }
}

/// The `horde tradeoff` table:
///
/// ```text
///  num_envs   env-steps/s   gradient updates   eval return
///        64        83,638                 36         407.2   solves
/// ```
///
/// The fastest row is marked `fastest`, the best eval return `best`, and rows at
/// or above `solve_threshold` `solves`.
pub fn format_tradeoff_table(rows: &[TradeoffRow], solve_threshold: Option<f64>) -> String {
    let mut rows = rows.to_vec();
    rows.sort_by_key(|r| r.num_envs);
    let fastest = rows
        .iter()
        .map(|r| r.env_steps_per_sec)
        .fold(f64::NEG_INFINITY, f64::max);
    let best = rows
        .iter()
        .map(|r| r.eval_return)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut out = format!(
        "{:>9}   {:>11}   {:>16}   {:>11}\n",
        "num_envs", "env-steps/s", "gradient updates", "eval return"
    );
    for r in &rows {
        let mut marks = Vec::new();
        if r.env_steps_per_sec == fastest {
            marks.push("fastest");
        }
        if r.eval_return == best {
            marks.push("best");
        }
        if solve_threshold.is_some_and(|t| r.eval_return >= t) {
            marks.push("solves");
        }
        let line = format!(
            "{:>9}   {:>11}   {:>16}   {:>11.1}",
            r.num_envs,
            fmt_rate(r.env_steps_per_sec),
            fmt_thousands(r.gradient_updates),
            r.eval_return
        );
        if marks.is_empty() {
            out.push_str(&line);
        } else {
            out.push_str(&format!("{line}   <- {}", marks.join(", ")));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(usize, f64)]) -> Vec<SweepPoint> {
        v.iter()
            .map(|&(num_envs, env_steps_per_sec)| SweepPoint {
                num_envs,
                env_steps_per_sec,
            })
            .collect()
    }

    #[test]
    fn cpu_like_sweep_has_peak_plateau_and_cliff() {
        // The course's CPU laptop shape, given out of order.
        let p = pts(&[
            (1024, 76_387.0),
            (16, 50_154.0),
            (256, 104_544.0),
            (64, 83_638.0),
        ]);
        let a = analyse(&p).unwrap();
        assert_eq!(a.peak.num_envs, 256);
        // 64 -> 256 still gains 25 %, 256 -> 1024 loses: plateau starts at 256.
        assert_eq!(a.plateau_at, Some(256));
        let c = a.cliff.unwrap();
        assert_eq!(c.num_envs, 1024);
        assert!((c.drop_from_peak - (1.0 - 76_387.0 / 104_544.0)).abs() < 1e-12);
        assert!(!a.peak_is_last);
        let s = a.summary();
        assert!(s.contains("104,544") && s.contains("1024"), "{s}");
    }

    #[test]
    fn a_flat_step_before_a_real_rise_is_not_the_plateau() {
        // 16 -> 64 gains 3 %, but 256 is 15 % above 16 and 11 % above 64:
        // more envs still buy throughput until 256.
        let p = pts(&[
            (16, 506_000.0),
            (64, 521_000.0),
            (256, 580_000.0),
            (1024, 581_000.0),
        ]);
        let a = analyse(&p).unwrap();
        assert_eq!(a.plateau_at, Some(256));
        assert_eq!(a.peak.num_envs, 1024);
        assert_eq!(a.cliff, None);
    }

    #[test]
    fn gpu_like_sweep_keeps_growing() {
        let p = pts(&[
            (16, 1e4),
            (64, 4e4),
            (256, 1.5e5),
            (1024, 5e5),
            (4096, 1.6e6),
        ]);
        let a = analyse(&p).unwrap();
        assert_eq!(a.peak.num_envs, 4096);
        assert_eq!(a.plateau_at, None);
        assert_eq!(a.cliff, None);
        assert!(a.peak_is_last);
        assert!(a.summary().contains("still growing"));
    }

    #[test]
    fn flat_top_is_a_plateau_without_cliff() {
        // Gains: 64->256 +50 %, 256->1024 +5 % (plateau), 1024->4096 -5 % (no cliff at 10 %).
        let p = pts(&[(64, 100.0), (256, 150.0), (1024, 157.5), (4096, 149.6)]);
        let a = analyse(&p).unwrap();
        assert_eq!(a.plateau_at, Some(256));
        assert_eq!(a.peak.num_envs, 1024);
        assert_eq!(a.cliff, None);
        // With a stricter 2 % drop threshold the last point is a fall.
        let b = analyse_with(&p, 0.10, 0.02).unwrap();
        assert_eq!(b.cliff.unwrap().num_envs, 4096);
    }

    #[test]
    fn bad_sweeps_are_rejected() {
        assert_eq!(analyse(&[]), Err(SweepError::Empty));
        assert_eq!(analyse(&pts(&[(0, 1.0)])), Err(SweepError::ZeroEnvs));
        assert_eq!(
            analyse(&pts(&[(4, 1.0), (4, 2.0)])),
            Err(SweepError::Duplicate(4))
        );
        assert!(matches!(
            analyse(&pts(&[(4, f64::NAN)])),
            Err(SweepError::BadValue { num_envs: 4, .. })
        ));
        assert_eq!(
            analyse_with(&pts(&[(4, 1.0)]), 1.5, 0.1),
            Err(SweepError::BadThreshold(1.5))
        );
        let one = analyse(&pts(&[(4, 1.0)])).unwrap();
        assert_eq!(one.peak.num_envs, 4);
        assert_eq!(one.plateau_at, None);
    }

    #[test]
    fn thousands_separators() {
        assert_eq!(fmt_thousands(0), "0");
        assert_eq!(fmt_thousands(999), "999");
        assert_eq!(fmt_thousands(1000), "1,000");
        assert_eq!(fmt_thousands(104_544), "104,544");
        assert_eq!(fmt_thousands(1_234_567_890), "1,234,567,890");
        assert_eq!(fmt_rate(83_637.6), "83,638");
        assert_eq!(fmt_rate(f64::NAN), "-");
    }

    #[test]
    fn sweep_table_layout_and_markers() {
        let rows = vec![
            SweepRow {
                num_envs: 16,
                env_steps_per_sec: 50_154.0,
                sec_per_iter: 0.0408,
            },
            SweepRow {
                num_envs: 64,
                env_steps_per_sec: 83_638.0,
                sec_per_iter: 0.098,
            },
            SweepRow {
                num_envs: 256,
                env_steps_per_sec: 104_544.0,
                sec_per_iter: 0.313,
            },
            SweepRow {
                num_envs: 1024,
                env_steps_per_sec: 76_387.0,
                sec_per_iter: 1.716,
            },
        ];
        let report =
            SweepReport::new("cartpole", serde_json::json!({"repeats": 5}), &rows).unwrap();
        let t = report.table();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 5);
        assert_eq!(lines[0], " num_envs   env-steps/sec   sec/iter");
        assert_eq!(lines[1], "       16          50,154      0.041");
        assert!(lines[3].starts_with("      256         104,544      0.313   <- peak"));
        assert!(!lines[4].contains("1,716") && lines[4].contains("1.716"));
        assert!(lines[4].contains("FALLS (27% below peak)"), "{}", lines[4]);
        // Columns line up: every number ends at the same offsets as the header.
        for l in &lines[1..] {
            assert_eq!(&l[9..12], "   ");
        }
        // JSON round trip.
        let json = serde_json::to_string_pretty(&report).unwrap();
        let back: SweepReport = serde_json::from_str(&json).unwrap();
        assert_eq!(back, report);
        assert_eq!(back.format, "horde-sweep");
        assert_eq!(back.analysis.peak.num_envs, 256);
        let svg = report.svg(None).unwrap();
        assert!(
            svg.contains("data-series=\"env_steps_per_sec\"")
                && svg.contains("the wall-clock cliff")
        );
        assert!(SweepReport::new(
            "x",
            serde_json::Value::Null,
            &[SweepRow {
                num_envs: 1,
                env_steps_per_sec: 1.0,
                sec_per_iter: f64::INFINITY
            }]
        )
        .is_err());
    }

    #[test]
    fn tradeoff_table_layout_and_markers() {
        let rows = vec![
            TradeoffRow {
                num_envs: 256,
                env_steps_per_sec: 104_544.0,
                gradient_updates: 9,
                eval_return: 90.4,
            },
            TradeoffRow {
                num_envs: 16,
                env_steps_per_sec: 50_154.0,
                gradient_updates: 146,
                eval_return: 120.0,
            },
            TradeoffRow {
                num_envs: 64,
                env_steps_per_sec: 83_638.0,
                gradient_updates: 36,
                eval_return: 407.2,
            },
            TradeoffRow {
                num_envs: 1024,
                env_steps_per_sec: 76_387.0,
                gradient_updates: 2,
                eval_return: 21.0,
            },
        ];
        let r = TradeoffReport::new(
            "cartpole",
            300_000,
            0,
            Some(350.0),
            serde_json::Value::Null,
            &rows,
        )
        .unwrap();
        let t = r.table();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(
            lines[0],
            " num_envs   env-steps/s   gradient updates   eval return"
        );
        assert_eq!(
            lines[1],
            "       16        50,154                146         120.0"
        );
        assert_eq!(
            lines[2],
            "       64        83,638                 36         407.2   <- best, solves"
        );
        assert!(lines[3].ends_with("90.4   <- fastest"), "{}", lines[3]);
        assert_eq!(lines.len(), 5);
        let back: TradeoffReport =
            serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.rows[0].num_envs, 16);
        let svg = r.svg(None).unwrap();
        assert!(
            svg.contains("cartpole · 300,000 env-steps per run · seed 0"),
            "{svg}"
        );
        let mut dup = rows.clone();
        dup[1].num_envs = 256;
        assert_eq!(
            TradeoffReport::new("c", 1, 0, None, serde_json::Value::Null, &dup),
            Err(SweepError::Duplicate(256))
        );
    }
}
