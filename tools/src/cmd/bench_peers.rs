//! `basepush bench peers`: our MPC against CasADi + IPOPT, CasADi `sqpmethod` (2 GN
//! iterations) and OpEn (PANOC + ALM) on the same OCP, model, horizon and initial
//! states, and each one's closed loop on the same `basepush eval` tasks (see
//! `peers/README.md` for each peer's configuration).
//!
//! 1. **Our closed loop**: `basepush eval`'s episodes (the simulator's truth, sensor
//!    noise, the task logic, the time limit) on tasks 0..`--tasks` of `--seed` drawn
//!    from `--scenario`. Every MPC request of their push cycles (state on the contact
//!    manifold, goal, last input, and the box orientation the controller pushes) is a
//!    benchmark state; `--states FILE` takes them from a file of `--save-states`
//!    instead.
//! 2. **Model check**: every peer's f(x, u) against `PredictionModel::step` of the
//!    state's orientation, on sample states and random inputs, printed before any
//!    timing.
//! 3. **Open-loop timing** on segments of consecutive states inside one push: each
//!    segment starts from our shifted plan there as the warm start, then every peer
//!    warm-starts from its own shifted solution; the time is the solver call only,
//!    measured inside the peer. Each peer has one instance per orientation.
//! 4. **Peers' closed loops** (`--closed-loop`): the peer replaces our MPC as the
//!    controller's push solver (`Controller::with_push_solver`) inside the same eval
//!    episodes, on the first `--closed-loop-tasks` tasks, `--jobs` threads each with
//!    its own peer instances. A peer solve that errors or does not converge gives a
//!    counted fallback command (zero acceleration), never an abort.

mod casadi;
mod closed_loop;
mod open_loop;
mod peer;
mod states;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use basepush_daemon::mpc::ocp::MpcConfig;
use basepush_daemon::mpc::{Mpc, QpSolver};
use basepush_dynamics::prediction::{Input, State};
use basepush_dynamics::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::eval::episode::{EpisodeSpec, daemon_config, draw_task, task_seed};
use closed_loop::{Summary, percentile, summarize};
use open_loop::{Timing, open_loop};
use peer::{ClosedLoopCounts, Kind, Pool, PyEnv};
use states::Sample;

/// Arguments of `basepush bench peers`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Tasks of `basepush eval` (seed `--seed`, scenario `--scenario`): our closed loop
    /// runs on all of them and its MPC calls are the benchmark's states.
    #[arg(long, default_value_t = 50)]
    pub tasks: usize,
    /// Seed of the tasks (as in `basepush eval`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Base scenario (box, robot, sensors, simulation step).
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    pub scenario: PathBuf,
    /// Simulated time limit per task, s (as in `basepush eval`).
    #[arg(long, default_value_t = 90.0)]
    pub time_limit: f64,
    /// Take the open-loop states from this file (written by `--save-states`) instead
    /// of our closed loop's; the closed loops still run on `--tasks`/`--seed`.
    #[arg(long)]
    pub states: Option<PathBuf>,
    /// Write the states (with their orientation) to this file (JSON).
    #[arg(long)]
    pub save_states: Option<PathBuf>,
    /// Consecutive states (inside one push) per timing segment.
    #[arg(long, default_value_t = 5)]
    pub segment: usize,
    /// Timing segments per task (spread over its pushes).
    #[arg(long, default_value_t = 2)]
    pub segments_per_task: usize,
    /// Solvers (comma separated): ours, open, ipopt, sqp. Ours always runs: it records
    /// the states and is the reference of the ratios.
    #[arg(long, default_value = "ours,open,ipopt,sqp")]
    pub peers: String,
    /// Peers whose closed loop runs (comma separated, or `none`); default: every peer
    /// of `--peers`. Ours always runs on all tasks.
    #[arg(long)]
    pub closed_loop: Option<String>,
    /// Run the peers' closed loops on the first M tasks only (the slow CasADi peers:
    /// IPOPT takes about 0.1 s per solve and a task some 400 push cycles); the table
    /// then says k/M. Default: all tasks.
    #[arg(long, value_name = "M")]
    pub closed_loop_tasks: Option<usize>,
    /// Worker threads of the closed loops; each owns its peer instances (a CasADi peer:
    /// one Python process per thread and orientation).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Our MPC's QP solver (`mpc.qp_solver` of basepushd.toml, whose default is
    /// riccati), in its closed loop and its timed solves.
    #[arg(long, value_enum, default_value = "riccati")]
    pub qp_solver: QpSolver,
    /// QP solver of the sqpmethod peer (qrqp or osqp).
    #[arg(long, default_value = "osqp")]
    pub qpsol: String,
    /// The Python venv of the CasADi peers (created with pip if missing; default
    /// peers/.venv).
    #[arg(long)]
    pub venv: Option<PathBuf>,
    /// The Python that creates the venv.
    #[arg(long, default_value = "python3")]
    pub python: String,
}

