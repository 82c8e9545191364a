//! The experiments users run, measured on real PPO iterations: the
//! throughput sweep over num_envs ([`time_iterations`]), the fixed-budget
//! tradeoff ([`train_at`]) and the seeded band ([`train_seed`]), plus the
//! pieces the commands share: up-front validation of every num_envs before
//! any work starts ([`plan_sweep`], [`plan_tradeoff`]) and the description of
//! the local machine ([`local_device`]).
//!
//! The measurements are turned into the reports of
//! [`crate::sweep_analysis`] with [`SweepMeasurement::row`] and
//! [`TradeoffRun::row`].

use crate::seed_band::{SeedRow, SeedTiming};
use crate::sweep_analysis::{fmt_thousands, SweepRow, TradeoffRow};
use horde_ppo::dist::Comm;
use horde_ppo::{ConfigError, EvalResult, PpoConfig, TrainError, Trainer};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

/// Errors of the experiments. Each names the num_envs value it concerns.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The num_envs list is empty.
    #[error("no num_envs values given (e.g. --num-envs 16,64,256)")]
    NoNumEnvs,
    /// The same num_envs appears twice in the list.
    #[error("num_envs {0} is listed more than once")]
    DuplicateNumEnvs(usize),
    /// Zero timed repeats were asked for.
    #[error("repeats must be at least 1")]
    ZeroRepeats,
    /// The config at one num_envs is impossible (e.g. the budget is smaller
    /// than one iteration at that num_envs).
    #[error("num_envs {num_envs}: {cause}")]
    Invalid {
        /// The offending num_envs.
        num_envs: usize,
        /// What the config validation said (names the parameter).
        cause: Box<ConfigError>,
    },
    /// Training failed at one num_envs.
    #[error("num_envs {num_envs}: {cause}")]
    Train {
        /// The num_envs being run.
        num_envs: usize,
        /// The trainer's error.
        cause: Box<TrainError>,
    },
    /// Training failed for one seed.
    #[error("seed {seed}: {cause}")]
    Seed {
        /// The seed being run.
        seed: u64,
        /// The trainer's error.
        cause: Box<TrainError>,
    },
}

/// One num_envs of the throughput sweep: medians over the timed iterations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepMeasurement {
    /// Parallel envs.
    pub num_envs: usize,
    /// Env steps per iteration (num_envs * num_steps).
    pub batch_size: usize,
    /// Env steps per second of whole iterations (rollout + GAE + update):
    /// `batch_size / sec_per_iter`.
    pub env_steps_per_sec: f64,
    /// Median seconds per whole iteration.
    pub sec_per_iter: f64,
    /// Median seconds in the rollout.
    pub rollout_s: f64,
    /// Median seconds in GAE + update.
    pub update_s: f64,
    /// Untimed warm-up iterations run first.
    pub warmup: usize,
    /// Whole iterations run back to back in each timed sample (see
    /// [`iterations_per_sample`]).
    pub iterations_per_sample: usize,
    /// Seconds per iteration of every timed sample (the sample's time over
    /// its iterations), in order.
    pub samples_s: Vec<f64>,
}

/// Iterations per timed sample at `batch_size` env steps per iteration: as
/// many as it takes to cover at least `sample_steps` env steps, and at least
/// one. With equal windows, short iterations (few envs) and long ones are
/// exposed alike to load from other processes: timing single 4 ms
/// iterations against single 60 ms ones favours the short ones whenever the
/// cores are shared, since a short one often runs between two preemptions.
pub fn iterations_per_sample(batch_size: usize, sample_steps: usize) -> usize {
    sample_steps.div_ceil(batch_size.max(1)).max(1)
}

impl SweepMeasurement {
    /// The row of the `horde sweep` table.
    pub fn row(&self) -> SweepRow {
        SweepRow {
            num_envs: self.num_envs,
            env_steps_per_sec: self.env_steps_per_sec,
            sec_per_iter: self.sec_per_iter,
        }
    }
}

