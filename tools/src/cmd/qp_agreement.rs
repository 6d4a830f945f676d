//! The Riccati QP solver against Clarabel on the MPC's own QPs: the linearisations of
//! push cycles recorded in closed-loop eval episodes (about the previous plan and about
//! zero inputs), and random ones (random plans, previous inputs and goals about the
//! same states); and one eval task run closed loop with either backend.

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use basepush_daemon::controller::ControllerConfig;
use basepush_daemon::mpc::riccati::Settings;
use basepush_daemon::mpc::riccati_qp::RiccatiQp;
use basepush_daemon::mpc::sparse::{MultipleShootingQp, QpData};
use basepush_daemon::mpc::{Input, Mpc, MpcRequest, QpSolver, SolverStatus};
use basepush_dynamics::scenario::Scenario;

use super::eval::episode::{EpisodeSpec, Task, draw_task, run_episode, task_seed};

fn spec(controller: ControllerConfig) -> EpisodeSpec {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/tiago-box.toml"
    );
    EpisodeSpec {
        scenario: Scenario::load(std::path::Path::new(path)).expect("scenario"),
        randomize: false,
        time_limit_s: 90.0,
        controller,
    }
}

/// A small deterministic generator in [−1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Tallies of the compared QPs by kind.
#[derive(Debug, Default)]
struct Kinds {
    total: usize,
    start: usize,
    near_goal: usize,
    saturated: usize,
    soft_active: usize,
    random: usize,
    /// QPs where a solver ended at its reduced tolerances (`AlmostSolved`).
    reduced: usize,
    worst_obj: f64,
    worst_u: f64,
}

struct Compare {
    cfg: basepush_daemon::mpc::MpcConfig,
    riccati: Option<RiccatiQp>,
    u_a: Vec<Input>,
    u_b: Vec<Input>,
}

impl Compare {
    /// Compares the QPs of `req`'s state off the plan: about zero inputs, and about a
    /// random plan with a random previous input and goal offset.
    fn off_plan(
        &mut self,
        mpc: &mut Mpc,
        req: &MpcRequest,
        horizon: usize,
        rng: &mut Rng,
        case: &str,
        kinds: &mut Kinds,
    ) {
        let zeros = vec![Input::zeros(); horizon];
        let d = mpc.linearise(req, &zeros);
        self.run(&d, &format!("{case} (zeros)"), kinds);
        let lim = *mpc.limits(req.orientation);
        let u: Vec<Input> = (0..horizon)
            .map(|_| Input::new(lim.a_max * rng.next(), lim.alpha_max * rng.next()))
            .collect();
        let mut rreq = *req;
        rreq.u_prev = Input::new(lim.a_max * rng.next(), lim.alpha_max * rng.next());
        rreq.target.x += 0.5 * rng.next();
        rreq.target.y += 0.5 * rng.next();
        rreq.target.theta += 0.5 * rng.next();
        let d = mpc.linearise(&rreq, &u);
        self.run(&d, &format!("{case} (random)"), kinds);
        kinds.random += 1;
    }

    /// Solves `d` with both; panics with `case` if they disagree.
    fn run(&mut self, d: &QpData<'_>, case: &str, kinds: &mut Kinds) {
        let n = d.lin.n;
        let tight = Settings::reference();
        let cfg = self.cfg.clone();
        let r = self.riccati.get_or_insert_with(|| {
            let deadline = Arc::new(AtomicU64::new(u64::MAX));
            RiccatiQp::with_settings(&cfg, d, tight, deadline, Instant::now())
        });
        let a = r.solve(d, &mut self.u_a).expect("riccati");
        let mut ms = MultipleShootingQp::reference(&self.cfg, d).expect("clarabel setup");
        let b = ms.solve(d, &mut self.u_b).expect("clarabel");
        let done = |s| matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved);
        assert!(done(b.status), "{case}: clarabel {b:?}");
        assert!(done(a.status), "{case}: riccati {a:?}");
        let reduced = a.status != SolverStatus::Solved || b.status != SolverStatus::Solved;
        let rel = (a.cost - b.cost).abs() / b.cost.abs().max(1.0);
        let du = self.u_a[..n]
            .iter()
            .zip(&self.u_b[..n])
            .map(|(x, y)| (x - y).amax())
            .fold((a.max_slack - b.max_slack).abs(), f64::max);
        let du_tol = if reduced { 1e-4 } else { 1e-5 };
        assert!(rel <= 1e-6, "{case}: objective {} vs {}", a.cost, b.cost);
        assert!(
            du <= du_tol,
            "{case}: inputs/slack differ by {du:e}: {a:?} {b:?}"
        );
        if reduced {
            kinds.reduced += 1;
        } else {
            kinds.worst_u = kinds.worst_u.max(du);
        }
        kinds.total += 1;
        kinds.worst_obj = kinds.worst_obj.max(rel);
        let lim = d.limits;
        if self.u_b[..n].iter().any(|u| {
            u[0].abs() >= lim.a_max * (1.0 - 1e-6) || u[1].abs() >= lim.alpha_max * (1.0 - 1e-6)
        }) {
            kinds.saturated += 1;
        }
        if b.max_slack > 1e-6 {
            kinds.soft_active += 1;
        }
    }
}

