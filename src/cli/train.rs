//! `horde train`: PPO on N parallel envs, with progress, JSON metrics,
//! checkpoints, resume and recording.

use anyhow::{bail, Result};
use horde_lab::sweep_analysis::fmt_rate;
use horde_ppo::{checkpoint, PpoConfig, Trainer};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Every hyperparameter as a flag: the flags are [`PpoConfig`]'s own (clap
/// reads the struct that serde reads: its doc comments are the help, its
/// `Default` the defaults shown), less those in `S::EXCEPT` (an
/// experiment's own flag of the same name, e.g. `horde sweep --num-envs
/// 16,64`). A flag given overrides the --config file, which overrides the
/// defaults. The config used is written into the --json file.
#[derive(Clone, Debug, Default)]
pub struct HyperArgs<S: Except = AllFlags> {
    /// (key, value as given) of every hyperparameter flag on the command
    /// line, in declaration order.
    pub given: Vec<(String, String)>,
    /// `--task-param NAME=VALUE`, in order.
    pub task_param: Vec<String>,
    /// `--config FILE.toml`.
    pub config: Option<PathBuf>,
    except: std::marker::PhantomData<S>,
}

/// Which of [`PpoConfig`]'s flags a command leaves out.
pub trait Except: Clone + std::fmt::Debug + Default + Send + Sync + 'static {
    /// Config keys without a flag.
    const EXCEPT: &'static [&'static str];
}

/// Every hyperparameter flag (`horde train`).
#[derive(Clone, Copy, Debug, Default)]
pub struct AllFlags;
impl Except for AllFlags {
    const EXCEPT: &'static [&'static str] = &[];
}

/// All but `num_envs` (`horde sweep`, `horde tradeoff`: a list there).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoNumEnvs;
impl Except for NoNumEnvs {
    const EXCEPT: &'static [&'static str] = &["num_envs"];
}

/// All but `num_envs` and `total_steps` (`horde sweep` sets both per point).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoNumEnvsOrBudget;
impl Except for NoNumEnvsOrBudget {
    const EXCEPT: &'static [&'static str] = &["num_envs", "total_steps"];
}

/// All but `seed` (`horde seeds`: `--seeds 0-9` there).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoSeed;
impl Except for NoSeed {
    const EXCEPT: &'static [&'static str] = &["seed"];
}

/// The hyperparameter flags: [`PpoConfig`]'s clap arguments, less `EXCEPT`.
fn config_args(except: &[&str]) -> Vec<clap::Arg> {
    use clap::Args as _;
    PpoConfig::augment_args(clap::Command::new("config"))
        .get_arguments()
        .filter(|a| !except.contains(&a.get_id().as_str()))
        .cloned()
        .collect()
}

impl<S: Except> clap::Args for HyperArgs<S> {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        cmd.args(config_args(S::EXCEPT))
            .arg(
                clap::Arg::new("task_param")
                    .long("task-param")
                    .value_name("NAME=VALUE")
                    .action(clap::ArgAction::Append)
                    .help(
                        "A task parameter (Gymnasium's keyword arguments, e.g. \
                         `reset_noise_scale=0.1`; TOML: a `[task_params]` table); repeatable",
                    ),
            )
            .arg(
                clap::Arg::new("config")
                    .long("config")
                    .value_name("FILE.toml")
                    .value_parser(clap::value_parser!(PathBuf))
                    .help("TOML file with any of the hyperparameters above (snake_case keys)"),
            )
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

impl<S: Except> clap::FromArgMatches for HyperArgs<S> {
    fn from_arg_matches(m: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut h = HyperArgs::<S>::default();
        h.update_from_arg_matches(m)?;
        Ok(h)
    }

    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> Result<(), clap::Error> {
        for a in config_args(S::EXCEPT) {
            let id = a.get_id().as_str();
            if m.value_source(id) != Some(clap::parser::ValueSource::CommandLine) {
                continue;
            }
            if let Some(raw) = m.get_raw(id).and_then(|mut v| v.next_back()) {
                self.given
                    .push((id.to_string(), raw.to_string_lossy().into_owned()));
            }
        }
        if let Some(v) = m.get_many::<String>("task_param") {
            self.task_param.extend(v.cloned());
        }
        if let Some(p) = m.get_one::<PathBuf>("config") {
            self.config = Some(p.clone());
        }
        Ok(())
    }
}

impl<S: Except> HyperArgs<S> {
    /// Whether the flag of config key `key` was given.
    pub fn has(&self, key: &str) -> bool {
        self.given.iter().any(|(k, _)| k == key)
    }

