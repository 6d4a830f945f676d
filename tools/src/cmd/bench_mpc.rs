//! `basepush bench mpc`: per-step time of our MPC at the default horizon (N = 30,
//! 2 SQP iterations) on states recorded in closed-loop eval episodes, for the sparse
//! multiple-shooting and the condensed QP, with a breakdown of where the time goes.
//!
//! The requests (initial state, goal, previous input) of every push cycle of a few
//! `basepush eval` episodes are recorded once, then replayed in order through a fresh
//! MPC per episode and formulation (so the shifted-plan initial guess is what it was in
//! the loop), without a time budget (every step runs its full SQP iterations), and each
//! step is timed. Figures are printed, never asserted. As the controller does, the MPC
//! is reset at every push's first cycle (a request whose path start differs from the
//! last one's): that step has no plan of its own to start from (it starts from the
//! MPC's push-start template, see `basepush_daemon::mpc`), and the table shows those
//! steps apart from the others, since they set the tail.
//!
//! `--qp riccati,clarabel` measures the Riccati interior-point backend and the Clarabel
//! backend (of each `--formulation` asked for) on the same recorded states in one run,
//! and prints the ratios riccati/clarabel of the step's p50 and p99 (ratios from one
//! run are what a shared machine can compare).
//!
//! Breakdown per step: rollout with linearisation (Jacobians, push-force gradients),
//! QP refill (assembly; condensing for the condensed QP), and Clarabel's share split by
//! its own timers into KKT factorisations, KKT solves (triangular solves with iterative
//! refinement) and the rest (data updates, cone scaling, line search, residuals).

use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use basepush_daemon::controller::ControllerConfig;
use basepush_daemon::mpc::{CommandSource, Formulation, Mpc, MpcRequest, QpSolver};
use basepush_dynamics::scenario::Scenario;

use super::eval::episode::{EpisodeSpec, Task, draw_task, run_episode, task_seed};

/// Which QP formulations to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// The sparse multiple-shooting QP.
    Sparse,
    /// The condensed (inputs and slacks only) QP.
    Condensed,
    /// Both, on the same recorded states.
    Both,
}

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
    /// QP formulation(s) Clarabel is measured on (with `--qp clarabel`); the riccati
    /// backend always solves the multiple-shooting QP in stage form.
    #[arg(long, value_enum, default_value_t = Which::Both)]
    pub formulation: Which,
    /// QP solver backend(s) to measure, comma-separated: `riccati` (basepushd's
    /// default), `clarabel` (the reference); both print their ratios.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "riccati")]
    pub qp: Vec<QpSolver>,
    /// A basepushd configuration whose `[mpc]` and `[controller]` tables (and
    /// `runtime.period_s`) the episodes are recorded and replayed with instead of the
    /// defaults, as `basepush eval --config` runs them (to time a tuning: the states a
    /// tuning visits change the figures as much as its solves do).
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
    /// The peer solvers are benchmarked by `basepush bench peers`.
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

fn line(name: &str, unit: &str, mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    format!(
        "{name:>30}: p50 {:9.1}  p99 {:9.1}  max {:9.1} {unit}",
        pct(&v, 50.0),
        pct(&v, 99.0),
        v.last().copied().unwrap_or(f64::NAN),
    )
}

/// Per-step samples of one formulation.
#[derive(Debug, Default)]
struct Samples {
    total: Vec<f64>,
    lin: Vec<f64>,
    refill: Vec<f64>,
    clarabel: Vec<f64>,
    factor: Vec<f64>,
    kkt_solve: Vec<f64>,
    clarabel_rest: Vec<f64>,
    iters_step: Vec<f64>,
    iters_qp: Vec<f64>,
    /// The steps of a push's first cycle (after the MPC's reset), and the others.
    push_first: Vec<f64>,
    push_rest: Vec<f64>,
    us_per_iter: Vec<f64>,
    solver_per_iter: Vec<f64>,
    fallbacks: usize,
    rejected: usize,
}