fn peers_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../peers")
}

fn parse_peers(list: &str, flag: &str) -> Result<Vec<Kind>> {
    let mut kinds = Vec::new();
    for w in list.split(',').map(str::trim).filter(|w| !w.is_empty()) {
        if w == "ours" || w == "none" {
            continue;
        }
        match Kind::parse(w) {
            Some(k) if !kinds.contains(&k) => kinds.push(k),
            Some(_) => {}
            None => bail!("{flag}: unknown solver {w:?}; known: ours, open, ipopt, sqp"),
        }
    }
    Ok(kinds)
}

fn us(v: &[u64]) -> Vec<f64> {
    let mut v: Vec<f64> = v.iter().map(|&n| n as f64 / 1e3).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Runs the benchmark.
pub fn run(args: Args) -> Result<ExitCode> {
    check_args(&args)?;
    let kinds = parse_peers(&args.peers, "--peers")?;
    let closed = match &args.closed_loop {
        Some(list) => parse_peers(list, "--closed-loop")?,
        None => kinds.clone(),
    };
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading the scenario {}", args.scenario.display()))?;
    let mut controller = basepush_daemon::controller::ControllerConfig::default();
    controller.mpc.qp_solver = args.qp_solver;
    let spec = EpisodeSpec {
        scenario,
        randomize: false,
        time_limit_s: args.time_limit,
        controller,
    };
    // without --randomize every task has the scenario's box: one OCP for all
    let task0 = draw_task(&spec, task_seed(args.seed, 0));
    let cfg = daemon_config(&spec, &task0)?.controller_config();
    let mpc_cfg: &MpcConfig = &cfg.mpc;
    let n = mpc_cfg.horizon;

    // a states file is read first: a bad one fails before the closed loops run
    let loaded = args.states.as_deref().map(states::load).transpose()?;

    // 1. our closed loop: the states
    let record = loaded.is_none();
    let ours_eps = closed_loop::run(
        &spec,
        args.seed,
        args.tasks,
        args.jobs,
        "ours",
        record,
        &|| None,
    )?;
    let ours_name = format!("ours ({:?} SQP, 2 it.)", spec.controller.mpc.qp_solver);
    let ours_cl = summarize(&ours_name, &ours_eps, args.tasks, None);
    let mut samples = benchmark_states(&args, loaded, &ours_eps)?;

    // 2./3. segments, our warm starts and times, the model check states
    let (segs, starts) = states::segments(&samples, args.segment, args.segments_per_task, cfg.dt);
    let mut ours = Mpc::new(cfg.mpc.clone(), cfg.body, cfg.robot).context("building our MPC")?;
    let ours_times = states::our_warm_starts(&mut ours, &mut samples, &segs, &starts);
    let checks = model_check_states(args.seed, &samples, &ours);
    println!(
        "timing: {} segments of {} consecutive states inside one push ({} solves per solver), N = {n}",
        segs.len(),
        args.segment,
        segs.iter().map(Vec::len).sum::<usize>()
    );
    let env = py_env(&args, &kinds, &closed)?;
    let mut rows = vec![Timing {
        name: ours_cl.name.clone(),
        times: ours_times,
        status: "-".into(),
    }];
    for &k in &kinds {
        rows.push(open_loop(
            k,
            &cfg,
            env.as_ref(),
            &samples,
            &segs,
            &checks,
            &ours,
        )?);
    }

    // 4. the peers' closed loops
    let summaries = closed_loops(&args, &spec, &closed, env.as_ref(), ours_cl, &ours_eps)?;
    print_tables(&rows, &summaries, args.tasks, &closed, &kinds);
    Ok(ExitCode::SUCCESS)
}

/// Rejects counts and limits that would make an empty or endless run.
fn check_args(args: &Args) -> Result<()> {
    if args.tasks == 0 || args.jobs == 0 || args.segment == 0 || args.closed_loop_tasks == Some(0) {
        bail!("--tasks, --jobs, --segment and --closed-loop-tasks must be at least 1");
    }
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        bail!("--time-limit must be a positive number of seconds");
    }
    Ok(())
}

