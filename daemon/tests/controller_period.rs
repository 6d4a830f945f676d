//! Control periods shorter than the MPC's prediction step (0.1 s): the same straight
//! push at a 100 ms, 20 ms and 10 ms period, closed loop against the dynamics `World`
//! (corner friction, 1 ms steps). At every period the box must reach the goal without
//! a contact loss or re-approach, and the published plan's node spacing must be the
//! prediction step, not the control period.

use basepush_daemon::controller::{Controller, ControllerConfig, CycleOutput};
use basepush_dynamics::world::World;
use basepush_ipc_types::{Pose2, PushGoal, TaskState};

mod support;
use support::world_input::cycle_input;

struct Run {
    reached_s: Option<f64>,
    contact_losses: u64,
    reapproaches: u32,
    node_dt_ns: Vec<u64>,
}

/// The push at `period_ms`; the task rules that count cycles are scaled so that they
/// mean the same times as at 100 ms.
fn push(period_ms: u64) -> Run {
    let wc = support::world_input::corner_world_config();
    let mut world = World::new(wc, [-0.9, 0.0, 0.0], [0.0; 3]).expect("world");
    let mut cfg = ControllerConfig {
        dt: period_ms as f64 * 1e-3,
        ..ControllerConfig::default()
    };
    let scale = (100 / period_ms) as u32;
    let t = &mut cfg.task;
    t.lost_cycles *= scale;
    t.engage_cycles *= scale;
    t.stall_cycles *= scale;
    t.solver_failures *= scale;
    t.progress_cycles *= scale;
    t.rest_cycles *= scale;
    let mut ctrl = Controller::new(cfg).expect("controller");
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(0.8, 0.0, 0.0),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let mut out = CycleOutput::default();
    let mut run = Run {
        reached_s: None,
        contact_losses: 0,
        reapproaches: 0,
        node_dt_ns: Vec::new(),
    };
    let period_ns = period_ms * 1_000_000;
    for cycle in 0..(40_000 / period_ms) {
        let now_ns = cycle * period_ns;
        let input = cycle_input(&world.state(), now_ns, cycle, goal, 0.0);
        ctrl.cycle(&input, &mut out);
        if out.plan.len > 0 && !run.node_dt_ns.contains(&out.plan.node_dt_ns) {
            run.node_dt_ns.push(out.plan.node_dt_ns);
        }
        if out.task.0 == TaskState::Done {
            run.reached_s = Some(now_ns as f64 * 1e-9);
            break;
        }
        world.set_body_command(out.v, out.omega);
        for _ in 0..period_ms {
            world.step();
        }
    }
    run.contact_losses = ctrl.task().contact_losses();
    run.reapproaches = ctrl.task().reapproaches();
    run
}

#[test]
fn pushes_at_100_20_and_10_ms_periods_reach_the_goal_in_one_go() {
    let mut times = Vec::new();
    for period_ms in [100, 20, 10] {
        let r = push(period_ms);
        let Some(t) = r.reached_s else {
            panic!("{period_ms} ms: the goal was not reached");
        };
        assert_eq!(r.contact_losses, 0, "{period_ms} ms: contact lost");
        assert_eq!(r.reapproaches, 0, "{period_ms} ms: a re-approach");
        assert_eq!(
            r.node_dt_ns,
            vec![100_000_000],
            "{period_ms} ms: the plan's nodes are the prediction steps"
        );
        times.push((period_ms, t));
    }
    println!("period → time to goal: {times:?}");
    // a shorter period reacts sooner; it must not be much slower than the paper's
    let t100 = times[0].1;
    for &(p, t) in &times[1..] {
        assert!(
            t < 1.5 * t100,
            "{p} ms: {t:.1} s against {t100:.1} s at 100 ms"
        );
    }
}
