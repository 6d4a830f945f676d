//! The turning push (issue 14, item 2): a box a few centimetres from its goal but
//! 8° off its heading. Pushed at the face's centre, a frictionless contact cannot
//! turn it; the task machine's turning push touches the face off its centre, on the
//! side that turns the box towards the goal's heading, and the MPC keeps the contact
//! there while the heading is off. Closed loop against the dynamics `World` (corner
//! friction, 1 ms steps), the same start with turning pushes on and off.

use basepush_daemon::controller::{Controller, ControllerConfig, CycleOutput};
use basepush_dynamics::world::World;
use basepush_dynamics::wrap_angle;
use basepush_ipc_types::{Pose2, PushGoal, TaskState};

mod support;
use support::world_input::cycle_input;

struct Run {
    reached_s: Option<f64>,
    yaw_error_deg: f64,
    contact_losses: u64,
}

fn run(turn_distance: f64) -> Run {
    let wc = support::world_input::corner_world_config();
    let mut world = World::new(wc, [-0.9, 0.0, 0.0], [0.0; 3]).expect("world");
    let mut cfg = ControllerConfig::default();
    cfg.task.turn_distance = turn_distance;
    let mut ctrl = Controller::new(cfg).expect("controller");
    let goal_theta = 8f64.to_radians();
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(0.04, 0.0, goal_theta),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let mut out = CycleOutput::default();
    let mut reached_s = None;
    for cycle in 0..400u64 {
        let now_ns = cycle * 100_000_000;
        let input = cycle_input(&world.state(), now_ns, cycle, goal, 0.0);
        ctrl.cycle(&input, &mut out);
        if out.task.0 == TaskState::Done {
            reached_s = Some(now_ns as f64 * 1e-9);
            break;
        }
        world.set_body_command(out.v, out.omega);
        for _ in 0..100 {
            world.step();
        }
    }
    let s = world.state();
    Run {
        reached_s,
        yaw_error_deg: wrap_angle(goal_theta - s.object[2]).abs().to_degrees(),
        contact_losses: ctrl.task().contact_losses(),
    }
}

#[test]
fn a_push_off_the_face_centre_turns_a_box_that_a_centred_push_cannot() {
    let turning = run(0.15);
    let centred = run(0.0);
    eprintln!(
        "turning: reached at {:?} s, heading error {:.2}°; centred: reached at {:?} s, {:.2}°",
        turning.reached_s, turning.yaw_error_deg, centred.reached_s, centred.yaw_error_deg
    );
    let t = turning
        .reached_s
        .expect("the turning push reaches the goal");
    assert!(
        turning.yaw_error_deg <= 3.0,
        "{:.2}°",
        turning.yaw_error_deg
    );
    assert_eq!(turning.contact_losses, 0);
    assert!(
        centred.reached_s.is_none_or(|c| c > t),
        "centred pushes reached it first: {:?} vs {t}",
        centred.reached_s
    );
}