/// One num_envs of the fixed-budget tradeoff: a whole training run and its
/// deterministic evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TradeoffRun {
    /// Parallel envs.
    pub num_envs: usize,
    /// Env steps actually taken: whole iterations only, so at most the budget.
    pub env_steps: u64,
    /// Env steps per second over the training iterations (eval excluded).
    pub env_steps_per_sec: f64,
    /// PPO iterations (rollout + update) the budget allowed.
    pub iterations: usize,
    /// Gradient (Adam) steps: iterations x update_epochs x num_minibatches.
    pub gradient_updates: usize,
    /// Mean return of the final deterministic evaluation.
    pub eval_return: f64,
    /// Seconds in training iterations.
    pub train_s: f64,
    /// Wall seconds of the whole run (set-up, training and evaluation).
    pub wall_s: f64,
}

impl TradeoffRun {
    /// The row of the `horde tradeoff` table.
    pub fn row(&self) -> TradeoffRow {
        TradeoffRow {
            num_envs: self.num_envs,
            env_steps_per_sec: self.env_steps_per_sec,
            gradient_updates: self.gradient_updates as u64,
            eval_return: self.eval_return,
        }
    }
}

/// Median of a non-empty slice (mean of the middle two for even lengths).
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Rejects an empty list and repeated values.
pub fn check_num_envs_list(list: &[usize]) -> Result<(), ExperimentError> {
    if list.is_empty() {
        return Err(ExperimentError::NoNumEnvs);
    }
    for (i, n) in list.iter().enumerate() {
        if list[..i].contains(n) {
            return Err(ExperimentError::DuplicateNumEnvs(*n));
        }
    }
    Ok(())
}

fn validated(cfg: PpoConfig) -> Result<PpoConfig, ExperimentError> {
    cfg.validate().map_err(|cause| ExperimentError::Invalid {
        num_envs: cfg.num_envs,
        cause: Box::new(cause),
    })?;
    Ok(cfg)
}

/// The config of one sweep point: `base` at `num_envs`, with a budget of
/// exactly `warmup + repeats` iterations. Validated.
pub fn sweep_config(
    base: &PpoConfig,
    num_envs: usize,
    warmup: usize,
    repeats: usize,
    sample_steps: usize,
) -> Result<PpoConfig, ExperimentError> {
    if repeats == 0 {
        return Err(ExperimentError::ZeroRepeats);
    }
    let batch = num_envs.saturating_mul(base.num_steps);
    let per_sample = iterations_per_sample(batch, sample_steps);
    let total_steps = repeats
        .checked_mul(per_sample)
        .and_then(|r| r.checked_add(warmup))
        .and_then(|i| i.checked_mul(batch))
        .unwrap_or(usize::MAX);
    validated(PpoConfig {
        num_envs,
        total_steps,
        ..base.clone()
    })
}

/// The config of one tradeoff run: `base` (whose `total_steps` is the shared
/// budget) at `num_envs`. Validated: a budget smaller than one iteration at
/// this num_envs is rejected, naming it.
pub fn tradeoff_config(base: &PpoConfig, num_envs: usize) -> Result<PpoConfig, ExperimentError> {
    validated(PpoConfig {
        num_envs,
        ..base.clone()
    })
}

/// Validates every point of a sweep before any is measured.
pub fn plan_sweep(
    base: &PpoConfig,
    num_envs: &[usize],
    warmup: usize,
    repeats: usize,
    sample_steps: usize,
) -> Result<Vec<PpoConfig>, ExperimentError> {
    check_num_envs_list(num_envs)?;
    num_envs
        .iter()
        .map(|&n| sweep_config(base, n, warmup, repeats, sample_steps))
        .collect()
}

/// Validates every run of a tradeoff before any is trained.
pub fn plan_tradeoff(
    base: &PpoConfig,
    num_envs: &[usize],
) -> Result<Vec<PpoConfig>, ExperimentError> {
    check_num_envs_list(num_envs)?;
    num_envs.iter().map(|&n| tradeoff_config(base, n)).collect()
}

/// Where a sweep is, for progress reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SweepStage {
    /// The trainer at this num_envs is built and warmed up.
    WarmedUp {
        /// The num_envs.
        num_envs: usize,
    },
    /// A round of timed iterations (one per num_envs) is done.
    Round {
        /// Rounds done so far.
        done: usize,
        /// Rounds in all (the repeats).
        of: usize,
    },
}