    /// Defaults, then the --config file, then the flags; validated.
    pub fn resolve(&self) -> Result<PpoConfig> {
        let c = self.resolve_unchecked()?;
        c.validate()?;
        Ok(c)
    }

    /// [`HyperArgs::resolve`] without the validation (for a base config
    /// whose sizes an experiment sets per point, and validates there).
    pub fn resolve_unchecked(&self) -> Result<PpoConfig> {
        let mut c = match &self.config {
            Some(p) => PpoConfig::from_toml_file(p)?,
            None => PpoConfig::default(),
        };
        self.apply_flags(&mut c)?;
        Ok(c)
    }

    /// Sets every given flag in `c` (clap has checked each value's type; an
    /// error for a malformed `--task-param`).
    pub fn apply_flags(&self, c: &mut PpoConfig) -> Result<()> {
        for p in &self.task_param {
            horde_env::task::parse_param(p, &mut c.task_params).map_err(anyhow::Error::msg)?;
        }
        if self.given.is_empty() {
            return Ok(());
        }
        let mut v = serde_json::to_value(&*c)?;
        let obj = v
            .as_object_mut()
            .ok_or_else(|| anyhow::anyhow!("config is not an object"))?;
        for (k, raw) in &self.given {
            // the value in the config's own JSON type
            use serde_json::Value;
            let flag = || format!("--{} {raw}", k.replace('_', "-"));
            let value = match obj.get(k) {
                Some(Value::String(_)) => Value::String(raw.clone()),
                Some(Value::Bool(_)) => Value::Bool(
                    raw.parse()
                        .map_err(|_| anyhow::anyhow!("{}: expected true or false", flag()))?,
                ),
                Some(Value::Number(n)) if n.is_u64() => Value::from(
                    raw.parse::<u64>()
                        .map_err(|e| anyhow::anyhow!("{}: {e}", flag()))?,
                ),
                Some(Value::Number(_)) => raw
                    .parse::<f64>()
                    .ok()
                    .and_then(serde_json::Number::from_f64)
                    .map(Value::Number)
                    .ok_or_else(|| anyhow::anyhow!("{}: expected a finite number", flag()))?,
                _ => anyhow::bail!("{}: not a hyperparameter", flag()),
            };
            obj.insert(k.clone(), value);
        }
        *c = serde_json::from_value(v)?;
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
    // Under mpirun, every rank runs this with the same flags; rank 0 prints
    // and writes the files (see `ranks`).
    let comm = super::ranks::world();
    let lead = comm.rank() == 0;
    let quiet = args.quiet || !lead;
    let cfg = match &args.resume {
        Some(path) => resume_config(&args.hyper, path)?,
        None => args.hyper.resolve()?,
    };
    super::ranks::check_same_run(&*comm, &serde_json::to_string(&cfg)?)?;
    let mut trainer = match &args.resume {
        Some(path) => checkpoint::load_with_comm(path, Some(cfg), Arc::clone(&comm))?,
        None => Trainer::with_comm(cfg, Arc::clone(&comm))?,
    };
    let cfg = trainer.config().clone();
    let total = cfg.num_iterations();
    let last = args.stop_after.map_or(total, |s| s.min(total));
    // A budget that is not whole iterations: said when it was asked for, or
    // when more than 5 % of it is left unused (as `horde tradeoff` does).
    let run_steps = total * cfg.batch_size();
    let short = (run_steps as f64) < 0.95 * cfg.total_steps as f64;
    if !quiet && cfg.total_steps != run_steps && (args.hyper.has("total_steps") || short) {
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
    // Every rank records (gathering the envs' poses is collective); rank 0 writes.
    let mut recorder = args
        .record
        .as_ref()
        .map(|_| super::record::TrainRecorder::new(&trainer))
        .transpose()?;
    let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} iter {pos:>3}/{len} {msg}")
                .expect("static template"),
        );
        b.set_position(trainer.iteration as u64);
        b
    });
    let mut timings = Vec::new();
    let mut first = true;
    let mut signalled = false;
    while trainer.iteration < last {
        // A signal on any rank stops every rank after the same iteration.
        if horde_ppo::dist::any(&*comm, interrupted.load(Ordering::Relaxed))? {
            signalled = true;
            break;
        }
        let it = trainer.iteration + 1;
        let record_this = recorder.as_ref().is_some_and(|r| r.wants(it));
        let mut watch = (first && !quiet).then(|| SlowWatch::new(cfg.num_steps));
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
                r.end(it);
                res?
            }
            _ => trainer.iterate(&mut |env, _| watch_frame(env.num_envs()))?,
        };
        if let Some(r) = &mut recorder {
            r.iteration(&rec, &t);
        }
        let timing = horde_ppo::IterationTiming::new(rec.iteration, cfg.batch_size(), &t);
        let sps = timing.sps;
        timings.push(timing);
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
        } else if !quiet {
            outln!("{line}");
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let interrupted = signalled && trainer.iteration < last;
    if interrupted && lead {
        errln!(
            "interrupted: stopping after iteration {} of {total}",
            trainer.iteration
        );
    }
    if let Some(path) = &args.save {
        checkpoint::save(&trainer, path)?;
        if lead && (!args.quiet || interrupted) {
            outln!("saved checkpoint to {}", path.display());
        }
    }
    if interrupted && args.json.is_none() && args.record.is_none() {
        return Err(super::Interrupted(wrote(&args)).into());
    }
    if !interrupted && trainer.iteration < total {
        if !lead {
            return Ok(());
        }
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
    if interrupted && lead {
        errln!("interrupted: evaluating the policy for --json/--record (Ctrl-C again to quit now)");
    }
    let t_eval = Instant::now();
    let eval = match &mut recorder {
        Some(r) => {
            r.begin_eval(&trainer);
            let e = trainer.evaluate(&mut |env, term| r.frame(env, term))?;
            r.end_eval();
            e
        }
        None => trainer.evaluate(&mut |_, _| {})?,
    };
    let eval_s = t_eval.elapsed().as_secs_f64();
    let wall_s = super::START.elapsed().as_secs_f64();
    if !lead {
        return match interrupted {
            true => Err(super::Interrupted(wrote(&args)).into()),
            false => Ok(()),
        };
    }
    outln!(
        "eval: mean return {:.1} over {} envs",
        eval.mean_return,
        cfg.eval_envs
    );
    let timing = horde_ppo::Timing::new(
        wall_s,
        eval_s,
        threads,
        comm.size(),
        cfg.batch_size(),
        timings,
    );
    if comm.size() > 1 && !args.quiet {
        outln!(
            "{} ranks: {} env-steps/s, {:.1} % of the training time exchanging data",
            comm.size(),
            fmt_rate(timing.env_steps_per_sec),
            100.0 * timing.comm_s / timing.train_s.max(1e-12)
        );
    }
    let metrics = horde_ppo::RunMetrics::new(
        &trainer,
        &eval,
        timing,
        interrupted.then_some(trainer.iteration),
    );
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser, Debug)]
    struct Train {
        #[command(flatten)]
        hyper: HyperArgs,
    }

    #[derive(clap::Parser, Debug)]
    struct Sweep {
        #[arg(long, value_delimiter = ',')]
        num_envs: Vec<usize>,
        #[command(flatten)]
        hyper: HyperArgs<NoNumEnvsOrBudget>,
    }

    fn train(args: &[&str]) -> Result<PpoConfig> {
        let t = Train::try_parse_from(std::iter::once("train").chain(args.iter().copied()))?;
        t.hyper.resolve_unchecked()
    }

    /// One source: every config key is a flag (but the task parameters,
    /// which have `--task-param`), and the help shows `PpoConfig::default`'s
    /// value.
    #[test]
    fn every_config_key_is_a_flag_with_the_structs_default() {
        use clap::CommandFactory;
        let mut cmd = Train::command();
        let help = cmd.render_help().to_string();
        let defaults = serde_json::to_value(PpoConfig::default()).unwrap();
        for (k, v) in defaults.as_object().unwrap() {
            let flag = format!("--{}", k.replace('_', "-"));
            assert!(help.contains(&flag), "{flag} missing from\n{help}");
            let shown = match v {
                serde_json::Value::String(s) => s.clone(),
                v => v.to_string(),
            };
            // f64 defaults are shown with Rust's Display (3e-4 as 0.0003)
            let shown = v
                .as_f64()
                .filter(|_| !v.is_u64())
                .map_or(shown, |x| x.to_string());
            assert!(
                help.contains(&format!("[default: {shown}]")),
                "{flag}: [default: {shown}] missing from\n{help}"
            );
        }
        assert!(help.contains("--task-param") && help.contains("--config"));
        // no flag without a key
        let keys: Vec<String> = defaults.as_object().unwrap().keys().cloned().collect();
        for a in cmd.get_arguments() {
            let id = a.get_id().as_str();
            assert!(
                keys.iter().any(|k| k == id) || ["task_param", "config", "help"].contains(&id),
                "flag {id} is not a config key"
            );
        }
    }

    #[test]
    fn flags_set_the_config_in_its_own_types() {
        let c = train(&[
            "--num-envs",
            "8",
            "--lr",
            "1e-3",
            "--anneal-lr",
            "--norm-obs",
            "false",
            "--precision",
            "f64",
            "--task",
            "reacher",
            "--task-param",
            "reward_dist_weight=2",
            "--clip-obs",
            ".5",
        ])
        .unwrap();
        assert_eq!(c.num_envs, 8);
        assert_eq!(c.learning_rate, 1e-3);
        assert!(c.anneal_lr && !c.norm_obs);
        assert_eq!(c.precision, horde_ppo::PrecisionName::F64);
        assert_eq!(c.task, "reacher");
        assert_eq!(c.clip_obs, 0.5);
        assert_eq!(c.task_params["reward_dist_weight"], serde_json::json!(2));
        // the others keep the defaults
        let d = PpoConfig::default();
        assert_eq!(
            (c.gamma, c.num_steps, c.hidden),
            (d.gamma, d.num_steps, d.hidden)
        );
        assert_eq!(train(&[]).unwrap(), d);
        assert!(train(&["--num-envs", "x"]).is_err());
        assert!(train(&["--precision", "f16"]).is_err());
        assert!(train(&["--gamma", "inf"])
            .unwrap_err()
            .to_string()
            .contains("finite"));
    }

    #[test]
    fn flags_override_the_config_file_which_overrides_the_defaults() {
        let dir = std::env::temp_dir().join(format!("horde-hyper-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.toml");
        std::fs::write(&f, "num_envs = 4\nnum_steps = 16\ngamma = 0.9\n").unwrap();
        let p = f.to_str().unwrap();
        let c = train(&["--config", p, "--gamma", "0.5"]).unwrap();
        assert_eq!((c.num_envs, c.num_steps, c.gamma), (4, 16, 0.5));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn experiments_leave_out_the_flags_they_set_themselves() {
        let s =
            Sweep::try_parse_from(["sweep", "--num-envs", "16,64", "--num-steps", "32"]).unwrap();
        assert_eq!(s.num_envs, [16, 64]);
        assert_eq!(s.hyper.resolve_unchecked().unwrap().num_steps, 32);
        assert!(Sweep::try_parse_from(["sweep", "--total-steps", "100"]).is_err());
    }
}
