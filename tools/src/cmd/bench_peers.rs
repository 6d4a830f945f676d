//! `basepush bench peers`: our MPC against CasADi + IPOPT, CasADi `sqpmethod` (2 GN
//! iterations) and OpEn (PANOC + ALM) on the same OCP, model, horizon and initial
//! states (see `peers/README.md` for each peer's configuration).
//!
//! 1. Closed-loop pushes with our MPC, the plant being the prediction model itself
//!    (the push phase only, no noise): their states are the benchmark's initial states,
//!    and their success is ours.
//! 2. Model check: every peer's f(x, u) against `PredictionModel::step` on sample states
//!    and random inputs, printed before any timing.
//! 3. Open-loop timing on segments of consecutive recorded states: each segment starts
//!    from our shifted plan as the warm start, then every peer warm-starts from its own
//!    shifted solution; the time is the solver call only, measured inside the peer.
//! 4. Closed loop of a peer (`--closed-loop`): the peer replaces our MPC on the same tasks.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use basepush_daemon::mpc::ocp::{Limits, MpcConfig, Target, ix};
use basepush_daemon::mpc::{Mpc, MpcRequest};
use basepush_dynamics::prediction::{Input, PredictionModel, State};
use basepush_dynamics::{BoxParams, RobotParams};
use basepush_peer_open::{Instance, OpenPeer, OpenSettings};
use rand::{Rng, SeedableRng};

mod casadi;
use casadi::{PyPeer, spec, venv_python};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// Arguments of `basepush bench peers`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Closed-loop tasks the initial states are recorded from.
    #[arg(long, default_value_t = 50)]
    pub tasks: usize,
    /// Seed of the tasks.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Recorded states to replay instead of recording them (a file written by
    /// `--save-states`).
    #[arg(long)]
    pub states: Option<PathBuf>,
    /// Write the recorded states to this file (JSON).
    #[arg(long)]
    pub save_states: Option<PathBuf>,
    /// Consecutive states per timing segment.
    #[arg(long, default_value_t = 5)]
    pub segment: usize,
    /// Timing segments per task (spread over the push).
    #[arg(long, default_value_t = 2)]
    pub segments_per_task: usize,
    /// Peers to run (comma separated): ours, open, ipopt, sqp.
    #[arg(long, default_value = "ours,open,ipopt,sqp")]
    pub peers: String,
    /// Peers whose closed loop runs on the tasks (ours always does).
    #[arg(long, default_value = "open")]
    pub closed_loop: String,
    /// QP solver of the sqpmethod peer (qrqp or osqp).
    #[arg(long, default_value = "osqp")]
    pub qpsol: String,
    /// The Python venv of the CasADi peers (created with pip if missing).
    #[arg(long)]
    pub venv: Option<PathBuf>,
    /// The Python that creates the venv.
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// Control periods a closed-loop task may take.
    #[arg(long, default_value_t = 250)]
    pub max_steps: usize,
}

/// One recorded MPC call.
#[derive(Debug, Clone)]
struct Sample {
    task: usize,
    x0: State,
    goal: Target,
    u_prev: Input,
    warm: Vec<Input>,
}

/// One closed-loop task: start state and goal.
#[derive(Debug, Clone, Copy)]
struct Task {
    x0: State,
    goal: Target,
}

fn peers_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../peers")
}

fn tasks(model: &PredictionModel, n: usize, seed: u64) -> Vec<Task> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let th: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let x0 = model.pushing_state(
                [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), th],
                rng.random_range(0.0..0.2),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.15..0.15),
                rng.random_range(-0.08..0.08),
            );
            // goal 1–4 m from the box, within ±60° of its heading, heading change ±90°
            let d: f64 = rng.random_range(1.0..4.0);
            let bearing = x0[ix::TO] + rng.random_range(-1.05..1.05);
            let goal = Target {
                x: x0[ix::XO] + d * bearing.cos(),
                y: x0[ix::YO] + d * bearing.sin(),
                theta: x0[ix::TO] + rng.random_range(-1.57..1.57),
            };
            Task { x0, goal }
        })
        .collect()
}