/// The agreement test of issue 13: ≥ 1,000 QPs, both solvers at the same tight
/// tolerances (feasibility and absolute gap 1e-12, relative gap 1e-14) reach the
/// same optimum: relative objective ≤ 1e-6, inputs and largest slack within 1e-5 in
/// the ∞-norm (the states follow from the inputs through the same dynamics).
///
/// Why so tight: these QPs are degenerate (rows and bounds weakly active), and there
/// an interior point's inputs converge only as the square root of the gap; at 1e-10,
/// answers were 2–9e-5 apart with objectives equal to 1e-11. At 1e-12 the Riccati
/// solver needs iterative refinement (`refine_steps`: 3), and either solver may end
/// at its reduced tolerances (`AlmostSolved`) when rounding stops it (the Riccati
/// recursion's Cholesky fails, Clarabel stalls): such QPs, at most 3 % of them, are
/// held to 1e-4 in the inputs (measured: at most 1.2e-5) and counted.
#[test]
fn riccati_and_clarabel_agree_on_eval_and_random_qps() {
    let cfg = ControllerConfig::default();
    let spec = spec(cfg.clone());
    let robot = spec.scenario.robot;
    let mut kinds = Kinds::default();
    let mut cmp = Compare {
        cfg: cfg.mpc.clone(),
        riccati: None,
        u_a: vec![Input::zeros(); cfg.mpc.horizon],
        u_b: vec![Input::zeros(); cfg.mpc.horizon],
    };
    let mut rng = Rng(0x5EED_1234_ABCD_0001);
    for episode in 0..7u64 {
        let task: Task = draw_task(&spec, task_seed(1, episode));
        let mut rec = Vec::new();
        run_episode(&spec, &task, Some(&mut rec)).expect("episode");
        assert!(!rec.is_empty(), "episode {episode} recorded no push cycle");
        let mut mpc = Mpc::new(cfg.mpc.clone(), task.body, robot).expect("mpc");
        let mut prev_u = Input::zeros();
        for (j, (req, _)) in rec.iter().enumerate() {
            let req = MpcRequest {
                budget_ns: None,
                stops: None,
                ..*req
            };
            let start = j == 0 || req.u_prev == Input::zeros() && prev_u != Input::zeros();
            prev_u = req.u_prev;
            let plan = mpc.plan_inputs().to_vec();
            let d = mpc.linearise(&req, &plan);
            let dist = (d.refs.goal.x - req.x0[5]).hypot(d.refs.goal.y - req.x0[6]);
            cmp.run(
                &d,
                &format!("episode {episode} cycle {j} (plan)"),
                &mut kinds,
            );
            if start {
                kinds.start += 1;
            }
            if dist < 0.15 {
                kinds.near_goal += 1;
            }
            if j % 3 == 0 {
                let case = format!("episode {episode} cycle {j}");
                cmp.off_plan(&mut mpc, &req, plan.len(), &mut rng, &case, &mut kinds);
            }
            mpc.solve(&req);
        }
    }
    eprintln!("{kinds:?}");
    assert!(kinds.total >= 1000, "{kinds:?}");
    assert!(kinds.reduced * 100 <= kinds.total * 3, "{kinds:?}");
    for (name, count) in [
        ("start", kinds.start),
        ("near goal", kinds.near_goal),
        ("saturated", kinds.saturated),
        ("soft rows active", kinds.soft_active),
        ("random", kinds.random),
    ] {
        assert!(count > 0, "no QP of kind {name}: {kinds:?}");
    }
}

/// An eval task gives the same outcome closed loop with either backend.
#[test]
fn an_eval_task_succeeds_with_either_qp_solver() {
    let mut outcomes = Vec::new();
    for solver in [QpSolver::Clarabel, QpSolver::Riccati] {
        let mut cfg = ControllerConfig::default();
        cfg.mpc.qp_solver = solver;
        let spec = spec(cfg);
        let task = draw_task(&spec, task_seed(1, 0));
        let r = run_episode(&spec, &task, None).expect("episode");
        assert_eq!(r.violations, 0, "{solver:?}");
        outcomes.push((r.success, r.final_state));
    }
    assert!(outcomes[0].0, "clarabel: {:?}", outcomes[0]);
    assert_eq!(outcomes[0], outcomes[1]);
}
