//! `horde train`: PPO on N parallel envs, with progress, JSON metrics,
//! checkpoints, resume and recording.

use anyhow::{bail, Result};
use horde_lab::sweep_analysis::fmt_rate;
use horde_ppo::{checkpoint, PpoConfig, PrecisionName, Trainer};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Every hyperparameter as a flag (each overrides the --config file, which
/// overrides the defaults). The config used is written into the --json file.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct HyperArgs {
    /// Task to train [default: cartpole].
    #[arg(long)]
    pub task: Option<String>,
    /// A task parameter, `name=value` (Gymnasium's keyword arguments, e.g.
    /// `reset_noise_scale=0.1`; TOML: a `[task_params]` table); repeatable.
    #[arg(long = "task-param", value_name = "NAME=VALUE")]
    pub task_param: Vec<String>,
    /// Parallel environments [default: 64].
    #[arg(long)]
    pub num_envs: Option<usize>,
    /// Rollout length per iteration [default: 128].
    #[arg(long)]
    pub num_steps: Option<usize>,
    /// Env-step budget [default: 300000].
    #[arg(long)]
    pub total_steps: Option<usize>,
    /// Seed of every random key [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Adam learning rate [default: 3e-4].
    #[arg(long, visible_alias = "lr")]
    pub learning_rate: Option<f64>,
    /// Discount [default: 0.99].
    #[arg(long)]
    pub gamma: Option<f64>,
    /// GAE lambda [default: 0.95].
    #[arg(long)]
    pub gae_lambda: Option<f64>,
    /// Minibatches per epoch [default: 4].
    #[arg(long)]
    pub num_minibatches: Option<usize>,
    /// Epochs per iteration [default: 4].
    #[arg(long)]
    pub update_epochs: Option<usize>,
    /// Surrogate and value clipping [default: 0.2].
    #[arg(long)]
    pub clip_coef: Option<f64>,
    /// Entropy bonus [default: 0].
    #[arg(long)]
    pub ent_coef: Option<f64>,
    /// Value loss coefficient [default: 0.5].
    #[arg(long)]
    pub vf_coef: Option<f64>,
    /// Global gradient-norm clip [default: 0.5].
    #[arg(long)]
    pub max_grad_norm: Option<f64>,
    /// Decay the learning rate linearly to 0 (`--anneal-lr` or
    /// `--anneal-lr false`) [default: false].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub anneal_lr: Option<bool>,
    /// Normalise observations by their running mean and variance (saved
    /// with the policy) [default: false].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub norm_obs: Option<bool>,
    /// Bound of the normalised observations [default: 10].
    #[arg(long)]
    pub clip_obs: Option<f64>,
    /// Scale rewards by the running discounted return's std [default: false].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub norm_reward: Option<bool>,
    /// Bound of the scaled rewards [default: 10].
    #[arg(long)]
    pub clip_reward: Option<f64>,
    /// Hidden layer width [default: 64].
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Envs of the deterministic evaluation [default: 64].
    #[arg(long)]
    pub eval_envs: Option<usize>,
    /// Control steps of the deterministic evaluation (0: the task's episode
    /// limit, 500 for cartpole) [default: 0].
    #[arg(long)]
    pub eval_steps: Option<usize>,
    /// Physics precision: f32 or f64 [default: f32].
    #[arg(long, value_parser = parse_precision)]
    pub precision: Option<PrecisionName>,
    /// TOML file with any of the hyperparameters above (snake_case keys).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

fn parse_precision(s: &str) -> Result<PrecisionName, String> {
    match s {
        "f32" => Ok(PrecisionName::F32),
        "f64" => Ok(PrecisionName::F64),
        _ => Err(format!("expected f32 or f64, got {s:?}")),
    }
}

impl HyperArgs {
    /// Defaults, then the --config file, then the flags.
    pub fn resolve(&self) -> Result<PpoConfig> {
        let mut c = match &self.config {
            Some(p) => PpoConfig::from_toml_file(p)?,
            None => PpoConfig::default(),
        };
        self.apply_flags(&mut c)?;
        c.validate()?;
        Ok(c)
    }

    /// Sets every given flag in `c` (an error for a malformed
    /// `--task-param`).
    pub fn apply_flags(&self, c: &mut PpoConfig) -> Result<()> {
        for p in &self.task_param {
            horde_env::task::parse_param(p, &mut c.task_params).map_err(anyhow::Error::msg)?;
        }
        macro_rules! apply {
            ($($f:ident),*) => { $( if let Some(v) = self.$f.clone() { c.$f = v; } )* };
        }
        apply!(
            task,
            num_envs,
            num_steps,
            total_steps,
            seed,
            learning_rate,
            gamma,
            gae_lambda,
            num_minibatches,
            update_epochs,
            clip_coef,
            ent_coef,
            vf_coef,
            max_grad_norm,
            anneal_lr,
            norm_obs,
            clip_obs,
            norm_reward,
            clip_reward,
            hidden,
            eval_envs,
            eval_steps,
            precision
        );
        Ok(())
    }
}

/// Arguments of `horde train` (a flag given twice: the last one wins).
#[derive(clap::Args, Debug)]
#[command(args_override_self = true)]
pub struct Args {
    #[command(flatten)]
    pub hyper: HyperArgs,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write metrics (config, per-iteration records, eval, timing) as JSON
    /// (`-`: stdout).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Save the final policy and optimizer state (safetensors).
    #[arg(long)]
    pub save: Option<PathBuf>,
    /// Continue training from a checkpoint written by --save (its config is
    /// used: only --total-steps may change, and other flags that differ from
    /// it are refused).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Stop after this many iterations (to checkpoint mid-run and --resume).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// Record a replay (per-iteration stats and env states) to this JSON file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Print nothing but the eval line.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: Args) -> Result<()> {
    // Every file is checked before any work: directories exist, no two
    // outputs (or an output and an input) are one file.
    if args.save.as_deref().is_some_and(super::is_stdout) {
        bail!("--save needs a file (a checkpoint cannot go to stdout)");
    }
    super::check_paths(
        &[
            ("--json", args.json.as_deref()),
            ("--save", args.save.as_deref()),
            ("--record", args.record.as_deref()),
        ],
        &[
            ("--config", args.hyper.config.as_deref()),
            ("--resume", args.resume.as_deref()),
        ],
        &[("--save", "--resume")],
    )?;
    let pool = super::thread_pool(args.threads)?;
    pool.install(|| run_in_pool(args, pool.current_num_threads()))
}

/// The config of a resumed run: the checkpoint's, with `--total-steps`. Any
/// other flag or `--config` key that differs from the checkpoint's config is
/// refused, naming it, and so is a budget below the steps already done.
fn resume_config(hyper: &HyperArgs, path: &std::path::Path) -> Result<PpoConfig> {
    let (stored, done_iters, done_steps) = checkpoint::read_progress(path)?;
    let mut given = match &hyper.config {
        Some(file) => stored.overlay_toml_file(file)?,
        None => stored.clone(),
    };
    let flags = HyperArgs {
        config: None,
        ..hyper.clone()
    };
    flags.apply_flags(&mut given)?;
    let mut with_flags = stored.clone();
    flags.apply_flags(&mut with_flags)?;
    let from_flags: Vec<String> = with_flags
        .differences(&stored)
        .into_iter()
        .map(|d| d.0)
        .collect();
    let conflicts: Vec<String> = given
        .differences(&stored)
        .into_iter()
        .filter(|(k, _, _)| k != "total_steps")
        .map(|(k, new, old)| {
            let origin = match &hyper.config {
                Some(file) if !from_flags.contains(&k) => {
                    format!("{k} = {new} in --config {}", file.display())
                }
                _ => format!("--{} {new}", k.replace('_', "-")),
            };
            format!("{origin} conflicts with the checkpoint's {k} = {old}")
        })
        .collect();
    if !conflicts.is_empty() {
        bail!(
            "--resume {}: {}; a resumed run keeps the config it was started with (only \
             --total-steps may change): drop the flag, or start a new run without --resume",
            path.display(),
            conflicts.join("; ")
        );
    }
    let cfg = PpoConfig {
        total_steps: given.total_steps,
        ..stored
    };
    cfg.validate()?;
    if cfg.num_iterations() < done_iters {
        bail!(
            "--resume {}: --total-steps {} ({} iteration{}) is below the {} env steps \
             ({done_iters} iterations) the checkpoint has already done",
            path.display(),
            cfg.total_steps,
            cfg.num_iterations(),
            if cfg.num_iterations() == 1 { "" } else { "s" },
            fmt_rate(done_steps as f64),
        );
    }
    Ok(cfg)
}

/// Watches the first iteration: after its first control step, if the
/// rollout alone would take more than [`super::slow_secs`], says so with an
/// estimate, then reports progress every few seconds.
struct SlowWatch {
    start: Instant,
    steps: usize,
    done: usize,
    warned: bool,
    last_report: Instant,
}

impl SlowWatch {
    fn new(num_steps: usize) -> SlowWatch {
        let now = Instant::now();
        SlowWatch {
            start: now,
            steps: num_steps,
            done: 0,
            warned: false,
            last_report: now,
        }
    }

    fn frame(&mut self, num_envs: usize, bar: Option<&indicatif::ProgressBar>) {
        self.done += 1;
        let elapsed = self.start.elapsed().as_secs_f64();
        let say = |msg: String| match bar {
            Some(b) => b.println(msg),
            None => errln!("{msg}"),
        };
        if self.done == 1 {
            let est = elapsed * self.steps as f64;
            if est > super::slow_secs() {
                self.warned = true;
                say(format!(
                    "note: iteration 1 will take about {} for its rollout alone ({} control steps \
                     of {num_envs} envs; the first took {:.2} s), then the update",
                    fmt_secs(est),
                    self.steps,
                    elapsed
                ));
            }
        } else if self.warned
            && self.done < self.steps
            && self.last_report.elapsed().as_secs_f64() >= super::slow_secs().max(1.0)
        {
            self.last_report = Instant::now();
            say(format!(
                "  iteration 1: control step {}/{} after {:.1} s",
                self.done, self.steps, elapsed
            ));
        }
    }
}

fn fmt_secs(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.1} s")
    } else if s < 7200.0 {
        format!("{:.1} minutes", s / 60.0)
    } else {
        format!("{:.1} hours", s / 3600.0)
    }
}

