//! `horde env rollout`: roll out a policy on a batched env until a number of
//! episodes have finished, and print episode-length statistics.

use anyhow::Context;
use horde_env::{random::uniform_actions, EnvConfig, Key, Precision};

/// The policy that picks actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// Uniform-random actions in [-1, 1) per action coordinate and step.
    Random,
}

/// Roll out a policy until `--episodes` episodes have finished.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task name (known tasks: cartpole).
    #[arg(long, default_value = "cartpole")]
    pub task: String,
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
    /// Mean episode return.
    pub mean_return: f64,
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
    };
    let mut env = horde_env::make(&args.task, &cfg).context("building the env")?;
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
            Policy::Random => uniform_actions(policy_key, steps, &mut actions),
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
    let n = lengths.len() as f64;
    let mean = lengths.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = lengths
        .iter()
        .map(|&x| (x as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    Ok(RolloutStats {
        episodes: lengths.len(),
        mean_length: mean,
        std_length: var.sqrt(),
        min_length: lengths.iter().copied().min().unwrap_or(0),
        max_length: lengths.iter().copied().max().unwrap_or(0),
        env_steps: steps * env.num_envs() as u64,
        mean_return: returns.iter().sum::<f64>() / n,
        diverged: env.diverged_count(),
    })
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
             {} env steps; mean return {:.3}; {} diverged",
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
            stats.diverged
        );
    }
    Ok(())
}