fn measure(
    formulation: Formulation,
    qp_solver: QpSolver,
    cfg: &ControllerConfig,
    robot: basepush_dynamics::RobotParams,
    episodes: &[(Task, Vec<MpcRequest>)],
) -> Result<(Samples, Mpc)> {
    let us = |ns: u64| ns as f64 / 1e3;
    let mut s = Samples::default();
    let mpc_cfg = basepush_daemon::mpc::MpcConfig {
        formulation,
        qp_solver,
        ..cfg.mpc.clone()
    };
    let mut last = None;
    for (task, reqs) in episodes {
        let mut mpc = Mpc::new(mpc_cfg.clone(), task.body, robot)?;
        let mut push_start = None;
        for req in reqs {
            // the controller's reset at a push's first cycle (its path start is new)
            let first = req.path_start != push_start;
            if first {
                mpc.reset();
                push_start = req.path_start;
            }
            let before = mpc.qp_timing();
            let t0 = Instant::now();
            let r = mpc.solve(req);
            let step = us(t0.elapsed().as_nanos() as u64);
            s.total.push(step);
            if first {
                s.push_first.push(step);
            } else {
                s.push_rest.push(step);
            }
            let t = mpc.qp_timing().since(&before);
            s.lin.push(us(r.linearise_ns));
            s.refill.push(us(t.refill_ns));
            s.clarabel.push(us(t.clarabel_ns));
            s.factor.push(us(t.factor_ns));
            s.kkt_solve.push(us(t.kkt_solve_ns));
            s.clarabel_rest.push(us(t
                .clarabel_ns
                .saturating_sub(t.factor_ns + t.kkt_solve_ns)));
            s.iters_step.push(t.iterations as f64);
            if t.solves > 0 {
                s.iters_qp.push(t.iterations as f64 / t.solves as f64);
            }
            if t.iterations > 0 {
                s.solver_per_iter
                    .push(us(t.clarabel_ns) / t.iterations as f64);
                s.us_per_iter
                    .push(us(t.factor_ns + t.kkt_solve_ns) / t.iterations as f64);
            }
            if r.source != CommandSource::Solved {
                s.fallbacks += 1;
            }
            if r.sqp_accepted < mpc_cfg.sqp_iterations {
                s.rejected += 1;
            }
        }
        last = Some(mpc);
    }
    let mpc = last.context("no episode to measure")?;
    Ok((s, mpc))
}

/// Prints one backend's table; returns its step p50 and p99, µs.
/// `kkt`: the backend factors a sparse KKT matrix (Clarabel), whose sizes and times
/// the table then shows; the Riccati backend has none.
fn report(name: &str, mpc: &Mpc, s: Samples, kkt: bool) -> (f64, f64) {
    let ((nv, nr), (pnz, anz)) = mpc.qp_size();
    let (knz, lnz) = mpc.qp_timing().kkt_nnz;
    if kkt {
        println!(
            "{name}: QP {nv} variables x {nr} rows, nnz P {pnz}, A {anz}; KKT nnz {knz}, LDL factor nnz {lnz}"
        );
    } else {
        println!("{name}: QP {nv} variables x {nr} rows, in stages (dense blocks, no KKT matrix)");
    }
    let n = s.total.len();
    let mut total = s.total.clone();
    total.sort_by(f64::total_cmp);
    let p = (pct(&total, 50.0), pct(&total, 99.0));
    let mut lin = s.lin.clone();
    lin.sort_by(f64::total_cmp);
    let lin50 = pct(&lin, 50.0);
    println!("{}", line("per MPC step", "us", s.total));
    let n_first = s.push_first.len();
    println!(
        "{}",
        line(
            &format!("a push's first step ({n_first})"),
            "us",
            s.push_first
        )
    );
    println!("{}", line("the other steps", "us", s.push_rest));
    println!("{}", line("rollout + linearisation", "us", s.lin));
    println!("{}", line("QP refill (+ condensing)", "us", s.refill));
    println!("{}", line("QP solver (update + solve)", "us", s.clarabel));
    if kkt {
        println!(
            "{}",
            line("  KKT factorisations (Clarabel)", "us", s.factor)
        );
        println!("{}", line("  KKT solves (+ refinement)", "us", s.kkt_solve));
        println!(
            "{}",
            line("  rest of the IP iterations", "us", s.clarabel_rest)
        );
    }
    println!("{}", line("IP iterations per step", "", s.iters_step));
    println!("{}", line("IP iterations per QP", "", s.iters_qp));
    if kkt {
        println!(
            "{}",
            line("factor + solves per IP iter", "us", s.us_per_iter)
        );
    }
    println!(
        "{}",
        line("solver time per IP iter", "us", s.solver_per_iter)
    );
    println!(
        "{:>30}: {:.0} % of the step at p50",
        "linearisation share",
        100.0 * lin50 / p.0
    );
    println!(
        "{:>30}: {n} steps, {} fell back, {} with an SQP iteration rejected",
        "steps", s.fallbacks, s.rejected
    );
    p
}