/// Ctrl-C / SIGTERM: the first sets the flag (the run finishes its
/// iteration, writes what was asked and exits 130); a second one exits at once.
fn install_interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Order matters: the conditional exit sees the flag before the
        // first signal sets it.
        let _ = signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag));
        let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
    }
    flag
}

fn run_in_pool(args: Args, threads: usize) -> Result<()> {
    let mut trainer = match &args.resume {
        Some(path) => {
            let cfg = resume_config(&args.hyper, path)?;
            checkpoint::load(path, Some(cfg))?
        }
        None => Trainer::new(args.hyper.resolve()?)?,
    };
    let cfg = trainer.config().clone();
    let total = cfg.num_iterations();
    let last = args.stop_after.map_or(total, |s| s.min(total));
    // A budget that is not whole iterations: said when it was asked for, or
    // when more than 5 % of it is left unused (as `horde tradeoff` does).
    let run_steps = total * cfg.batch_size();
    let short = (run_steps as f64) < 0.95 * cfg.total_steps as f64;
    if !args.quiet && cfg.total_steps != run_steps && (args.hyper.total_steps.is_some() || short) {
        errln!(
            "note: total_steps {} is not a whole number of iterations of num_envs x num_steps = \
             {} env steps: training runs {total} iteration{} = {} env steps",
            fmt_rate(cfg.total_steps as f64),
            fmt_rate(cfg.batch_size() as f64),
            if total == 1 { "" } else { "s" },
            fmt_rate((total * cfg.batch_size()) as f64)
        );
    }
    let interrupted = install_interrupt_flag();
    let mut recorder = args
        .record
        .as_ref()
        .map(|_| super::record::TrainRecorder::new(&trainer));
    let bar = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} iter {pos:>3}/{len} {msg}")
                .expect("static template"),
        );
        b.set_position(trainer.iteration as u64);
        b
    });
    let mut timings = Vec::new();
    let (mut rollout_s, mut update_s) = (0.0, 0.0);
    let mut first = true;
    while trainer.iteration < last && !interrupted.load(Ordering::Relaxed) {
        let it = trainer.iteration + 1;
        let record_this = recorder.as_ref().is_some_and(|r| r.wants(it));
        let mut watch = (first && !args.quiet).then(|| SlowWatch::new(cfg.num_steps));
        first = false;
        let mut watch_frame = |n: usize| {
            if let Some(w) = &mut watch {
                w.frame(n, bar.as_ref());
            }
        };
        let (rec, t) = match (&mut recorder, record_this) {
            (Some(r), true) => {
                r.begin(&trainer, it);
                let res = trainer.iterate(&mut |env, term| {
                    r.frame(env, term);
                    watch_frame(env.num_envs());
                });
                r.end();
                res?
            }
            _ => trainer.iterate(&mut |env, _| watch_frame(env.num_envs()))?,
        };
        if let Some(r) = &mut recorder {
            r.iteration(&rec, &t);
        }
        rollout_s += t.rollout_s;
        update_s += t.update_s;
        let secs = t.rollout_s + t.update_s;
        let sps = cfg.batch_size() as f64 / secs;
        timings.push(horde_ppo::IterationTiming {
            iteration: rec.iteration,
            sps,
            rollout_s: t.rollout_s,
            update_s: t.update_s,
        });
        // region: progress-line
        let ret = rec
            .episode_return
            .map_or_else(|| "     -".to_string(), |r| format!("{r:6.1}"));
        let line = format!(
            "iter {:>3}/{total}  return {ret}  {:>11} env-steps/s",
            rec.iteration,
            fmt_rate(sps)
        );
        // endregion
        if let Some(b) = &bar {
            b.set_position(rec.iteration as u64);
            b.set_message(format!("return {ret}  {} env-steps/s", fmt_rate(sps)));
        } else if !args.quiet {
            outln!("{line}");
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let interrupted = interrupted.load(Ordering::Relaxed) && trainer.iteration < last;
    if interrupted {
        errln!(
            "interrupted: stopping after iteration {} of {total}",
            trainer.iteration
        );
    }
    if let Some(path) = &args.save {
        checkpoint::save(&trainer, path)?;
        if !args.quiet || interrupted {
            outln!("saved checkpoint to {}", path.display());
        }
    }
    if interrupted && args.json.is_none() && args.record.is_none() {
        return Err(super::Interrupted(wrote(&args)).into());
    }
    if !interrupted && trainer.iteration < total {
        match &args.save {
            Some(path) => outln!(
                "stopped after iteration {} of {total} (--stop-after); continue with --resume {}",
                trainer.iteration,
                path.display()
            ),
            None => outln!(
                "stopped after iteration {} of {total} (--stop-after); nothing was saved \
                 (add --save PATH to keep the run and continue it later)",
                trainer.iteration
            ),
        }
        return Ok(());
    }
    if interrupted {
        errln!("interrupted: evaluating the policy for --json/--record (Ctrl-C again to quit now)");
    }
    let t_eval = Instant::now();
    let eval = match &mut recorder {
        Some(r) => {
            r.begin_eval(&trainer);
            let e = trainer.evaluate(&mut |env, term| r.frame(env, term))?;
            r.end();
            e
        }
        None => trainer.evaluate(&mut |_, _| {})?,
    };
    let eval_s = t_eval.elapsed().as_secs_f64();
    let wall_s = super::START.elapsed().as_secs_f64();
    outln!(
        "eval: mean return {:.1} over {} envs",
        eval.mean_return,
        cfg.eval_envs
    );
    let train_s = rollout_s + update_s;
    let steps_this_run = (timings.len() * cfg.batch_size()) as f64;
    let metrics = horde_ppo::RunMetrics {
        horde_version: env!("CARGO_PKG_VERSION").to_string(),
        config: cfg.clone(),
        num_iterations: total,
        batch_size: cfg.batch_size(),
        minibatch_size: cfg.minibatch_size(),
        gradient_updates: total * cfg.update_epochs * cfg.num_minibatches,
        env_steps: trainer.env_steps,
        iterations: trainer.records.clone(),
        eval_return: eval.mean_return,
        eval_returns: eval.returns.clone(),
        final_params_sha256: trainer.net.params_sha256(),
        timing: horde_ppo::Timing {
            wall_s,
            env_steps_per_sec: if train_s > 0.0 {
                steps_this_run / train_s
            } else {
                0.0
            },
            train_s,
            rollout_s,
            update_s,
            eval_s,
            threads,
            iterations: timings,
        },
        interrupted_after: interrupted.then_some(trainer.iteration),
    };
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&metrics)?;
        super::write_output(path, text.as_bytes())?;
    }
    if let (Some(r), Some(path)) = (recorder, &args.record) {
        r.finish(&metrics, path)?;
    }
    if interrupted {
        return Err(super::Interrupted(wrote(&args)).into());
    }
    Ok(())
}

/// What an interrupted run wrote, for its last line.
fn wrote(args: &Args) -> String {
    let files: Vec<String> = [
        ("--save", &args.save),
        ("--json", &args.json),
        ("--record", &args.record),
    ]
    .iter()
    .filter_map(|(f, p)| p.as_ref().map(|p| format!("{f} {}", p.display())))
    .collect();
    if files.is_empty() {
        "nothing was written (no --save, --json or --record)".into()
    } else {
        format!("wrote {}", files.join(", "))
    }
}
