//! The seeded band: RL results are judged over many seeds, not one run.
//! `horde seeds` trains the same config once per seed; this module holds the
//! per-seed rows, the band's summary (median, quartiles, range, and the
//! medians of consecutive groups of five seeds, which show how far a
//! five-seed median moves), the text table, the JSON report and its chart
//! (eval return against the seed's rank, optionally next to another
//! system's band, e.g. the JAX/MJX reference's), and the learning curves
//! over the seeds (median and quartiles per iteration).

use crate::svg::{
    has_isolated_points, Annotation, Chart, PlotError, RefLine, Series, YAxis, PALETTE,
};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Size of the consecutive seed groups whose medians are reported.
pub const GROUP: usize = 5;

/// Errors for seed-band data.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BandError {
    /// No seeds were given.
    #[error("no seeds given (e.g. --seeds 0-19)")]
    Empty,
    /// The same seed appears twice.
    #[error("seed {0} appears more than once")]
    Duplicate(u64),
    /// A seed list entry could not be read.
    #[error("bad seed list entry {entry:?}: {why} (expected e.g. 0-19 or 0,3,7)")]
    BadList {
        /// The entry.
        entry: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// An eval return that is not finite.
    #[error("eval return of seed {seed} is not finite ({value})")]
    BadValue {
        /// The seed.
        seed: u64,
        /// The value.
        value: f64,
    },
    /// The file is not a seed-band report.
    #[error("not a horde-seeds report (format {0:?})")]
    Format(String),
}

/// Parses a seed list: comma-separated seeds or inclusive ranges `a-b`
/// (`0-19`, `0,3,7`, `0-4,10-14`). Rejects empty entries (so an empty
/// list), reversed ranges and duplicates.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, BandError> {
    let mut out = Vec::new();
    for entry in text.split(',').map(str::trim) {
        let bad = |why| BandError::BadList {
            entry: entry.into(),
            why,
        };
        if entry.is_empty() {
            return Err(bad("empty entry"));
        }
        let num = |s: &str| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| bad("not a non-negative integer"))
        };
        match entry.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if b < a {
                    return Err(bad("range end below its start"));
                }
                if b - a >= 100_000 {
                    return Err(bad("more than 100000 seeds"));
                }
                out.extend(a..=b);
            }
            None => out.push(num(entry)?),
        }
    }
    let mut sorted = out.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(BandError::Duplicate(w[0]));
    }
    Ok(out)
}

/// Clock-dependent figures of one run (never compared between runs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SeedTiming {
    /// Seconds in training iterations.
    pub train_s: f64,
    /// Seconds of the whole run (set-up, training, evaluation).
    pub wall_s: f64,
    /// Env steps per second over the training iterations.
    pub env_steps_per_sec: f64,
}

/// One seed's training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedRow {
    /// The seed.
    pub seed: u64,
    /// Mean return of the final deterministic evaluation.
    pub eval_return: f64,
    /// SHA-256 of the final parameters (as `horde train` reports it).
    #[serde(default)]
    pub final_params_sha256: String,
    /// Mean training episode return per iteration (`None`: no episode ended).
    #[serde(default)]
    pub episode_return: Vec<Option<f64>>,
    /// Timing of the run.
    #[serde(default)]
    pub timing: SeedTiming,
}

/// The median of one group of consecutive seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroupMedian {
    /// First seed of the group.
    pub first_seed: u64,
    /// Last seed of the group.
    pub last_seed: u64,
    /// Median eval return of the group.
    pub median: f64,
}

/// Summary of the eval returns over the seeds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BandSummary {
    /// Number of seeds.
    pub seeds: usize,
    /// Median eval return.
    pub median: f64,
    /// Mean eval return.
    pub mean: f64,
    /// First quartile (linear interpolation, as numpy's default).
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
    /// Lowest eval return.
    pub min: f64,
    /// Highest eval return.
    pub max: f64,
    /// Medians of consecutive groups of [`GROUP`] rows, in seed order
    /// (complete groups only).
    pub group_medians: Vec<GroupMedian>,
}

/// The `q`-quantile of sorted values (linear interpolation between order
/// statistics, numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

