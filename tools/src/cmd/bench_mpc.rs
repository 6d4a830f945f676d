//! `basepush bench mpc`: per-solve time of our MPC at the default horizon (N = 30,
//! 2 SQP iterations) on states recorded in closed-loop eval episodes.
//!
//! The requests (initial state, goal, previous input) of every push cycle of a few
//! `basepush eval` episodes are recorded, then replayed in order through a fresh MPC
//! per episode (so the shifted-plan initial guess is what it was in the loop), and each
//! solve is timed. Figures are printed, never asserted.
//!
//! `--peers` is the extension point for the peer benchmarks (CasADi + IPOPT,
//! CasADi sqpmethod, OpEn): they are to be run on the same recorded requests, whose
//! OCP is defined in `basepush_daemon::mpc::ocp`.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use basepush_daemon::controller::ControllerConfig;
use basepush_daemon::mpc::{CommandSource, Mpc};
use basepush_dynamics::scenario::Scenario;

use super::eval::episode::{EpisodeSpec, draw_task, run_episode, task_seed};

/// Arguments of `basepush bench mpc`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Episodes whose push cycles are recorded.
    #[arg(long, default_value_t = 3)]
    pub episodes: usize,
    /// Seed of the episodes (as in `basepush eval`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Base scenario.
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    pub scenario: std::path::PathBuf,
    /// Run the peer solvers too (not built yet: the peer benchmarks are a later step).
    #[arg(long)]
    pub peers: bool,
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn line(name: &str, mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    format!(
        "{name:>28}: p50 {:9.1} us  p99 {:9.1} us  max {:9.1} us  (n = {})",
        pct(&v, 50.0),
        pct(&v, 99.0),
        v.last().copied().unwrap_or(f64::NAN),
        v.len()
    )
}

/// Runs the benchmark.
pub fn run(args: Args) -> Result<ExitCode> {
    if args.peers {
        bail!(
            "--peers: the peer benchmarks (CasADi + IPOPT, CasADi sqpmethod, OpEn) are not built yet"
        );
    }
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading the scenario {}", args.scenario.display()))?;
    let spec = EpisodeSpec {
        scenario,
        randomize: false,
        time_limit_s: 60.0,
        controller: ControllerConfig::default(),
    };
    let cfg = ControllerConfig::default();
    let mut total = Vec::new();
    let mut lin = Vec::new();
    let mut qp = Vec::new();
    let mut iters = Vec::new();
    let mut fallbacks = 0usize;
    for i in 0..args.episodes {
        let task = draw_task(&spec, task_seed(args.seed, i as u64));
        let mut rec = Vec::new();
        run_episode(&spec, &task, Some(&mut rec))?;
        let mut mpc = Mpc::new(cfg.mpc.clone(), task.body, spec.scenario.robot)?;
        for (req, _) in &rec {
            let t0 = Instant::now();
            let r = mpc.solve(req);
            total.push(t0.elapsed().as_nanos() as f64 / 1e3);
            lin.push(r.linearise_ns as f64 / 1e3);
            qp.push(r.qp_ns as f64 / 1e3);
            iters.push(r.qp_iterations as f64);
            if r.source != CommandSource::Solved {
                fallbacks += 1;
            }
        }
    }
    if total.is_empty() {
        bail!("the episodes recorded no push cycle");
    }
    let m = Mpc::new(cfg.mpc.clone(), spec.scenario.body, spec.scenario.robot)?;
    let ((nv, nr), (pnz, anz)) = m.qp_size();
    println!(
        "MPC, multiple shooting: N = {}, {} SQP iterations, QP {nv} variables x {nr} rows, nnz P {pnz}, A {anz}",
        cfg.mpc.horizon, cfg.mpc.sqp_iterations
    );
    println!("{}", line("per MPC step", total));
    println!("{}", line("rollout + linearisation", lin));
    println!("{}", line("QP refill + Clarabel", qp));
    iters.sort_by(f64::total_cmp);
    println!(
        "{:>28}: p50 {} p99 {} max {} (both SQP iterations); fallbacks {fallbacks}",
        "interior-point iterations",
        pct(&iters, 50.0),
        pct(&iters, 99.0),
        iters.last().copied().unwrap_or(f64::NAN)
    );
    println!("condensed formulation: not built (see the report); --peers: not built yet");
    Ok(ExitCode::SUCCESS)
}
