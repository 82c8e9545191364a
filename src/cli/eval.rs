//! `horde eval --load PATH`: the deterministic evaluation of a saved policy.

use anyhow::{Context, Result};
use std::path::PathBuf;

/// Arguments of `horde eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Checkpoint written by `horde train --save`.
    #[arg(long)]
    pub load: PathBuf,
    /// Envs of the evaluation [default: the checkpoint's eval_envs].
    #[arg(long)]
    pub eval_envs: Option<usize>,
    /// Control steps of the evaluation [default: the checkpoint's eval_steps].
    #[arg(long)]
    pub eval_steps: Option<usize>,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let pool = super::thread_pool(args.threads)?;
    pool.install(|| {
        let mut trainer = horde_ppo::checkpoint::load(&args.load, None)
            .with_context(|| format!("loading {}", args.load.display()))?;
        let eval = trainer.evaluate_with(args.eval_envs, args.eval_steps, &mut |_, _| {})?;
        let n = eval.returns.len();
        if args.json {
            let v = serde_json::json!({
                "checkpoint": args.load.display().to_string(),
                "iteration": trainer.iteration,
                "eval_envs": n,
                "eval_return": eval.mean_return,
                "eval_returns": eval.returns,
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            println!("eval: mean return {:.1} over {n} envs", eval.mean_return);
        }
        Ok(())
    })
}