impl BandSummary {
    /// Summarises rows (in the given order for the groups).
    pub fn of(rows: &[SeedRow]) -> BandSummary {
        let mut v: Vec<f64> = rows.iter().map(|r| r.eval_return).collect();
        v.sort_by(f64::total_cmp);
        let group_medians = rows
            .chunks_exact(GROUP)
            .map(|g| {
                let mut e: Vec<f64> = g.iter().map(|r| r.eval_return).collect();
                e.sort_by(f64::total_cmp);
                GroupMedian {
                    first_seed: g[0].seed,
                    last_seed: g[GROUP - 1].seed,
                    median: quantile(&e, 0.5),
                }
            })
            .collect();
        BandSummary {
            seeds: v.len(),
            median: quantile(&v, 0.5),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            q1: quantile(&v, 0.25),
            q3: quantile(&v, 0.75),
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            group_medians,
        }
    }

    /// One line: `median 328.0, mean 329.2, quartiles 247.3-399.2, range 150.2-500.0 over 100 seeds`.
    pub fn line(&self) -> String {
        format!(
            "median {:.1}, mean {:.1}, quartiles {:.1}-{:.1}, range {:.1}-{:.1} over {} seed{}",
            self.median,
            self.mean,
            self.q1,
            self.q3,
            self.min,
            self.max,
            self.seeds,
            if self.seeds == 1 { "" } else { "s" }
        )
    }
}

/// Seed-by-seed agreement of two bands over the seeds both ran. Meaningful
/// when a seed names the same random numbers in both, as in horde and the
/// JAX/MJX reference: their runs are then the same computation up to f32
/// rounding, and this shows how long they stay the same before the rounding
/// differences grow (training is chaotic) and the runs decorrelate.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    /// Number of seeds in both bands.
    pub seeds: usize,
    /// Per iteration (index 0 = iteration 1): the number of common seeds
    /// whose mean training return agrees (to 1e-4 relative, or no episode
    /// ended in either), as long as both bands have that iteration.
    pub same_train_return: Vec<usize>,
    /// Pearson correlation of the eval returns over the common seeds (NaN
    /// if either side is constant).
    pub eval_correlation: f64,
}

impl Paired {
    /// Pairs `a`'s rows with `b`'s by seed; `None` with fewer than 2 common seeds.
    pub fn of(a: &SeedReport, b: &SeedReport) -> Option<Paired> {
        let pairs: Vec<(&SeedRow, &SeedRow)> = a
            .rows
            .iter()
            .filter_map(|ra| {
                b.rows
                    .iter()
                    .find(|rb| rb.seed == ra.seed)
                    .map(|rb| (ra, rb))
            })
            .collect();
        if pairs.len() < 2 {
            return None;
        }
        let iters = pairs
            .iter()
            .map(|(x, y)| x.episode_return.len().min(y.episode_return.len()))
            .min()
            .unwrap_or(0);
        let same = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-4 * y.abs().max(1.0),
            (None, None) => true,
            _ => false,
        };
        let same_train_return = (0..iters)
            .map(|t| {
                pairs
                    .iter()
                    .filter(|(x, y)| same(x.episode_return[t], y.episode_return[t]))
                    .count()
            })
            .collect();
        let n = pairs.len() as f64;
        let (ma, mb) = (
            pairs.iter().map(|(x, _)| x.eval_return).sum::<f64>() / n,
            pairs.iter().map(|(_, y)| y.eval_return).sum::<f64>() / n,
        );
        let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
        for (x, y) in &pairs {
            let (da, db) = (x.eval_return - ma, y.eval_return - mb);
            sab += da * db;
            saa += da * da;
            sbb += db * db;
        }
        Some(Paired {
            seeds: pairs.len(),
            same_train_return,
            eval_correlation: sab / (saa * sbb).sqrt(),
        })
    }

    /// The first iteration (1-based) at which fewer than half of the seeds
    /// still agree, if any.
    pub fn half_diverged_at(&self) -> Option<usize> {
        self.same_train_return
            .iter()
            .position(|&k| 2 * k < self.seeds)
            .map(|t| t + 1)
    }

    /// One line: `same training return as OTHER in 200 of 200 common seeds at
    /// iteration 1, 180 at 5, ...; half have diverged by iteration 11; eval
    /// returns correlate 0.03`.
    pub fn line(&self, other: &str) -> String {
        let last = self.same_train_return.len();
        let mut marks: Vec<usize> = [1, 5, 10, 20, 30]
            .into_iter()
            .filter(|&t| t <= last)
            .collect();
        if last > 0 && marks.last() != Some(&last) {
            marks.push(last);
        }
        let mut out = format!(
            "paired by seed with {other} ({} common seeds): ",
            self.seeds
        );
        if marks.is_empty() {
            out.push_str("no training returns to compare");
        } else {
            out.push_str("same training return in ");
            let parts: Vec<String> = marks
                .iter()
                .enumerate()
                .map(|(k, &t)| {
                    let n = self.same_train_return[t - 1];
                    if k == 0 {
                        format!("{n} at iteration {t}")
                    } else {
                        format!("{n} at {t}")
                    }
                })
                .collect();
            out.push_str(&parts.join(", "));
            if let Some(t) = self.half_diverged_at() {
                out.push_str(&format!("; half have diverged by iteration {t}"));
            }
        }
        out.push_str(&format!(
            "; eval returns correlate {:.2}",
            self.eval_correlation
        ));
        out
    }
}

