//! `horde train`: PPO on N parallel envs, with progress, JSON metrics,
//! checkpoints, resume and recording.

use anyhow::{Context, Result};
use horde_lab::sweep_analysis::fmt_rate;
use horde_ppo::{checkpoint, PpoConfig, PrecisionName, Trainer};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Every hyperparameter as a flag (each overrides the --config file, which
/// overrides the defaults). The config used is written into the --json file.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct HyperArgs {
    /// Task to train [default: cartpole].
    #[arg(long)]
    pub task: Option<String>,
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
    /// Hidden layer width [default: 64].
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Envs of the deterministic evaluation [default: 64].
    #[arg(long)]
    pub eval_envs: Option<usize>,
    /// Control steps of the deterministic evaluation [default: 500].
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
            hidden,
            eval_envs,
            eval_steps,
            precision
        );
        c.validate()?;
        Ok(c)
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
    /// Write metrics (config, per-iteration records, eval, timing) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Save the final policy and optimizer state (safetensors).
    #[arg(long)]
    pub save: Option<PathBuf>,
    /// Continue training from a checkpoint written by --save (its config is
    /// used; only --total-steps may be raised).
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
    let pool = super::thread_pool(args.threads)?;
    pool.install(|| run_in_pool(args, pool.current_num_threads()))
}

fn run_in_pool(args: Args, threads: usize) -> Result<()> {
    let mut trainer = match &args.resume {
        Some(path) => {
            let mut cfg = checkpoint::read_config(path)?;
            if let Some(t) = args.hyper.total_steps {
                cfg.total_steps = t;
            }
            checkpoint::load(path, Some(cfg))
                .with_context(|| format!("resuming from {}", path.display()))?
        }
        None => Trainer::new(args.hyper.resolve()?)?,
    };
    let cfg = trainer.config().clone();
    let total = cfg.num_iterations();
    let last = args.stop_after.map_or(total, |s| s.min(total));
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
    while trainer.iteration < last {
        let it = trainer.iteration + 1;
        let record_this = recorder.as_ref().is_some_and(|r| r.wants(it));
        let (rec, t) = match (&mut recorder, record_this) {
            (Some(r), true) => {
                r.begin(&trainer, it);
                let res = trainer.iterate(&mut |env, term| r.frame(env, term));
                r.end();
                res?
            }
            _ => trainer.iterate(&mut |_, _| {})?,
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
        let ret = rec
            .episode_return
            .map_or_else(|| "     -".to_string(), |r| format!("{r:6.1}"));
        let line = format!(
            "iter {:>3}/{total}  return {ret}  {:>11} env-steps/s",
            rec.iteration,
            fmt_rate(sps)
        );
        if let Some(b) = &bar {
            b.set_position(rec.iteration as u64);
            b.set_message(format!("return {ret}  {} env-steps/s", fmt_rate(sps)));
        } else if !args.quiet {
            println!("{line}");
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(path) = &args.save {
        checkpoint::save(&trainer, path)
            .with_context(|| format!("saving checkpoint {}", path.display()))?;
        if !args.quiet {
            println!("saved checkpoint to {}", path.display());
        }
    }
    if trainer.iteration < total {
        println!(
            "stopped after iteration {} of {total} (--stop-after); continue with --resume",
            trainer.iteration
        );
        return Ok(());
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
    println!(
        "eval: mean return {:.1} over {} envs",
        eval.mean_return, cfg.eval_envs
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
    };
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&metrics)?;
        horde_ppo::metrics::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let (Some(r), Some(path)) = (recorder, &args.record) {
        r.finish(&metrics, path)?;
    }
    Ok(())
}
