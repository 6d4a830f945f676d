//! Headings arrive unwrapped: a base that has turned twice reports θ + 4π. The
//! controller must push exactly as it does with the wrapped heading (φ = θ_r − θ_o is
//! an angle between two directions, not a count of turns). A regression of this
//! spun the robot on the spot at the start of every push after a full turn.
//!
//! Closed loop against the dynamics `World` (corner friction, 1 ms steps): the same
//! straight push twice, once with the robot's heading reported as it is and once
//! with 4π added; both must reach the goal without losing contact.

use basepush_daemon::controller::{Controller, ControllerConfig, CycleOutput};
use basepush_dynamics::world::World;
use basepush_ipc_types::{Pose2, PushGoal, TaskState};

mod support;
use support::world_input::cycle_input;

struct Run {
    box_pose: [f64; 3],
    contact_losses: u64,
    max_push_omega: f64,
    reached: bool,
}

fn push(heading_offset: f64) -> Run {
    let wc = support::world_input::corner_world_config();
    let robot0 = [-0.9, 0.0, 0.0];
    let mut world = World::new(wc, robot0, [0.0; 3]).expect("world");
    let mut ctrl = Controller::new(ControllerConfig::default()).expect("controller");
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(1.2, 0.0, 0.0),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let mut out = CycleOutput::default();
    let mut run = Run {
        box_pose: [0.0; 3],
        contact_losses: 0,
        max_push_omega: 0.0,
        reached: false,
    };
    for cycle in 0..600u64 {
        let s = world.state();
        let now_ns = cycle * 100_000_000;
        let input = cycle_input(&s, now_ns, cycle, goal, heading_offset);
        ctrl.cycle(&input, &mut out);
        if out.task.0 == TaskState::Push {
            run.max_push_omega = run.max_push_omega.max(out.omega.abs());
        }
        if out.task.0 == TaskState::Done {
            run.reached = true;
            break;
        }
        world.set_body_command(out.v, out.omega);
        for _ in 0..100 {
            world.step();
        }
    }
    let s = world.state();
    run.box_pose = s.object;
    run.contact_losses = ctrl.task().contact_losses();
    run
}

#[test]
fn whole_turns_in_the_robot_heading_do_not_change_the_push() {
    let plain = push(0.0);
    let turned = push(4.0 * std::f64::consts::PI);
    for (name, r) in [("wrapped", &plain), ("θ + 4π", &turned)] {
        assert!(
            r.reached,
            "{name}: goal not reached, box at {:?}",
            r.box_pose
        );
        assert_eq!(r.contact_losses, 0, "{name}: contact lost");
        // a straight push needs little yaw rate; spinning to undo 4π needs ω_max
        assert!(
            r.max_push_omega < 0.3,
            "{name}: pushed with |ω| up to {} rad/s",
            r.max_push_omega
        );
    }
    let dx = plain.box_pose[0] - turned.box_pose[0];
    let dy = plain.box_pose[1] - turned.box_pose[1];
    assert!(
        dx.hypot(dy) < 0.02,
        "{:?} vs {:?}",
        plain.box_pose,
        turned.box_pose
    );
}