/// The JSON document `horde seeds --json` writes (and `--compare` reads).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedReport {
    /// Always `"horde-seeds"`.
    pub format: String,
    /// Format version, currently 1.
    #[serde(default = "one")]
    pub version: u32,
    /// What produced the runs (e.g. `horde 0.1.0`, or the reference's name).
    pub label: String,
    /// Task name.
    #[serde(default)]
    pub task: String,
    /// Return at which the task counts as solved, if it has one.
    #[serde(default)]
    pub solve_threshold: Option<f64>,
    /// Summary of the eval returns (recomputed from the rows when read).
    #[serde(default)]
    pub summary: BandSummary,
    /// Config, device, threads and other context.
    #[serde(default)]
    pub meta: serde_json::Value,
    /// One row per seed, in the order run.
    pub rows: Vec<SeedRow>,
}

impl SeedReport {
    /// Builds a report; rejects empty, duplicate or non-finite rows.
    pub fn new(
        label: &str,
        task: &str,
        solve_threshold: Option<f64>,
        meta: serde_json::Value,
        rows: Vec<SeedRow>,
    ) -> Result<SeedReport, BandError> {
        check_rows(&rows)?;
        Ok(SeedReport {
            format: "horde-seeds".into(),
            version: 1,
            label: label.into(),
            task: task.into(),
            solve_threshold,
            summary: BandSummary::of(&rows),
            meta,
            rows,
        })
    }

    /// Reads a report (e.g. for `--compare`), checking its format and rows;
    /// the summary is recomputed from the rows.
    pub fn from_json(text: &str) -> Result<SeedReport, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("");
        if format != "horde-seeds" {
            return Err(BandError::Format(format.into()).to_string());
        }
        let mut r: SeedReport = serde_json::from_value(v).map_err(|e| e.to_string())?;
        check_rows(&r.rows).map_err(|e| e.to_string())?;
        r.summary = BandSummary::of(&r.rows);
        Ok(r)
    }

    /// The text table: one line per seed, the summary, the group medians.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>8}{:>14}{:>16}",
            "seed", "eval return", "train return"
        );
        for r in &self.rows {
            // Mean return of the episodes that ended in the last iteration.
            let last = r.episode_return.last().copied().flatten();
            let train = last.map_or("-".to_string(), |v: f64| format!("{v:.1}"));
            let _ = writeln!(s, "{:>8}{:>14.1}{:>16}", r.seed, r.eval_return, train);
        }
        let _ = writeln!(s, "{}: {}", self.label, self.summary.line());
        if self.summary.group_medians.len() > 1 {
            let g: Vec<String> = self
                .summary
                .group_medians
                .iter()
                .map(|g| format!("{:.1}", g.median))
                .collect();
            let count = g.len();
            let (min, max) = self
                .summary
                .group_medians
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), g| {
                    (a.min(g.median), b.max(g.median))
                });
            let _ = writeln!(
                s,
                "medians of the {count} groups of {GROUP} consecutive seeds: {} (spread {:.1}-{:.1})",
                g.join(" "),
                min,
                max
            );
        }
        s
    }

    /// Eval return against the seed's rank (Hazen positions, so bands of
    /// different sizes line up), with the median marked; `compare` is drawn
    /// alongside, dashed.
    pub fn svg(&self, compare: Option<&SeedReport>) -> Result<String, PlotError> {
        let mut c = Chart::new(
            &format!("Eval return over {} seeds", self.summary.seeds),
            "seeds, ranked by eval return (percentile)",
            "eval return",
        );
        let other_median = compare.map(|c| c.summary.median);
        let mut subtitle = Vec::new();
        for (k, r) in std::iter::once(self).chain(compare).enumerate() {
            let mut v: Vec<f64> = r.rows.iter().map(|r| r.eval_return).collect();
            v.sort_by(f64::total_cmp);
            let n = v.len() as f64;
            let points = v
                .iter()
                .enumerate()
                .map(|(i, &y)| (100.0 * (i as f64 + 0.5) / n, y))
                .collect();
            let mut s = Series::new(
                &format!("band-{k}"),
                &format!("{} ({} seeds)", r.label, v.len()),
                points,
                PALETTE[k % PALETTE.len()],
            );
            s.markers = v.len() <= 200;
            s.dashed = k > 0;
            c.series.push(s);
            c.annotations.push(Annotation {
                x: 50.0,
                y: r.summary.median,
                axis: YAxis::Left,
                text: format!("median {:.1}", r.summary.median),
                kind: format!("median-{k}"),
                // The lower of two medians is labelled below its point.
                below: match (k, other_median) {
                    (0, Some(m)) => r.summary.median < m,
                    (0, None) => false,
                    _ => r.summary.median <= self.summary.median,
                },
                ring: true,
            });
            let s = &r.summary;
            subtitle.push(format!(
                "{}: median {:.1}, IQR {:.1}-{:.1}",
                r.label, s.median, s.q1, s.q3
            ));
        }
        c.subtitle = Some(subtitle.join(" · "));
        if let Some(t) = self.solve_threshold {
            c.ref_lines.push(RefLine {
                y: t,
                axis: YAxis::Left,
                label: format!("solve · {t}"),
            });
        }
        c.to_svg()
    }
}