/// Times whole PPO iterations at each of `num_envs`: every trainer is built
/// and warmed up (`warmup` untimed iterations) first, then `repeats` rounds
/// each time one sample per num_envs, the starting point rotating from
/// round to round. A sample is [`iterations_per_sample`] whole iterations
/// back to back (covering at least `sample_steps` env steps; 0 means one
/// iteration). Interleaving the rounds spreads load from other processes
/// over all points instead of letting it fall on whichever point was being
/// measured; medians over the rounds are reported, in the order given.
/// Other hyperparameters come from `base`. Runs on the current rayon pool;
/// each point's trainer is split over `comm`'s ranks (so under `mpirun` the
/// sweep measures the ranks' throughput together; every rank must call it).
pub fn sweep(
    base: &PpoConfig,
    num_envs: &[usize],
    warmup: usize,
    repeats: usize,
    sample_steps: usize,
    comm: &Arc<dyn Comm>,
    on_progress: &mut dyn FnMut(SweepStage),
) -> Result<Vec<SweepMeasurement>, ExperimentError> {
    let configs = plan_sweep(base, num_envs, warmup, repeats, sample_steps)?;
    let fail = |num_envs| {
        move |cause| ExperimentError::Train {
            num_envs,
            cause: Box::new(cause),
        }
    };
    let mut trainers = Vec::with_capacity(configs.len());
    for cfg in configs {
        let n = cfg.num_envs;
        let mut trainer = Trainer::with_comm(cfg, Arc::clone(comm)).map_err(fail(n))?;
        for _ in 0..warmup {
            trainer.iterate(&mut |_, _| {}).map_err(fail(n))?;
        }
        on_progress(SweepStage::WarmedUp { num_envs: n });
        trainers.push(trainer);
    }
    let k = trainers.len();
    let per_sample: Vec<usize> = trainers
        .iter()
        .map(|t| iterations_per_sample(t.config().batch_size(), sample_steps))
        .collect();
    // [point][round]: (total, rollout, update) seconds per iteration.
    let mut samples = vec![Vec::with_capacity(repeats); k];
    for round in 0..repeats {
        for j in 0..k {
            let i = (round + j) % k;
            let n = trainers[i].config().num_envs;
            let (mut rollout, mut update) = (0.0, 0.0);
            let t = Instant::now();
            for _ in 0..per_sample[i] {
                let (_, split) = trainers[i].iterate(&mut |_, _| {}).map_err(fail(n))?;
                rollout += split.rollout_s;
                update += split.update_s;
            }
            let iters = per_sample[i] as f64;
            let total = t.elapsed().as_secs_f64();
            samples[i].push((total / iters, rollout / iters, update / iters));
        }
        on_progress(SweepStage::Round {
            done: round + 1,
            of: repeats,
        });
    }
    Ok(trainers
        .iter()
        .zip(samples)
        .zip(per_sample)
        .map(|((trainer, s), iterations_per_sample)| {
            let cfg = trainer.config();
            let total: Vec<f64> = s.iter().map(|x| x.0).collect();
            let sec = median(&total);
            SweepMeasurement {
                num_envs: cfg.num_envs,
                batch_size: cfg.batch_size(),
                env_steps_per_sec: cfg.batch_size() as f64 / sec,
                sec_per_iter: sec,
                rollout_s: median(&s.iter().map(|x| x.1).collect::<Vec<_>>()),
                update_s: median(&s.iter().map(|x| x.2).collect::<Vec<_>>()),
                warmup,
                iterations_per_sample,
                samples_s: total,
            }
        })
        .collect())
}

/// Times whole PPO iterations at one `num_envs` (`warmup` untimed, then
/// `repeats` timed; medians are reported): [`sweep`] of a single point.
pub fn time_iterations(
    base: &PpoConfig,
    num_envs: usize,
    warmup: usize,
    repeats: usize,
) -> Result<SweepMeasurement, ExperimentError> {
    let comm = horde_ppo::dist::single();
    let mut v = sweep(base, &[num_envs], warmup, repeats, 0, &comm, &mut |_| {})?;
    Ok(v.remove(0))
}

/// Trains at `num_envs` with the budget and hyperparameters of `base`, then
/// runs the deterministic evaluation. Runs on the current rayon pool, split
/// over `comm`'s ranks (every rank must call it).
pub fn train_at(
    base: &PpoConfig,
    num_envs: usize,
    comm: &Arc<dyn Comm>,
) -> Result<TradeoffRun, ExperimentError> {
    let cfg = tradeoff_config(base, num_envs)?;
    let run = train_and_evaluate(cfg.clone(), comm).map_err(|cause| ExperimentError::Train {
        num_envs,
        cause: Box::new(cause),
    })?;
    let iterations = run.trainer.iteration;
    Ok(TradeoffRun {
        num_envs,
        env_steps: run.trainer.env_steps,
        env_steps_per_sec: run.env_steps_per_sec(),
        iterations,
        gradient_updates: iterations * cfg.update_epochs * cfg.num_minibatches,
        eval_return: run.eval.mean_return,
        train_s: run.train_s,
        wall_s: run.wall_s,
    })
}