/// The open-loop states: those of `--states` if given, else every MPC request our
/// closed loop recorded; saved to `--save-states` if asked.
fn benchmark_states(
    args: &Args,
    loaded: Option<(Vec<Sample>, u64, usize)>,
    ours_eps: &[closed_loop::Episode],
) -> Result<Vec<Sample>> {
    let samples: Vec<Sample> = if let (Some((s, seed, tasks)), Some(path)) = (loaded, &args.states)
    {
        println!(
            "states: {} MPC calls from {} (recorded from {tasks} tasks of seed {seed})",
            s.len(),
            path.display()
        );
        s
    } else {
        let s: Vec<Sample> = ours_eps
            .iter()
            .flat_map(|e| {
                e.record
                    .iter()
                    .map(|(r, t)| Sample::from_request(e.index, *t, r))
            })
            .collect();
        let o1 = s.iter().filter(|s| s.orientation == 1).count();
        println!(
            "states: {} MPC calls ({} on orientation 0, {o1} on orientation 1: depth and width swapped) of our eval episodes on {} tasks (seed {}, {})",
            s.len(),
            s.len() - o1,
            args.tasks,
            args.seed,
            args.scenario.display()
        );
        s
    };
    if samples.is_empty() {
        bail!("no MPC call to benchmark: no episode reached a push");
    }
    if let Some(path) = &args.save_states {
        states::save(path, args.seed, args.tasks, &args.scenario, &samples)?;
    }
    Ok(samples)
}

/// 20 (orientation, state, input) triples of the model check: states drawn from the
/// samples, inputs uniform inside our limits, from a seed derived from `seed`.
fn model_check_states(seed: u64, samples: &[Sample], ours: &Mpc) -> Vec<(usize, State, Input)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    (0..20)
        .map(|_| {
            let s = &samples[rng.random_range(0..samples.len())];
            let lim = ours.limits(s.orientation);
            let u = Input::new(
                rng.random_range(-lim.a_max..lim.a_max),
                rng.random_range(-lim.alpha_max..lim.alpha_max),
            );
            (s.orientation, State::from_column_slice(&s.x0), u)
        })
        .collect()
}

/// The Python environment of the CasADi peers, when any of them runs.
fn py_env(args: &Args, kinds: &[Kind], closed: &[Kind]) -> Result<Option<PyEnv>> {
    if !kinds.iter().chain(closed).any(|k| *k != Kind::Open) {
        return Ok(None);
    }
    Ok(Some(PyEnv {
        python: casadi::venv_python(args.venv.as_deref(), &args.python)?,
        qpsol: args.qpsol.clone(),
    }))
}

/// The closed-loop rows: ours (on all tasks, and on the peers' tasks when fewer),
/// then each peer of `closed`.
fn closed_loops(
    args: &Args,
    spec: &EpisodeSpec,
    closed: &[Kind],
    env: Option<&PyEnv>,
    ours_cl: Summary,
    ours_eps: &[closed_loop::Episode],
) -> Result<Vec<Summary>> {
    let cl_tasks = args.closed_loop_tasks.unwrap_or(args.tasks).min(args.tasks);
    let mut summaries: Vec<Summary> = vec![ours_cl];
    if cl_tasks < args.tasks {
        summaries.push(summarize(
            &format!("ours, first {cl_tasks} tasks"),
            ours_eps,
            cl_tasks,
            None,
        ));
    }
    for &k in closed {
        summaries.push(peer_closed_loop(args, spec, k, env, cl_tasks)?);
    }
    Ok(summaries)
}

/// Peer `k`'s closed loop on the first `cl_tasks` tasks, as the push solver of the
/// eval episodes.
fn peer_closed_loop(
    args: &Args,
    spec: &EpisodeSpec,
    k: Kind,
    env: Option<&PyEnv>,
    cl_tasks: usize,
) -> Result<Summary> {
    let counts = Arc::new(ClosedLoopCounts::default());
    let make = || Some(Pool::new(k, env.cloned(), counts.clone()));
    let eps = closed_loop::run(
        spec,
        args.seed,
        cl_tasks,
        args.jobs,
        k.label(),
        false,
        &make,
    )?;
    Ok(summarize(k.label(), &eps, cl_tasks, Some(&counts)))
}