/// Per iteration, the (q1, median, q3) over seeds of the training episode
/// return (rows without a value at that iteration are left out; `None`
/// where no row has one).
pub fn curve_quartiles(rows: &[SeedRow]) -> Vec<Option<(f64, f64, f64)>> {
    let len = rows
        .iter()
        .map(|r| r.episode_return.len())
        .max()
        .unwrap_or(0);
    (0..len)
        .map(|i| {
            let mut v: Vec<f64> = rows
                .iter()
                .filter_map(|r| r.episode_return.get(i).copied().flatten())
                .collect();
            v.sort_by(f64::total_cmp);
            (!v.is_empty()).then(|| (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75)))
        })
        .collect()
}

impl SeedReport {
    /// The learning curves over the seeds: per iteration the median training
    /// episode return (solid) and its quartiles (dashed), for this band and
    /// for `compare`.
    pub fn curve_svg(&self, compare: Option<&SeedReport>) -> Result<String, PlotError> {
        let mut c = Chart::new(
            "Training episode return over seeds",
            "training iteration",
            "training episode return",
        );
        c.height = 360.0;
        let mut subtitle = Vec::new();
        for (k, r) in std::iter::once(self).chain(compare).enumerate() {
            let q = curve_quartiles(&r.rows);
            let color = PALETTE[k % PALETTE.len()];
            let pick = |f: fn(&(f64, f64, f64)) -> f64| -> Vec<(f64, f64)> {
                q.iter()
                    .enumerate()
                    .map(|(i, v)| ((i + 1) as f64, v.as_ref().map_or(f64::NAN, f)))
                    .collect()
            };
            let n = r.rows.len();
            let mut med = Series::new(
                &format!("median-{k}"),
                &format!("{} median ({n} seeds)", r.label),
                pick(|v| v.1),
                color,
            );
            // Lone values (iterations on either side with no finished
            // episode) would draw nothing as a line.
            med.markers = has_isolated_points(&med.points);
            c.series.push(med);
            for (id, f) in [
                ("q1", (|v: &(f64, f64, f64)| v.0) as fn(&_) -> f64),
                ("q3", |v| v.2),
            ] {
                // No legend entry: the subtitle says what dashed lines are.
                let mut s = Series::new(&format!("{id}-{k}"), "", pick(f), color);
                s.markers = has_isolated_points(&s.points);
                s.dashed = true;
                c.series.push(s);
            }
            subtitle.push(format!("{}: {n} seeds", r.label));
        }
        c.subtitle = Some(format!(
            "{} · solid: median, dashed: quartiles",
            subtitle.join(", ")
        ));
        c.to_svg()
    }
}

fn one() -> u32 {
    1
}

