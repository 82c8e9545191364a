//! `horde env rollout`: roll out a policy on a batched env until a number of
//! episodes have finished, and print episode return and length statistics
//! (the return: the sum of the task's rewards).

use anyhow::Context;
use horde_env::{random::uniform_actions, EnvConfig, Key, Precision};

/// The policy that picks actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// Uniform-random actions in the task's action space (each actuator's
    /// `ctrlrange`; [-1, 1) for an unlimited one) per coordinate and step.
    Random,
}

/// Roll out a policy until `--episodes` episodes have finished.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task name (an unknown name is refused with the list of known tasks).
    #[arg(long, default_value = "cartpole")]
    pub task: String,
    /// A task parameter, `name=value` (Gymnasium's keyword arguments, e.g.
    /// `reset_noise_scale=0.1`); repeatable.
    #[arg(long = "task-param", value_name = "NAME=VALUE")]
    pub task_param: Vec<String>,
    /// Policy that picks the actions.
    #[arg(long, value_enum, default_value_t = Policy::Random)]
    pub policy: Policy,
    /// Number of finished episodes to collect: the first episodes in
    /// (episode index within its env, env index) order, i.e. every env's
    /// first `episodes / num_envs` episodes, plus one more episode of the
    /// lowest-index envs for the remainder. (Taking the first E episodes to
    /// *finish* would favour short episodes, by O(num_envs / E): at the
    /// cut-off the episodes still running are the long ones.)
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Number of envs stepped together.
    #[arg(long, default_value_t = 256)]
    pub num_envs: usize,
    /// Seed: env resets draw from fold_in(seed, 0), the random policy from
    /// fold_in(seed, 1).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Physics precision: f32 (SIMD lanes, default) or f64.
    #[arg(long, default_value = "f32")]
    pub precision: Precision,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Statistics of the finished episodes of a rollout.
#[derive(Debug, serde::Serialize)]
pub struct RolloutStats {
    /// Number of episodes counted.
    pub episodes: usize,
    /// Mean episode length (control steps).
    pub mean_length: f64,
    /// Population standard deviation of the episode length.
    pub std_length: f64,
    /// Shortest episode.
    pub min_length: u32,
    /// Longest episode.
    pub max_length: u32,
    /// Control steps taken by all envs together (num_envs * batched steps).
    pub env_steps: u64,
    /// Mean episode return (sum of the task's rewards).
    pub mean_return: f64,
    /// Population standard deviation of the episode return.
    pub std_return: f64,
    /// The task's parameters.
    pub task_params: horde_env::TaskParams,
    /// Worlds that diverged (NaN/inf) and were reset.
    pub diverged: u64,
}

/// Rolls out `args.policy` and returns the statistics.
pub fn rollout(args: &Args) -> anyhow::Result<RolloutStats> {
    if args.episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let cfg = EnvConfig {
        num_envs: args.num_envs,
        precision: args.precision,
        first_env: 0,
    };
    let params = task_params(&args.task_param)?;
    let mut env =
        horde_env::make_with_params(&args.task, &params, &cfg).context("building the env")?;
    let root = Key::from_seed(args.seed);
    env.reset(root.fold_in(0));
    let policy_key = root.fold_in(1);
    let mut actions = vec![0.0f32; env.num_envs() * env.act_dim()];
    let num_envs = env.num_envs();
    // Env i contributes its first quota(i) episodes.
    let full = (args.episodes - 1) / num_envs;
    let rem = args.episodes - full * num_envs; // 1..=num_envs
    let quota = |i: usize| full + usize::from(i < rem);
    let mut count = vec![0usize; num_envs];
    let mut lengths: Vec<u32> = Vec::with_capacity(args.episodes);
    let mut returns: Vec<f64> = Vec::with_capacity(args.episodes);
    let mut steps: u64 = 0;
    while lengths.len() < args.episodes {
        match args.policy {
            Policy::Random => {
                uniform_actions(policy_key, steps, &mut actions);
                to_action_space(&*env, &mut actions);
            }
        }
        let v = env.step(&actions);
        steps += 1;
        for (i, c) in count.iter_mut().enumerate() {
            if (v.terminated[i] || v.truncated[i]) && *c < quota(i) {
                *c += 1;
                lengths.push(v.episode_length[i]);
                returns.push(v.episode_return[i] as f64);
            }
        }
    }
    let lengths_f: Vec<f64> = lengths.iter().map(|&x| x as f64).collect();
    let (mean, std) = mean_std(&lengths_f);
    let (mean_return, std_return) = mean_std(&returns);
    Ok(RolloutStats {
        episodes: lengths.len(),
        mean_length: mean,
        std_length: std,
        min_length: lengths.iter().copied().min().unwrap_or(0),
        max_length: lengths.iter().copied().max().unwrap_or(0),
        env_steps: steps * env.num_envs() as u64,
        mean_return,
        std_return,
        task_params: env.task_params(),
        diverged: env.diverged_count(),
    })
}

/// Mean and population standard deviation.
fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The `--task-param name=value` flags as task parameters.
pub fn task_params(flags: &[String]) -> anyhow::Result<horde_env::TaskParams> {
    let mut params = horde_env::TaskParams::new();
    for f in flags {
        horde_env::task::parse_param(f, &mut params).map_err(anyhow::Error::msg)?;
    }
    Ok(params)
}

/// Maps uniform actions in [-1, 1) onto the env's action space: `mid +
/// half * a` per coordinate where the bounds are finite (the identity, bit
/// for bit, for [-1, 1]).
fn to_action_space(env: &dyn horde_env::BatchEnv, actions: &mut [f32]) {
    let ad = env.act_dim();
    let (lo, hi) = (env.action_low(), env.action_high());
    for (i, a) in actions.iter_mut().enumerate() {
        let (l, h) = (lo[i % ad], hi[i % ad]);
        if l.is_finite() && h.is_finite() && (l, h) != (-1.0, 1.0) {
            *a = 0.5 * (l + h) + 0.5 * (h - l) * *a;
        }
    }
}

/// Runs `horde env rollout`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let pool = super::thread_pool(args.threads)?;
    let stats = pool.install(|| rollout(&args))?;
    if args.json {
        outln!("{}", serde_json::to_string(&stats)?);
    } else {
        outln!(
            "{} episodes of {} ({} envs, seed {}): length mean {:.3} std {:.3} min {} max {}; \
             {} env steps; return mean {:.3} std {:.3}; {} diverged",
            stats.episodes,
            args.task,
            args.num_envs,
            args.seed,
            stats.mean_length,
            stats.std_length,
            stats.min_length,
            stats.max_length,
            stats.env_steps,
            stats.mean_return,
            stats.std_return,
            stats.diverged
        );
    }
    Ok(())
}