fn reached(x: &State, goal: &Target) -> bool {
    let e = (x[ix::XO] - goal.x).hypot(x[ix::YO] - goal.y);
    let ey = basepush_daemon::mpc::ocp::wrap(x[ix::TO] - goal.theta).abs();
    e <= 0.05 && ey <= 5f64.to_radians()
}

/// A controller of the push phase: our MPC or a peer.
trait Pusher {
    fn reset(&mut self);
    /// The input for this period and the solve time, ns.
    fn push(&mut self, x0: &State, goal: &Target, u_prev: &Input) -> Result<(Input, u64)>;
}

struct Ours(Mpc);

impl Pusher for Ours {
    fn reset(&mut self) {
        self.0.reset();
    }
    fn push(&mut self, x0: &State, goal: &Target, u_prev: &Input) -> Result<(Input, u64)> {
        let r = self.0.solve(&MpcRequest {
            orientation: 0,
            x0: *x0,
            target: *goal,
            u_prev: *u_prev,
            budget_ns: None,
            stops: None,
        });
        Ok((r.input, r.solve_ns))
    }
}

/// A peer that keeps its own shifted solution as the warm start.
struct Shifted<P> {
    peer: P,
    plan: Option<Vec<Input>>,
}

fn shift(plan: &[Input]) -> Vec<Input> {
    let mut p = plan[1..].to_vec();
    p.push(plan[plan.len() - 1]);
    p
}

impl Pusher for Shifted<OpenRunner> {
    fn reset(&mut self) {
        self.plan = None;
        self.peer.peer.reset();
    }
    fn push(&mut self, x0: &State, goal: &Target, u_prev: &Input) -> Result<(Input, u64)> {
        let warm = match &self.plan {
            Some(p) => shift(p),
            None => vec![Input::zeros(); self.peer.n],
        };
        let r = self.peer.solve(x0, goal, u_prev, &warm)?;
        self.plan = Some(r.0.clone());
        Ok((r.0[0], r.1))
    }
}

struct OpenRunner {
    cfg: MpcConfig,
    model: PredictionModel,
    limits: Limits,
    peer: OpenPeer,
    n: usize,
    converged: usize,
    solves: usize,
}

impl OpenRunner {
    fn solve(
        &mut self,
        x0: &State,
        goal: &Target,
        u_prev: &Input,
        warm: &[Input],
    ) -> Result<(Vec<Input>, u64)> {
        let inst = Instance::new(&self.cfg, &self.model, self.limits, x0, goal, u_prev, warm);
        let r = self.peer.solve(&inst, warm).context("OpEn peer")?;
        self.solves += 1;
        self.converged += usize::from(r.converged);
        Ok((r.inputs, r.solve_ns))
    }
}

