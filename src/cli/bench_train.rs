//! `horde bench train`: whole PPO iterations split into rollout and update,
//! with the achieved GFLOP/s of the network work.

use anyhow::Result;
use horde_ppo::{PpoConfig, Trainer};

/// Arguments of `horde bench train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Comma-separated num_envs values.
    #[arg(long, value_delimiter = ',', default_value = "64,256")]
    pub num_envs: Vec<usize>,
    /// Untimed warm-up iterations per num_envs.
    #[arg(long, default_value_t = 1)]
    pub warmup: usize,
    /// Timed iterations per num_envs.
    #[arg(long, default_value_t = 5)]
    pub iters: usize,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    if args.iters == 0 {
        anyhow::bail!("--iters must be at least 1");
    }
    let pool = super::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let mut rows = Vec::new();
        for &n in &args.num_envs {
            let base = PpoConfig::default();
            let cfg = PpoConfig {
                num_envs: n,
                total_steps: n * base.num_steps * (args.warmup + args.iters),
                ..base
            };
            let mut trainer = Trainer::new(cfg.clone())?;
            let (rollout_flops, update_flops) = trainer.flops_per_iteration();
            let (mut roll, mut upd) = (0.0, 0.0);
            for k in 0..args.warmup + args.iters {
                let (_, t) = trainer.iterate(&mut |_, _| {})?;
                let left = args.warmup + args.iters - k - 1;
                let est = (t.rollout_s + t.update_s) * left as f64;
                if k == 0 && est > super::slow_secs() {
                    errln!(
                        "num_envs {n}: the other {left} iterations of this size will take about \
                         {est:.1} s (the first took {:.2} s)",
                        t.rollout_s + t.update_s
                    );
                }
                if k >= args.warmup {
                    roll += t.rollout_s;
                    upd += t.update_s;
                }
            }
            let k = args.iters as f64;
            let (roll, upd) = (roll / k, upd / k);
            let sps = cfg.batch_size() as f64 / (roll + upd);
            rows.push(serde_json::json!({
                "num_envs": n,
                "env_steps_per_sec": sps,
                "sec_per_iter": roll + upd,
                "rollout_s": roll,
                "update_s": upd,
                "rollout_env_steps_per_sec": cfg.batch_size() as f64 / roll,
                "update_gflops": update_flops / upd / 1e9,
                "rollout_gflops_network": rollout_flops / roll / 1e9,
                "update_flops_per_env_step": update_flops / cfg.batch_size() as f64,
            }));
            if !args.json {
                outln!(
                    "num_envs {n:>6}  {:>11} env-steps/s  iter {:.4}s = rollout {:.4}s + update {:.4}s  update {:.1} GFLOP/s",
                    horde_lab::sweep_analysis::fmt_rate(sps),
                    roll + upd,
                    roll,
                    upd,
                    update_flops / upd / 1e9
                );
            }
        }
        if args.json {
            let v = serde_json::json!({"threads": threads, "results": rows});
            outln!("{}", serde_json::to_string_pretty(&v)?);
        }
        Ok(())
    })
}
