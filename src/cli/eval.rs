//! `horde eval --load PATH`: the deterministic evaluation of a saved policy.

use anyhow::Result;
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
    /// Write the result as JSON to this file (`-` or no value: stdout).
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    super::check_paths(
        &[("--json", args.json.as_deref())],
        &[("--load", Some(&args.load))],
        &[],
    )?;
    let pool = super::thread_pool(args.threads)?;
    pool.install(|| {
        let mut trainer = horde_ppo::checkpoint::load(&args.load, None)?;
        let eval = trainer.evaluate_with(args.eval_envs, args.eval_steps, &mut |_, _| {})?;
        let n = eval.returns.len();
        if let Some(path) = &args.json {
            let v = serde_json::json!({
                "checkpoint": args.load.display().to_string(),
                "iteration": trainer.iteration,
                "eval_envs": n,
                "eval_return": eval.mean_return,
                "eval_returns": eval.returns,
            });
            super::write_output(path, (serde_json::to_string_pretty(&v)? + "\n").as_bytes())?;
        }
        if args.json.as_deref().is_none_or(|p| !super::is_stdout(p)) {
            outln!("eval: mean return {:.1} over {n} envs", eval.mean_return);
        }
        Ok(())
    })
}
