//! `basepush`: the operator CLI — rollouts, evaluation, benchmarks, demo and status.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// basepush: push large objects with a mobile base.
#[derive(Debug, Parser)]
#[command(name = "basepush", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open-loop rollout of a scenario under a command sequence, written as CSV.
    Rollout(cmd::rollout::Args),
    /// Closed-loop evaluation episodes (simulator truth against the controller).
    Eval(cmd::eval::Args),
    /// Benchmarks that print their figures.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Cost and accuracy of the friction wrench (patch resolutions, corners).
    Friction(cmd::bench_dynamics::FrictionArgs),
    /// Simulated seconds per wall second of `dynamics::World` rollouts.
    Rollout(cmd::bench_dynamics::RolloutArgs),
    /// Cost of the MPC prediction model's step and Jacobians.
    Prediction(cmd::bench_prediction::Args),
    /// Lockstep simulator throughput with a trivial scripted controller.
    Sim(cmd::bench_sim::Args),
    /// MPC solve time, and peers side by side.
    Mpc(cmd::bench_mpc::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Rollout(a) => cmd::rollout::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Bench(BenchCommand::Friction(a)) => cmd::bench_dynamics::run_friction(a),
        Command::Bench(BenchCommand::Rollout(a)) => cmd::bench_dynamics::run_rollout(a),
        Command::Bench(BenchCommand::Prediction(a)) => cmd::bench_prediction::run(a),
        Command::Bench(BenchCommand::Sim(a)) => cmd::bench_sim::run(a),
        Command::Bench(BenchCommand::Mpc(a)) => cmd::bench_mpc::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("basepush: {e:#}");
            ExitCode::FAILURE
        }
    }
}
