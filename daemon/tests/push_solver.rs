//! `Controller::with_push_solver`: the push cycles are solved by the given solver, and
//! everything else is the controller's own.
//!
//! Closed loop against the dynamics `World` (corner friction, 1 ms steps), as in
//! `controller_headings.rs`. A logging wrapper records every request the controller
//! hands its solver and every result it gets back, so that each push cycle's command
//! can be checked against the solver's own output:
//!
//! * with our `Mpc` behind the trait the run is bit for bit that of
//!   `Controller::new` (solve times aside: wall clock);
//! * with a solver that answers something else (a fixed input, marker values, no plan)
//!   the commands follow that answer, so the plumbing does not fall back to the
//!   controller's own MPC or drop a field.

use std::sync::{Arc, Mutex};

use basepush_daemon::controller::{Controller, ControllerConfig, CycleOutput};
use basepush_daemon::mpc::push_solver::PushSolver;
use basepush_daemon::mpc::{CommandSource, Input, Mpc, MpcRequest, MpcResult, State};
use basepush_dynamics::world::World;
use basepush_ipc_types::{Pose2, PushGoal, TaskState};

mod support;
use support::world_input::cycle_input;

#[derive(Default)]
struct Log {
    resets: usize,
    calls: Vec<(MpcRequest, MpcResult)>,
}

/// Logs every call of the solver it wraps.
struct Logged<S> {
    inner: S,
    log: Arc<Mutex<Log>>,
}

impl<S: PushSolver> PushSolver for Logged<S> {
    fn reset(&mut self) {
        self.log.lock().expect("log").resets += 1;
        self.inner.reset();
    }
    fn solve(&mut self, req: &MpcRequest) -> MpcResult {
        let res = self.inner.solve(req);
        self.log.lock().expect("log").calls.push((*req, res));
        res
    }
    fn predicted_states(&self) -> &[State] {
        self.inner.predicted_states()
    }
}

/// Always the same answer, with marker values in every field the controller forwards.
struct Fixed;

const FIXED_INPUT: [f64; 2] = [0.125, -0.0625];

impl PushSolver for Fixed {
    fn reset(&mut self) {}
    fn solve(&mut self, _req: &MpcRequest) -> MpcResult {
        MpcResult {
            input: Input::new(FIXED_INPUT[0], FIXED_INPUT[1]),
            source: CommandSource::ShiftedPlan,
            qp_iterations: 4242,
            cost: 17.5,
            solve_ns: 123_456,
            ..MpcResult::default()
        }
    }
}

fn cfg() -> ControllerConfig {
    ControllerConfig::default()
}

/// Every cycle's output of a straight push from 0.9 m behind the box.
fn run(mut ctrl: Controller, cycles: u64) -> Vec<CycleOutput> {
    let wc = support::world_input::corner_world_config();
    let mut world = World::new(wc, [-0.9, 0.0, 0.0], [0.0; 3]).expect("world");
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(1.2, 0.3, 0.2),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let mut outs = Vec::new();
    let mut out = CycleOutput::default();
    for cycle in 0..cycles {
        let s = world.state();
        let now_ns = cycle * 100_000_000;
        let input = cycle_input(&s, now_ns, cycle, goal, 0.0);
        ctrl.cycle(&input, &mut out);
        outs.push(out);
        if out.task.0 == TaskState::Done {
            break;
        }
        world.set_body_command(out.v, out.omega);
        for _ in 0..100 {
            world.step();
        }
    }
    outs
}

/// An output as text with the wall-clock field zeroed: `{:?}` prints every f64 so that
/// it parses back to the same bits, so equal text is equal bits.
fn without_time(o: &CycleOutput) -> String {
    let mut o = *o;
    o.solve_ns = 0;
    format!("{o:?}")
}