/// Runs the benchmark.
pub fn run(args: Args) -> Result<ExitCode> {
    if args.peers {
        bail!("--peers: the peer benchmarks run with `basepush bench peers`");
    }
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading the scenario {}", args.scenario.display()))?;
    let spec = EpisodeSpec {
        scenario,
        randomize: false,
        time_limit_s: 60.0,
        controller: super::eval::tuning(args.config.as_deref())?,
    };
    let cfg = spec.controller.clone();
    let episodes = record_episodes(&spec, args.seed, args.episodes)?;
    println!(
        "MPC ({}): N = {}, {} SQP iterations (QPs before the last to gap {:.0e} / feasibility {:.0e}), qp_max_iter {}, formulation {:?}, QP solver {:?}; {} recorded push cycles of {} episodes (seed {}), replayed without a budget",
        args.config
            .as_ref()
            .map_or("the defaults".to_owned(), |p| p.display().to_string()),
        cfg.mpc.horizon,
        cfg.mpc.sqp_iterations,
        cfg.mpc.early_qp_tol_gap,
        cfg.mpc.early_qp_tol_feas,
        cfg.mpc.qp_max_iter,
        cfg.mpc.formulation,
        cfg.mpc.qp_solver,
        episodes.iter().map(|(_, r)| r.len()).sum::<usize>(),
        args.episodes,
        args.seed
    );
    let which: &[(Formulation, &str)] = match args.formulation {
        Which::Sparse => &[(Formulation::MultipleShooting, "sparse multiple shooting")],
        Which::Condensed => &[(Formulation::Condensed, "condensed")],
        Which::Both => &[
            (Formulation::MultipleShooting, "sparse multiple shooting"),
            (Formulation::Condensed, "condensed"),
        ],
    };
    let mut riccati = None;
    let mut clarabel = Vec::new();
    if args.qp.contains(&QpSolver::Riccati) {
        let (s, m) = measure(
            Formulation::MultipleShooting,
            QpSolver::Riccati,
            &cfg,
            spec.scenario.robot,
            &episodes,
        )?;
        riccati = Some(report(
            "riccati (stage-structured interior point)",
            &m,
            s,
            false,
        ));
    }
    if args.qp.contains(&QpSolver::Clarabel) {
        for &(f, name) in which {
            let (s, m) = measure(f, QpSolver::Clarabel, &cfg, spec.scenario.robot, &episodes)?;
            clarabel.push((name, report(&format!("clarabel, {name}"), &m, s, true)));
        }
    }
    if let Some(r) = riccati {
        print_ratios(r, &clarabel);
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs episodes 0..`episodes` of `seed` and keeps their MPC requests, without their
/// solve budget (the replays measure whole solves).
fn record_episodes(
    spec: &EpisodeSpec,
    seed: u64,
    episodes: usize,
) -> Result<Vec<(Task, Vec<MpcRequest>)>> {
    let mut out = Vec::new();
    for i in 0..episodes {
        let task = draw_task(spec, task_seed(seed, i as u64));
        let mut rec = Vec::new();
        run_episode(spec, &task, Some(&mut rec))
            .with_context(|| format!("recording episode {i}"))?;
        let reqs: Vec<MpcRequest> = rec
            .into_iter()
            .map(|(req, _)| MpcRequest {
                budget_ns: None,
                stops: None,
                ..req
            })
            .collect();
        out.push((task, reqs));
    }
    if out.iter().all(|(_, r)| r.is_empty()) {
        bail!("the episodes recorded no push cycle");
    }
    Ok(out)
}

/// Riccati's step p50/p99 against each Clarabel formulation's, measured in this run.
fn print_ratios((r50, r99): (f64, f64), clarabel: &[(&str, (f64, f64))]) {
    for &(name, (c50, c99)) in clarabel {
        println!(
            "riccati / clarabel ({name}), same run: p50 {:.3} ({:.1}x faster), p99 {:.3} ({:.1}x faster)",
            r50 / c50,
            c50 / r50,
            r99 / c99,
            c99 / r99
        );
    }
}