/// Closed loop of `p` on the tasks (plant: the prediction model). Returns successes,
/// the samples of every call, and the solve times.
fn closed_loop(
    p: &mut dyn Pusher,
    model: &PredictionModel,
    tasks: &[Task],
    max_steps: usize,
    record: Option<&Mpc>,
) -> Result<(usize, Vec<Sample>, Vec<u64>)> {
    let mut ok = 0;
    let mut samples = Vec::new();
    let mut times = Vec::new();
    let mut finals = Vec::new();
    let _ = record;
    for (i, t) in tasks.iter().enumerate() {
        p.reset();
        let mut x = t.x0;
        let mut u_prev = Input::zeros();
        for _ in 0..max_steps {
            if reached(&x, &t.goal) {
                ok += 1;
                break;
            }
            samples.push(Sample {
                task: i,
                x0: x,
                goal: t.goal,
                u_prev,
                warm: Vec::new(),
            });
            let (u, ns) = p.push(&x, &t.goal, &u_prev)?;
            times.push(ns);
            x = model.step(&x, &u);
            u_prev = u;
            if !x.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        finals.push((x[ix::XO] - t.goal.x).hypot(x[ix::YO] - t.goal.y));
    }
    finals.sort_by(f64::total_cmp);
    if let Some(m) = finals.get(finals.len() / 2) {
        println!(
            "  closed loop: {ok}/{} reached, median final box position error {m:.3} m",
            tasks.len()
        );
    }
    Ok((ok, samples, times))
}

fn pct(v: &mut [u64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_unstable();
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i] as f64 / 1e3
}

struct Row {
    name: String,
    times: Vec<u64>,
    quality: String,
    closed: String,
}

/// Runs the benchmark.
pub fn run(args: Args) -> Result<ExitCode> {
    if args.states.is_some() {
        bail!("--states: replaying a states file is not supported yet; omit it to record");
    }
    let which: Vec<&str> = args.peers.split(',').map(str::trim).collect();
    for w in &which {
        if !["ours", "open", "ipopt", "sqp"].contains(w) {
            bail!("--peers: unknown peer {w:?}; known: ours, open, ipopt, sqp");
        }
    }
    let cl: Vec<&str> = args.closed_loop.split(',').map(str::trim).collect();
    let cfg = MpcConfig::default();
    let body = BoxParams::paper();
    let robot = RobotParams::pmb2();
    let mpc = Mpc::new(cfg.clone(), body, robot).context("building our MPC")?;
    let model = mpc.model(0).clone();
    let limits = *mpc.limits(0);
    let n = cfg.horizon;
    let tasks = tasks(&model, args.tasks, args.seed);

    // 1. our closed loop: the states
    let mut ours = Ours(Mpc::new(cfg.clone(), body, robot)?);
    let (ours_ok, mut samples, ours_cl_times) =
        closed_loop(&mut ours, &model, &tasks, args.max_steps, None)?;
    println!(
        "recorded {} MPC calls from {} closed-loop pushes (plant: the prediction model, seed {}); ours reached the goal in {}/{}",
        samples.len(),
        tasks.len(),
        args.seed,
        ours_ok,
        tasks.len()
    );
    if let Some(path) = &args.save_states {
        let v: Vec<Value> = samples
            .iter()
            .map(|s| json!({"task": s.task, "x0": s.x0.as_slice(), "goal": [s.goal.x, s.goal.y, s.goal.theta], "u_prev": s.u_prev.as_slice()}))
            .collect();
        std::fs::write(path, serde_json::to_string(&v)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }

    // timing segments: consecutive states, the first warm-started from our plan there
    let mut segs: Vec<Vec<usize>> = Vec::new();
    for t in 0..tasks.len() {
        let idx: Vec<usize> = (0..samples.len())
            .filter(|&i| samples[i].task == t)
            .collect();
        if idx.len() < args.segment {
            continue;
        }
        for s in 0..args.segments_per_task {
            let start = (idx.len() - args.segment) * (s + 1) / (args.segments_per_task + 1);
            segs.push(idx[start..start + args.segment].to_vec());
        }
    }
    // our plan at each segment start (replay ours up to it), and our timing on them
    let mut ours_seg_times = Vec::new();
    {
        let mut m = Mpc::new(cfg.clone(), body, robot)?;
        for seg in &segs {
            let first = seg[0];
            let task = samples[first].task;
            m.reset();
            let task_first = (0..first)
                .rev()
                .take_while(|&j| samples[j].task == task)
                .last()
                .unwrap_or(first);
            let mut i = task_first;
            while i <= seg[seg.len() - 1] {
                if i == first {
                    samples[first].warm = if i == task_first {
                        vec![Input::zeros(); n]
                    } else {
                        shift(m.plan_inputs())
                    };
                }
                let s = samples[i].clone();
                let r = m.solve(&MpcRequest {
                    orientation: 0,
                    x0: s.x0,
                    target: s.goal,
                    u_prev: s.u_prev,
                    budget_ns: None,
                    stops: None,
                });
                if seg.contains(&i) {
                    ours_seg_times.push(r.solve_ns);
                }
                i += 1;
            }
        }
    }

    // 2. model check
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ 0x5eed);
    let checks: Vec<(State, Input)> = (0..20)
        .map(|_| {
            let s = &samples[rng.random_range(0..samples.len())];
            (
                s.x0,
                Input::new(
                    rng.random_range(-limits.a_max..limits.a_max),
                    rng.random_range(-limits.alpha_max..limits.alpha_max),
                ),
            )
        })
        .collect();
    let mut rows: Vec<Row> = Vec::new();
    let seg_total: usize = segs.iter().map(Vec::len).sum();
    println!(
        "timing: {} segments of {} consecutive states ({} solves per peer), N = {n}",
        segs.len(),
        args.segment,
        seg_total
    );
    if which.contains(&"ours") {
        rows.push(Row {
            name: "ours (Clarabel SQP, 2 it.)".into(),
            times: ours_seg_times,
            quality: "-".into(),
            closed: format!("{ours_ok}/{}", tasks.len()),
        });
        let mut t = ours_cl_times.clone();
        println!(
            "ours over all {} closed-loop calls: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            t.len(),
            pct(&mut t, 0.5),
            pct(&mut t, 0.99),
            pct(&mut t, 1.0)
        );
    }

    if which.contains(&"open") {
        let mut open = OpenRunner {
            cfg: cfg.clone(),
            model: model.clone(),
            limits,
            peer: OpenPeer::new(cfg.clone(), model.clone(), OpenSettings::default()),
            n,
            converged: 0,
            solves: 0,
        };
        let mut worst: f64 = 0.0;
        for (x, u) in &checks {
            worst = worst.max((open.peer.model().step(x, u) - model.step(x, u)).amax());
        }
        println!(
            "model check OpEn: max |f_peer − f_ours| = {worst:.2e} over {} samples",
            checks.len()
        );
        let mut times = Vec::new();
        for seg in &segs {
            open.peer.reset();
            let mut warm = samples[seg[0]].warm.clone();
            for &i in seg {
                let s = &samples[i];
                let (u, ns) = open.solve(&s.x0, &s.goal, &s.u_prev, &warm)?;
                times.push(ns);
                warm = shift(&u);
            }
        }
        let quality = format!("{}/{} converged", open.converged, open.solves);
        let closed = if cl.contains(&"open") {
            let mut p = Shifted {
                peer: open,
                plan: None,
            };
            let (ok, _, _) = closed_loop(&mut p, &model, &tasks, args.max_steps, None)?;
            format!("{ok}/{}", tasks.len())
        } else {
            "not run (not in --closed-loop)".into()
        };
        rows.push(Row {
            name: "OpEn PANOC+ALM".into(),
            times,
            quality,
            closed,
        });
    }

    let py_peers: Vec<(&str, &'static str)> = [
        ("ipopt", "CasADi IPOPT (exact H)"),
        ("sqp", "CasADi sqpmethod GN 2 it."),
    ]
    .into_iter()
    .filter(|(k, _)| which.contains(k))
    .collect();
    if !py_peers.is_empty() {
        let py = venv_python(&args)?;
        for (key, label) in py_peers {
            let sp = spec(&mpc, &body, key, &args.qpsol)?;
            let t0 = Instant::now();
            let mut p =
                PyPeer::start(&py, &sp, if key == "ipopt" { "ipopt" } else { "sqp" }, &mpc)?;
            println!(
                "{label}: NLP built in {:.1} s (peer-reported {:.1} s)",
                t0.elapsed().as_secs_f64(),
                p.build_s
            );
            let mut worst: f64 = 0.0;
            for (x, u) in &checks {
                let f = p.step(x, u)?;
                worst = worst.max((f - model.step(x, u)).amax());
            }
            println!(
                "model check {label}: max |f_peer − f_ours| = {worst:.2e} over {} samples",
                checks.len()
            );
            if worst.is_nan() || worst > 1e-8 {
                eprintln!("warning: {label}'s model differs from ours by {worst:.2e} (> 1e-8)");
            }
            let mut times = Vec::new();
            for seg in &segs {
                let mut warm = samples[seg[0]].warm.clone();
                let mut first = true;
                for &i in seg {
                    let s = &samples[i];
                    let (u, ns) = p.solve(&s.x0, &s.goal, &s.u_prev, &warm, !first)?;
                    first = false;
                    times.push(ns);
                    warm = shift(&u);
                }
            }
            let quality = format!("{}/{} solver success", p.success, p.solves);
            rows.push(Row {
                name: label.into(),
                times,
                quality,
                closed: "not run (Python peer: open-loop timing only, see peers/README.md)".into(),
            });
        }
    }

    let ours_p50 = rows
        .iter()
        .find(|r| r.name.starts_with("ours"))
        .map(|r| {
            let mut t = r.times.clone();
            pct(&mut t, 0.5)
        })
        .unwrap_or(f64::NAN);
    println!();
    println!(
        "{:<30} {:>10} {:>10} {:>10} {:>10}  {:<26} closed loop ({} tasks)",
        "solver (same states)",
        "p50 us",
        "p99 us",
        "max us",
        "p50/ours",
        "solver status",
        tasks.len()
    );
    for r in &mut rows {
        let (a, b, c) = (
            pct(&mut r.times, 0.5),
            pct(&mut r.times, 0.99),
            pct(&mut r.times, 1.0),
        );
        println!(
            "{:<30} {:>10.0} {:>10.0} {:>10.0} {:>10.1}  {:<26} {}",
            r.name,
            a,
            b,
            c,
            a / ours_p50,
            r.quality,
            r.closed
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    /// The CasADi peers' f(x, u) against ours, if the venv exists (skipped loudly if not:
    /// `basepush bench peers` creates it).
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
        let cfg = MpcConfig::default();
        let body = BoxParams::paper();
        let mpc = match Mpc::new(cfg, body, RobotParams::pmb2()) {
            Ok(m) => m,
            Err(e) => panic!("mpc: {e}"),
        };
        let sp = match spec(&mpc, &body, "ipopt", "osqp") {
            Ok(s) => s,
            Err(e) => panic!("spec: {e}"),
        };
        let mut p = match PyPeer::start(&py, &sp, "ipopt", &mpc) {
            Ok(p) => p,
            Err(e) => panic!("peer: {e:#}"),
        };
        let model = mpc.model(0);
        let mut worst: f64 = 0.0;
        let mut x = model.pushing_state([0.2, -0.1, 0.4], 0.2, 0.15, 0.1, 0.05);
        for k in 0..10 {
            let u = Input::new(0.2 * (k as f64).sin(), 0.5 * (k as f64 * 0.7).cos());
            let f = match p.step(&x, &u) {
                Ok(f) => f,
                Err(e) => panic!("step: {e:#}"),
            };
            let ours = model.step(&x, &u);
            worst = worst.max((f - ours).amax());
            x = ours;
        }
        assert!(worst <= 1e-9, "CasADi model differs from ours by {worst:e}");
        // and a solve of the NLP works from a zero warm start
        let goal = Target {
            x: x[ix::XO] + 2.0,
            y: x[ix::YO] + 0.5,
            theta: x[ix::TO] + 0.3,
        };
        let warm = vec![Input::zeros(); mpc.config().horizon];
        match p.solve(&x, &goal, &Input::zeros(), &warm, false) {
            Ok((u, _)) => assert_eq!(u.len(), mpc.config().horizon),
            Err(e) => panic!("solve: {e:#}"),
        }
        assert_eq!(p.success, 1, "IPOPT did not converge on a plain push");
    }
}
