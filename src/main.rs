//! `horde`: the command-line front end. Every subcommand is a thin layer over
//! the library crates (`horde-mjcf`, `horde-physics`, `horde-env`,
//! `horde-nn`, `horde-ppo`, `horde-lab`); argument structs and their `run`
//! functions live in `src/cli/`, one module per subcommand.

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use std::sync::LazyLock;

/// horde: batched MuJoCo-compatible physics and PPO for robot learning.
#[derive(Parser)]
#[command(name = "horde", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect MJCF models.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Replay MuJoCo conformance fixtures through the batched engine and report errors.
    Conformance(cli::conformance::Args),
    /// Run environments.
    #[command(subcommand)]
    Env(EnvCommand),
    /// Train a PPO policy.
    Train(Box<cli::train::Args>),
    /// Evaluate a saved policy.
    Eval(cli::eval::Args),
    /// Benchmarks: physics, environments, training.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Throughput sweep over num_envs (whole PPO iterations).
    Sweep(cli::sweep::Args),
    /// Fixed-budget tradeoff: more envs = more data/s but fewer gradient updates.
    Tradeoff(cli::tradeoff::Args),
    /// The seeded band: one training run per seed, median and quartiles of the eval return.
    Seeds(cli::seeds::Args),
    /// Measure the default training run end to end and update wallclock.csv.
    Wallclock(cli::wallclock::Args),
    /// Turn a recorded run into a self-contained HTML replay page.
    Replay(cli::replay::Args),
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Compile an MJCF file and print the model.
    Info(cli::model::InfoArgs),
}

#[derive(Subcommand)]
enum EnvCommand {
    /// Roll out a policy until a number of episodes have finished.
    Rollout(cli::env_rollout::Args),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Physics steps per second vs number of worlds.
    Physics(cli::bench_physics::Args),
    /// Environment steps per second vs number of envs.
    Env(cli::bench_env::Args),
    /// PPO iteration split into rollout and update, with achieved GFLOP/s.
    Train(cli::bench_train::Args),
}

fn main() -> ExitCode {
    LazyLock::force(&cli::START);
    let cli = Cli::parse();
    // The commands that split their work over the ranks of an MPI job join
    // them; the others refuse to run as one of several ranks.
    let joined = match &cli.command {
        Command::Train(_) | Command::Seeds(_) | Command::Sweep(_) | Command::Tradeoff(_) => {
            cli::ranks::init()
        }
        Command::Model(_) => cli::ranks::refuse_unsplit("model"),
        Command::Conformance(_) => cli::ranks::refuse_unsplit("conformance"),
        Command::Env(_) => cli::ranks::refuse_unsplit("env"),
        Command::Eval(_) => cli::ranks::refuse_unsplit("eval"),
        Command::Bench(_) => cli::ranks::refuse_unsplit("bench"),
        Command::Wallclock(_) => cli::ranks::refuse_unsplit("wallclock"),
        Command::Replay(_) => cli::ranks::refuse_unsplit("replay"),
    };
    if let Err(e) = joined {
        cli::err_line(format_args!("error: {e:#}"));
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Model(ModelCommand::Info(a)) => cli::model::run_info(a),
        Command::Conformance(a) => cli::conformance::run(a),
        Command::Env(EnvCommand::Rollout(a)) => cli::env_rollout::run(a),
        Command::Train(a) => cli::train::run(*a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Bench(BenchCommand::Physics(a)) => cli::bench_physics::run(a),
        Command::Bench(BenchCommand::Env(a)) => cli::bench_env::run(a),
        Command::Bench(BenchCommand::Train(a)) => cli::bench_train::run(a),
        Command::Sweep(a) => cli::sweep::run(a),
        Command::Tradeoff(a) => cli::tradeoff::run(a),
        Command::Seeds(a) => cli::seeds::run(a),
        Command::Wallclock(a) => cli::wallclock::run(a),
        Command::Replay(a) => cli::replay::run(a),
    };
    // Every message is printed before the ranks leave MPI together (a
    // rank that exits first, non-zero, makes mpirun end the others).
    let lead = cli::ranks::world().rank() == 0;
    let code = match &result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<cli::Interrupted>() {
            // Not a failure: every rank stopped after the same iteration
            // and the files were written.
            Some(i) => {
                if lead {
                    cli::err_line(format_args!("{i}"));
                }
                ExitCode::from(130)
            }
            None => {
                // With several ranks: names this rank and ends them all.
                cli::ranks::fail(&format!("error: {e:#}"));
                cli::err_line(format_args!("error: {e:#}"));
                ExitCode::FAILURE
            }
        },
    };
    cli::ranks::finish();
    code
}