fn check_rows(rows: &[SeedRow]) -> Result<(), BandError> {
    if rows.is_empty() {
        return Err(BandError::Empty);
    }
    let mut seeds: Vec<u64> = rows.iter().map(|r| r.seed).collect();
    seeds.sort_unstable();
    if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
        return Err(BandError::Duplicate(w[0]));
    }
    if let Some(r) = rows.iter().find(|r| !r.eval_return.is_finite()) {
        return Err(BandError::BadValue {
            seed: r.seed,
            value: r.eval_return,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(
        label: &str,
        solve: Option<f64>,
        rows: Vec<SeedRow>,
    ) -> Result<SeedReport, BandError> {
        SeedReport::new(label, "cartpole", solve, serde_json::Value::Null, rows)
    }

    fn row(seed: u64, eval_return: f64) -> SeedRow {
        SeedRow {
            seed,
            eval_return,
            final_params_sha256: String::new(),
            episode_return: vec![None, Some(20.0), Some(eval_return / 2.0)],
            timing: SeedTiming::default(),
        }
    }

    #[test]
    fn paired_counts_agreeing_seeds_per_iteration() {
        let a = report(
            "a",
            None,
            (0..4).map(|s| row(s, 100.0 + s as f64)).collect(),
        )
        .unwrap();
        let mut rows: Vec<SeedRow> = (1..6).map(|s| row(s, 300.0 - s as f64)).collect();
        rows[0].episode_return = vec![None, Some(20.0), Some(50.5)]; // seed 1 agrees to the end
        rows[1].episode_return = vec![None, Some(20.00001), Some(7.0)]; // seed 2 until iteration 2
        rows[2].episode_return = vec![Some(3.0), Some(20.0), Some(1.0)]; // seed 3 at iteration 2 only
        let b = report("b", None, rows).unwrap();
        let p = Paired::of(&a, &b).unwrap();
        assert_eq!(p.seeds, 3);
        assert_eq!(p.same_train_return, vec![2, 3, 1]);
        assert_eq!(p.half_diverged_at(), Some(3));
        // eval returns 101, 102, 103 against 299, 298, 297: perfectly anti-correlated
        assert!((p.eval_correlation + 1.0).abs() < 1e-12);
        assert_eq!(
            p.line("b"),
            "paired by seed with b (3 common seeds): same training return in 2 at iteration 1, \
             1 at 3; half have diverged by iteration 3; eval returns correlate -1.00"
        );
        let c = report("c", None, vec![row(9, 1.0)]).unwrap();
        assert_eq!(Paired::of(&a, &c), None);
    }

    #[test]
    fn seed_lists() {
        assert_eq!(parse_seeds("0-4").unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        assert_eq!(parse_seeds("0-1, 10-11,5").unwrap(), vec![0, 1, 10, 11, 5]);
        for bad in ["", "1,", "a", "-3", "4-2", "1-x", "0-4,3", "0-100000"] {
            assert!(parse_seeds(bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(parse_seeds("0-4,3"), Err(BandError::Duplicate(3)));
    }

    #[test]
    fn quantiles_follow_numpy() {
        // numpy.quantile([1, 2, 3, 4], [0.25, 0.5, 0.75]) = [1.75, 2.5, 3.25]
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.75), 3.25);
        assert_eq!(quantile(&[5.0], 0.3), 5.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn summary_and_groups() {
        // Seeds 0-11: two complete groups of five, two seeds left over.
        let evals = [
            458.1, 335.4, 265.6, 265.2, 250.4, 500.0, 361.6, 353.7, 211.0, 360.5, 100.0, 200.0,
        ];
        let rows: Vec<SeedRow> = evals
            .iter()
            .enumerate()
            .map(|(i, &e)| row(i as u64, e))
            .collect();
        let s = BandSummary::of(&rows);
        assert_eq!(s.seeds, 12);
        assert_eq!((s.min, s.max), (100.0, 500.0));
        assert_eq!(s.median, (265.6 + 335.4) / 2.0);
        let g: Vec<(u64, u64, f64)> = s
            .group_medians
            .iter()
            .map(|g| (g.first_seed, g.last_seed, g.median))
            .collect();
        assert_eq!(g, vec![(0, 4, 265.6), (5, 9, 360.5)]);
        assert!((s.mean - evals.iter().sum::<f64>() / 12.0).abs() < 1e-12);
    }

    #[test]
    fn report_validates_rows_and_round_trips() {
        assert_eq!(report("x", None, vec![]), Err(BandError::Empty));
        let dup = vec![row(1, 10.0), row(1, 20.0)];
        assert_eq!(report("x", None, dup), Err(BandError::Duplicate(1)));
        let nan = vec![row(1, f64::NAN)];
        assert!(report("x", None, nan).is_err());
        let rows: Vec<SeedRow> = (0..10).map(|s| row(s, 100.0 + s as f64 * 10.0)).collect();
        let r = report("horde", Some(350.0), rows).unwrap();
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(SeedReport::from_json(&text).unwrap(), r);
        let table = r.table();
        assert!(table.contains("horde: median 145.0, mean 145.0"), "{table}");
        assert!(
            table.contains("groups of 5 consecutive seeds: 120.0 170.0"),
            "{table}"
        );
        assert!(
            table.contains("       9         190.0            95.0"),
            "{table}"
        );
        // A minimal hand-written file (label and rows of seed and eval_return) is accepted.
        let minimal = r#"{"format":"horde-seeds","label":"ref",
            "rows":[{"seed":0,"eval_return":500.0},{"seed":1,"eval_return":271.2}]}"#;
        let m = SeedReport::from_json(minimal).unwrap();
        assert_eq!(m.summary.median, (500.0 + 271.2) / 2.0);
        let err = SeedReport::from_json(&text.replace("horde-seeds", "horde-sweep")).unwrap_err();
        assert!(err.contains("not a horde-seeds report"), "{err}");
        let err = SeedReport::from_json(r#"{"format":"horde-seeds","label":"x","rows":[]}"#);
        assert_eq!(err.unwrap_err(), BandError::Empty.to_string());
    }

    #[test]
    fn chart_draws_both_bands() {
        let rows: Vec<SeedRow> = (0..10).map(|s| row(s, 100.0 + s as f64 * 10.0)).collect();
        let a = report("horde", Some(350.0), rows).unwrap();
        let rows: Vec<SeedRow> = (0..4).map(|s| row(s, 300.0 + s as f64)).collect();
        let b = report("reference", None, rows).unwrap();
        let svg = a.svg(Some(&b)).unwrap();
        assert!(svg.contains("data-series=\"band-0\"") && svg.contains("data-series=\"band-1\""));
        assert!(
            svg.contains("median 145.0") && svg.contains("median 301.5"),
            "{svg}"
        );
        assert!(svg.contains("reference (4 seeds)"));
        let curves = a.curve_svg(Some(&b)).unwrap();
        for id in ["median-0", "q1-0", "q3-0", "median-1", "q1-1", "q3-1"] {
            assert!(curves.contains(&format!("data-series=\"{id}\"")), "{id}");
        }
    }

    #[test]
    fn curves_with_lone_returns_get_markers() {
        // Returns only every 50th iteration (no terminations, 20-step
        // rollouts): a line through the gaps draws nothing, markers do.
        let mut rows: Vec<SeedRow> = (0..3).map(|s| row(s, 100.0)).collect();
        for r in &mut rows {
            r.episode_return = (1..=200)
                .map(|i| (i % 50 == 0).then_some(i as f64))
                .collect();
        }
        let a = report("sparse", None, rows).unwrap();
        let svg = a.curve_svg(None).unwrap();
        let points = |id: &str| {
            let g = svg
                .split("<g class=\"markers\"")
                .find(|g| g.starts_with(&format!(" data-series=\"{id}\"")));
            g.map_or(0, |g| {
                g.split("</g>")
                    .next()
                    .unwrap()
                    .matches("class=\"point\"")
                    .count()
            })
        };
        assert_eq!(points("median-0"), 4, "{svg}");
        assert_eq!(points("q1-0"), 4);
        // Dense curves keep their lines alone.
        let dense = report(
            "dense",
            None,
            (0..3).map(|s| row(s, 100.0 + s as f64)).collect(),
        );
        let svg = dense.unwrap().curve_svg(None).unwrap();
        assert!(!svg.contains("class=\"markers\""), "{svg}");
    }

    #[test]
    fn curve_quartiles_skip_missing_values() {
        let mut rows: Vec<SeedRow> = (0..4).map(|s| row(s, 100.0 * (s + 1) as f64)).collect();
        rows[3].episode_return.push(Some(7.0));
        let q = curve_quartiles(&rows);
        assert_eq!(q.len(), 4);
        assert_eq!(q[0], None);
        assert_eq!(q[1], Some((20.0, 20.0, 20.0)));
        // eval / 2: 50, 100, 150, 200.
        assert_eq!(q[2], Some((87.5, 125.0, 162.5)));
        assert_eq!(q[3], Some((7.0, 7.0, 7.0)));
    }
}