/// The command the controller must derive from the solver's result (Eq. 1 clamp).
fn expected_command(req: &MpcRequest, res: &MpcResult) -> (f64, f64) {
    let r = cfg().robot;
    let dt = cfg().dt;
    (
        (req.x0[3] + res.input[0] * dt).clamp(0.0, r.v_max),
        (req.x0[4] + res.input[1] * dt).clamp(-r.omega_max, r.omega_max),
    )
}

fn push_cycles(outs: &[CycleOutput]) -> Vec<&CycleOutput> {
    outs.iter().filter(|o| o.solve_ns > 0).collect()
}

#[test]
fn our_mpc_behind_the_trait_gives_the_same_run_bit_for_bit() {
    let c = cfg();
    let plain = run(Controller::new(c.clone()).expect("controller"), 600);
    let log = Arc::new(Mutex::new(Log::default()));
    let mpc = Mpc::new(c.mpc.clone(), c.body, c.robot).expect("mpc");
    let solver = Logged {
        inner: mpc,
        log: log.clone(),
    };
    let ext = run(
        Controller::with_push_solver(c, Box::new(solver)).expect("controller"),
        600,
    );
    assert_eq!(
        plain.last().map(|o| o.task.0),
        Some(TaskState::Done),
        "the reference push did not reach the goal"
    );
    assert_eq!(plain.len(), ext.len(), "runs of different length");
    for (k, (a, b)) in plain.iter().zip(&ext).enumerate() {
        assert_eq!(without_time(a), without_time(b), "cycle {k} differs");
    }
    let log = log.lock().expect("log");
    let pushes = push_cycles(&ext);
    assert!(pushes.len() > 20, "only {} push cycles", pushes.len());
    assert_eq!(
        log.calls.len(),
        pushes.len(),
        "a push cycle bypassed the solver"
    );
    assert!(log.resets >= 1);
    for (out, (req, res)) in pushes.iter().zip(&log.calls) {
        let (v, omega) = expected_command(req, res);
        assert_eq!(out.v.to_bits(), v.to_bits());
        assert_eq!(out.omega.to_bits(), omega.to_bits());
        assert_eq!(out.solve_ns, res.solve_ns);
        assert_eq!(out.cost.to_bits(), res.cost.to_bits());
        assert!(out.plan.len > 0, "our MPC's plan was not published");
    }
}

#[test]
fn the_commands_follow_whatever_the_external_solver_answers() {
    let c = cfg();
    let log = Arc::new(Mutex::new(Log::default()));
    let solver = Logged {
        inner: Fixed,
        log: log.clone(),
    };
    let ext = run(
        Controller::with_push_solver(c.clone(), Box::new(solver)).expect("controller"),
        300,
    );
    let plain = run(Controller::new(c).expect("controller"), 300);
    let log = log.lock().expect("log");
    let pushes = push_cycles(&ext);
    assert!(!pushes.is_empty(), "the run never pushed");
    assert_eq!(
        log.calls.len(),
        pushes.len(),
        "a push cycle bypassed the solver"
    );
    assert!(log.resets >= 1, "a push began without resetting the solver");
    for (out, (req, res)) in pushes.iter().zip(&log.calls) {
        let (v, omega) = expected_command(req, res);
        assert_eq!(out.v.to_bits(), v.to_bits());
        assert_eq!(out.omega.to_bits(), omega.to_bits());
        assert_eq!(out.solve_ns, 123_456);
        assert_eq!(out.qp_iterations, 4242);
        assert_eq!(out.cost, 17.5);
        assert!(!out.mpc_ok, "a ShiftedPlan answer was reported as solved");
        assert_eq!(
            out.plan.len, 0,
            "a plan was published for a solver without one"
        );
    }
    let first_push = ext
        .iter()
        .position(|o| o.solve_ns > 0)
        .expect("a push cycle");
    assert_ne!(
        without_time(&ext[first_push]),
        without_time(&plain[first_push]),
        "the external answer and our MPC's gave the same output"
    );
}
