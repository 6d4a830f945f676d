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
    /// The whole system: basepush-sim and basepushd as processes, one goal, summary and plot.
    Demo(cmd::demo::Args),
    /// Send a push goal to basepushd and wait until it is taken.
    Goal(cmd::goal::Args),
    /// Live view of basepushd's ControllerStatus (`--json --once` for scripts).
    Status(cmd::status::Args),
    /// Open-loop rollout of a scenario under a command sequence, written as CSV.
    Rollout(cmd::rollout::Args),
    /// Closed-loop evaluation episodes (simulator truth against the controller).
    Eval(cmd::eval::Args),
    /// Record every basepush service into an MCAP file (Ctrl-C stops).
    Record(cmd::record::Args),
    /// Plots of a recording, as SVG and PNG.
    Plot(cmd::plot::Args),
    /// Replay a `basepushd --record` recording through the controller (`--check`).
    Replay(cmd::replay::Args),
    /// Publish → command latency and cycle jitter of a live basepushd, from a recording's inputs.
    Latency(cmd::latency::Args),
    /// Benchmarks that print their figures.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Cost and accuracy of the friction wrench (patch resolutions, corners).
    Friction(cmd::bench_dynamics::FrictionArgs),
    /// Simulated seconds per wall second of `dynamics::World` rollouts, and how far the
    /// semi-implicit Euler and RK4 runs of each friction model end apart.
    Rollout(cmd::bench_dynamics::RolloutArgs),
    /// Cost of the MPC prediction model's step and Jacobians.
    Prediction(cmd::bench_prediction::Args),
    /// Lockstep simulator throughput with a trivial scripted controller.
    Sim(cmd::bench_sim::Args),
    /// MPC solve time, and peers side by side.
    Mpc(cmd::bench_mpc::Args),
    /// Our MPC against CasADi (IPOPT, sqpmethod) and OpEn: per-solve time on the same
    /// OCP and states, and each one's closed loop on the same eval tasks.
    Peers(cmd::bench_peers::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if matches!(cli.command, Command::Bench(_)) {
        // wall-clock figures on a shared machine: say what it was doing and offers
        println!("{}", cmd::machine::banner());
    }
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Goal(a) => cmd::goal::run(a),
        Command::Status(a) => cmd::status::run(a),
        Command::Rollout(a) => cmd::rollout::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Record(a) => cmd::record::run(a),
        Command::Plot(a) => cmd::plot::run(a),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Latency(a) => cmd::latency::run(a),
        Command::Bench(BenchCommand::Friction(a)) => cmd::bench_dynamics::run_friction(a),
        Command::Bench(BenchCommand::Rollout(a)) => cmd::bench_dynamics::run_rollout(a),
        Command::Bench(BenchCommand::Prediction(a)) => cmd::bench_prediction::run(a),
        Command::Bench(BenchCommand::Sim(a)) => cmd::bench_sim::run(a),
        Command::Bench(BenchCommand::Mpc(a)) => cmd::bench_mpc::run(a),
        Command::Bench(BenchCommand::Peers(a)) => cmd::bench_peers::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("basepush: {e:#}");
            ExitCode::FAILURE
        }
    }
}