fn print_tables(
    rows: &[Timing],
    summaries: &[Summary],
    tasks: usize,
    closed: &[Kind],
    kinds: &[Kind],
) {
    let ours_p50 = percentile(&us(&rows[0].times), 50.0);
    println!();
    println!(
        "{:<30} {:>10} {:>10} {:>10} {:>9}  solver status",
        "open loop (same states)", "p50 us", "p99 us", "max us", "p50/ours"
    );
    for r in rows {
        let t = us(&r.times);
        let p50 = percentile(&t, 50.0);
        println!(
            "{:<30} {:>10.0} {:>10.0} {:>10.0} {:>9.1}  {}",
            r.name,
            p50,
            percentile(&t, 99.0),
            t.last().copied().unwrap_or(f64::NAN),
            p50 / ours_p50,
            r.status
        );
    }
    println!();
    println!(
        "{:<30} {:>9} {:>12} {:>7} {:>6} {:>8} {:>11} {:>11} {:>10}",
        format!("closed loop (eval tasks, {tasks})"),
        "success",
        "median t s",
        "losses",
        "viol",
        "solves",
        "solve p50us",
        "solve p99us",
        "fallbacks"
    );
    for s in summaries {
        let fb = match s.errors {
            Some((e, u)) => format!("{} ({e} err, {u} not usable)", s.fallbacks),
            None => s.fallbacks.to_string(),
        };
        println!(
            "{:<30} {:>9} {:>12.1} {:>7} {:>6} {:>8} {:>11.0} {:>11.0} {:>10}",
            s.name,
            format!("{}/{}", s.successes, s.tasks),
            s.median_time_s,
            s.contact_losses,
            s.violations,
            s.solves,
            s.p50_us,
            s.p99_us,
            fb
        );
    }
    for k in kinds.iter().filter(|k| !closed.contains(k)) {
        println!("{:<30} not run (not in --closed-loop)", k.label());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_daemon::controller::ControllerConfig;
    use basepush_daemon::mpc::MpcRequest;
    use basepush_daemon::mpc::ocp::{Target, ix};
    use peer::Peer;
    use std::process::Command;

    fn args(flags: &[&str]) -> Args {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            a: Args,
        }
        // the tests run in tools/, the default scenario path is the workspace root's
        let scenario = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/scenarios/tiago-box.toml"
        );
        let argv = ["peers", "--scenario", scenario]
            .into_iter()
            .chain(flags.iter().copied());
        <Cli as clap::Parser>::parse_from(argv).a
    }

    /// Bad flags and an unreadable states file are errors that name them; all are
    /// checked before any episode runs (else this test would take minutes).
    #[test]
    fn bad_arguments_are_rejected_up_front() {
        for (flags, want) in [
            (&["--closed-loop-tasks", "0"][..], "--closed-loop-tasks"),
            (&["--jobs", "0"][..], "--jobs"),
            (&["--peers", "ours,foo"][..], "unknown solver \"foo\""),
            (&["--closed-loop", "bar"][..], "unknown solver \"bar\""),
            (&["--time-limit=-1"][..], "--time-limit"),
            (
                &["--states", "/nonexistent/states.json"][..],
                "reading /nonexistent",
            ),
        ] {
            let e = match run(args(flags)) {
                Ok(_) => panic!("{flags:?} was accepted"),
                Err(e) => format!("{e:#}"),
            };
            assert!(e.contains(want), "{flags:?}: {e}");
        }
    }

    /// The CasADi peers' f(x, u) against ours on both orientations, and a solve, if the
    /// venv exists (skipped loudly if not: `basepush bench peers` creates it).
    #[test]
    fn casadi_model_matches_ours_when_the_venv_exists() {
        let py = peers_dir().join(".venv/bin/python");
        let has_casadi = Command::new(&py)
            .args(["-c", "import casadi"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !has_casadi {
            eprintln!(
                "SKIPPED: no CasADi venv at {} (run `basepush bench peers` once to create it)",
                py.display()
            );
            return;
        }
        let cfg = ControllerConfig::default();
        let env = PyEnv {
            python: py,
            qpsol: "osqp".into(),
        };
        let mut p = match Peer::new(Kind::Ipopt, &cfg, Some(&env)) {
            Ok(p) => p,
            Err(e) => panic!("peer: {e:#}"),
        };
        for o in 0..2 {
            let model = p.model(o).clone();
            let mut worst: f64 = 0.0;
            let mut x = model.pushing_state([0.2, -0.1, 0.4], 0.2, 0.15, 0.1, 0.05);
            for k in 0..10 {
                let u = Input::new(0.2 * (k as f64).sin(), 0.5 * (k as f64 * 0.7).cos());
                let f = match p.step(o, &x, &u) {
                    Ok(f) => f,
                    Err(e) => panic!("step: {e:#}"),
                };
                let ours = model.step(&x, &u);
                worst = worst.max((f - ours).amax());
                x = ours;
            }
            assert!(
                worst <= 1e-9,
                "orientation {o}: CasADi model differs from ours by {worst:e}"
            );
            // and a solve of the NLP works from a zero warm start
            let req = MpcRequest {
                orientation: o,
                x0: x,
                target: Target {
                    x: x[ix::XO] + 2.0,
                    y: x[ix::YO] + 0.5,
                    theta: x[ix::TO] + 0.3,
                },
                path_start: None,
                yc_ref: 0.0,
                u_prev: Input::zeros(),
                budget_ns: None,
                stops: None,
                now_ns: 0,
            };
            let warm = vec![Input::zeros(); cfg.mpc.horizon];
            match p.solve(&req, &warm, false) {
                Ok(s) => {
                    assert_eq!(s.inputs.len(), cfg.mpc.horizon);
                    assert!(s.usable, "IPOPT did not converge on a plain push");
                }
                Err(e) => panic!("solve: {e:#}"),
            }
        }
    }
}