/// A finished training run and its deterministic evaluation.
struct FullRun {
    trainer: Trainer,
    eval: EvalResult,
    /// Seconds in training iterations.
    train_s: f64,
    /// Seconds of the whole run (set-up, training, evaluation).
    wall_s: f64,
}

impl FullRun {
    fn env_steps_per_sec(&self) -> f64 {
        self.trainer.env_steps as f64 / self.train_s
    }
}

/// Trains `cfg` to its budget, timing the iterations, then evaluates.
fn train_and_evaluate(cfg: PpoConfig, comm: &Arc<dyn Comm>) -> Result<FullRun, TrainError> {
    let start = Instant::now();
    let mut trainer = Trainer::with_comm(cfg, Arc::clone(comm))?;
    let mut train_s = 0.0;
    while !trainer.finished() {
        let t = Instant::now();
        trainer.iterate(&mut |_, _| {})?;
        train_s += t.elapsed().as_secs_f64();
    }
    let eval = trainer.evaluate(&mut |_, _| {})?;
    Ok(FullRun {
        trainer,
        eval,
        train_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Trains `base` with `seed` and runs the deterministic evaluation: the same
/// run, bit for bit, as `horde train --seed SEED` with that config. Runs on
/// the current rayon pool.
pub fn train_seed(base: &PpoConfig, seed: u64) -> Result<SeedRow, ExperimentError> {
    let cfg = PpoConfig {
        seed,
        ..base.clone()
    };
    let run = train_and_evaluate(cfg, &horde_ppo::dist::single()).map_err(|cause| {
        ExperimentError::Seed {
            seed,
            cause: Box::new(cause),
        }
    })?;
    Ok(SeedRow {
        seed,
        eval_return: run.eval.mean_return,
        final_params_sha256: run.trainer.net.params_sha256(),
        episode_return: run
            .trainer
            .records
            .iter()
            .map(|r| r.episode_return)
            .collect(),
        timing: SeedTiming {
            train_s: run.train_s,
            wall_s: run.wall_s,
            env_steps_per_sec: run.env_steps_per_sec(),
        },
    })
}

/// Notes on runs that used clearly less than the shared budget (iterations
/// are whole, so a large num_envs may leave part of the budget unused), e.g.
/// `num_envs 1024 used 262,144 of the 300,000 env-step budget (2 whole
/// iterations)`. Runs within 5 % of the budget get no note.
pub fn budget_notes(runs: &[TradeoffRun], total_steps: usize) -> Vec<String> {
    runs.iter()
        .filter(|r| (r.env_steps as f64) < 0.95 * total_steps as f64)
        .map(|r| {
            format!(
                "num_envs {} used {} of the {} env-step budget ({} whole iteration{})",
                r.num_envs,
                fmt_thousands(r.env_steps),
                fmt_thousands(total_steps as u64),
                r.iterations,
                if r.iterations == 1 { "" } else { "s" }
            )
        })
        .collect()
}

/// The machine as `/proc/cpuinfo` describes it: `"<model name>, <N> logical
/// cores"` (`None` when the text names no processor).
pub fn cpu_device(cpuinfo: &str) -> Option<String> {
    let mut model = None;
    let mut count = 0usize;
    for line in cpuinfo.lines() {
        let Some((key, value)) = line.split_once(':') else {
            continue;
        };
        let (key, value) = (key.trim(), value.trim());
        match key {
            "processor" => count += 1,
            // x86 spells it "model name", some ARM kernels "Model" or
            // "Hardware"; the first non-empty one wins.
            "model name" | "Model" | "Hardware" | "cpu model"
                if model.is_none() && !value.is_empty() =>
            {
                model = Some(value.split_whitespace().collect::<Vec<_>>().join(" "));
            }
            _ => {}
        }
    }
    if count == 0 {
        return None;
    }
    let model = model.unwrap_or_else(|| "unknown CPU".to_string());
    Some(format!(
        "{model}, {count} logical core{}",
        if count == 1 { "" } else { "s" }
    ))
}

/// The local machine's description for reports and `wallclock.csv`: from
/// `/proc/cpuinfo` where it exists, else the OS/arch and the available
/// parallelism.
pub fn local_device() -> String {
    if let Some(d) = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| cpu_device(&t))
    {
        return d;
    }
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!(
        "{} {} CPU, {n} logical core{}",
        std::env::consts::OS,
        std::env::consts::ARCH,
        if n == 1 { "" } else { "s" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep_analysis::{SweepReport, TradeoffReport};

    /// A tiny but real config: a few hundred env steps per iteration.
    fn tiny() -> PpoConfig {
        PpoConfig {
            num_steps: 16,
            total_steps: 4 * 16 * 3,
            eval_envs: 4,
            eval_steps: 20,
            hidden: 8,
            ..PpoConfig::default()
        }
    }

    #[test]
    fn median_odd_even_and_unsorted() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[7.0]), 7.0);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn lists_are_checked() {
        assert!(matches!(
            check_num_envs_list(&[]),
            Err(ExperimentError::NoNumEnvs)
        ));
        assert!(matches!(
            check_num_envs_list(&[4, 8, 4]),
            Err(ExperimentError::DuplicateNumEnvs(4))
        ));
        check_num_envs_list(&[16, 64]).unwrap();
    }

    #[test]
    fn plans_reject_impossible_points_up_front_by_value() {
        let base = PpoConfig::default();
        // 300k budget, 4096 envs x 128 steps = 524,288 per iteration.
        let e = plan_tradeoff(&base, &[16, 4096, 64]).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ExperimentError::Invalid { num_envs: 4096, .. }));
        assert!(
            msg.contains("num_envs 4096") && msg.contains("total_steps"),
            "{msg}"
        );
        // num_minibatches = 4 must divide num_envs * num_steps (3 * 1).
        let odd = PpoConfig {
            num_steps: 1,
            ..base.clone()
        };
        let e = plan_sweep(&odd, &[8, 3], 1, 3, 0).unwrap_err().to_string();
        assert!(
            e.contains("num_envs 3") && e.contains("num_minibatches"),
            "{e}"
        );
        assert!(plan_sweep(&base, &[0], 1, 3, 0)
            .unwrap_err()
            .to_string()
            .contains("num_envs 0"));
        assert!(matches!(
            plan_sweep(&base, &[16], 1, 0, 0),
            Err(ExperimentError::ZeroRepeats)
        ));
        let plan = plan_sweep(&base, &[16, 64], 2, 3, 0).unwrap();
        assert_eq!(plan[1].num_envs, 64);
        assert_eq!(plan[1].num_iterations(), 5);
        // Samples of at least 3 iterations at 16 envs (16 * 128 = 2048 steps).
        let plan = plan_sweep(&base, &[16, 64], 2, 3, 3 * 2048).unwrap();
        assert_eq!(plan[0].num_iterations(), 2 + 3 * 3);
        assert_eq!(plan[1].num_iterations(), 2 + 3);
        let plan = plan_tradeoff(&base, &[16, 1024]).unwrap();
        assert_eq!(plan[0].num_iterations(), 146);
        assert_eq!(plan[1].num_iterations(), 2);
    }

    #[test]
    fn sweep_point_times_real_iterations() {
        let m = time_iterations(&tiny(), 8, 1, 3).unwrap();
        assert_eq!(m.num_envs, 8);
        assert_eq!(m.batch_size, 8 * 16);
        assert_eq!(m.samples_s.len(), 3);
        assert!(m.samples_s.iter().all(|s| *s > 0.0));
        assert!(m.sec_per_iter >= m.rollout_s && m.rollout_s > 0.0 && m.update_s > 0.0);
        assert!((m.env_steps_per_sec * m.sec_per_iter - 128.0).abs() < 1e-6);
        assert_eq!(m.sec_per_iter, median(&m.samples_s));
        // The rows of real measurements make a valid report and SVG.
        let m2 = time_iterations(&tiny(), 16, 0, 1).unwrap();
        let report =
            SweepReport::new("cartpole", serde_json::Value::Null, &[m2.row(), m.row()]).unwrap();
        assert_eq!(report.rows[0].num_envs, 8);
        let svg = report.svg(None).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let points = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("point"))
            .count();
        assert_eq!(points, 2);
        assert!(doc
            .descendants()
            .any(|n| n.attribute("data-series") == Some("env_steps_per_sec")));
    }

    #[test]
    fn interleaved_sweep_reports_every_point_in_the_given_order() {
        let mut stages = Vec::new();
        // Samples of at least 100 env steps: 1 iteration of 8 x 16, 2 of 4 x 16.
        let one = horde_ppo::dist::single();
        let v = sweep(&tiny(), &[8, 4], 1, 2, 100, &one, &mut |s| stages.push(s)).unwrap();
        assert_eq!(v.iter().map(|m| m.num_envs).collect::<Vec<_>>(), [8, 4]);
        for m in &v {
            assert_eq!(m.samples_s.len(), 2);
            assert_eq!(m.warmup, 1);
            assert_eq!(m.batch_size, m.num_envs * 16);
        }
        assert_eq!(v[0].iterations_per_sample, 1);
        assert_eq!(v[1].iterations_per_sample, 2);
        assert_eq!(
            stages,
            [
                SweepStage::WarmedUp { num_envs: 8 },
                SweepStage::WarmedUp { num_envs: 4 },
                SweepStage::Round { done: 1, of: 2 },
                SweepStage::Round { done: 2, of: 2 },
            ]
        );
        // Nothing is measured when one point is impossible.
        let mut called = false;
        let one = horde_ppo::dist::single();
        let e = sweep(&tiny(), &[8, 0], 1, 2, 0, &one, &mut |_| called = true).unwrap_err();
        assert!(matches!(e, ExperimentError::Invalid { num_envs: 0, .. }));
        assert!(!called);
    }

    #[test]
    fn tradeoff_run_trains_the_whole_budget_and_is_deterministic() {
        let base = PpoConfig {
            total_steps: 500,
            ..tiny()
        };
        let a = train_at(&base, 8, &horde_ppo::dist::single()).unwrap();
        // 500 / (8 * 16) = 3 whole iterations.
        assert_eq!(a.iterations, 3);
        assert_eq!(a.env_steps, 3 * 128);
        assert_eq!(a.gradient_updates, 3 * 4 * 4);
        assert!(a.eval_return >= 1.0 && a.eval_return <= 20.0);
        assert!(a.env_steps_per_sec > 0.0 && a.wall_s >= a.train_s);
        let b = train_at(&base, 8, &horde_ppo::dist::single()).unwrap();
        assert_eq!(a.eval_return, b.eval_return, "seeded runs must repeat");
        let c = train_at(&base, 16, &horde_ppo::dist::single()).unwrap();
        assert_eq!(c.iterations, 1);
        let notes = budget_notes(&[a.clone(), c.clone()], 500);
        assert_eq!(
            notes,
            vec![
                "num_envs 8 used 384 of the 500 env-step budget (3 whole iterations)",
                "num_envs 16 used 256 of the 500 env-step budget (1 whole iteration)"
            ]
        );
        assert!(budget_notes(std::slice::from_ref(&a), 390).is_empty());
        let report = TradeoffReport::new(
            "cartpole",
            500,
            0,
            None,
            serde_json::Value::Null,
            &[c.row(), a.row()],
        )
        .unwrap();
        let svg = report.svg(None).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        for id in ["eval_return", "env_steps_per_sec"] {
            assert!(
                doc.descendants()
                    .any(|n| n.attribute("class") == Some("series")
                        && n.attribute("data-series") == Some(id)),
                "{id}"
            );
        }
        let e = train_at(&base, 64, &horde_ppo::dist::single())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("num_envs 64: "), "{e}");
    }

    #[test]
    fn cpuinfo_parsing() {
        let x86 = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R)   Processor\n\nprocessor\t: 1\nmodel name\t: Intel(R) Xeon(R) Processor\n";
        assert_eq!(
            cpu_device(x86).unwrap(),
            "Intel(R) Xeon(R) Processor, 2 logical cores"
        );
        let arm = "processor : 0\nBogoMIPS : 50.00\n\nHardware : BCM2835\n";
        assert_eq!(cpu_device(arm).unwrap(), "BCM2835, 1 logical core");
        assert_eq!(
            cpu_device("processor : 0\n").unwrap(),
            "unknown CPU, 1 logical core"
        );
        assert_eq!(cpu_device("garbage"), None);
        assert!(local_device().contains("logical core"));
    }
}
