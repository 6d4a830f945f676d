//! A box far off its goal's approach line must still be pushed.
//!
//! The MPC's position reference is a carrot `lookahead` ahead of the box's projection
//! on the goal's approach line. With the box about 1 m off that line and the pushed
//! face's normal about 90° away from it, the carrot lies beside and slightly behind the
//! box although the goal itself is 60° off straight ahead. The forward-motion row
//! v ≥ v_min used to be released whenever the carrot was not ahead (taken for an
//! overshoot); the QP, linearised about the box at rest, then settled on not pushing
//! at all, the push stalled, the task re-approached the same face and stalled again
//! (`basepush eval --task 47 --seed 1`: 5 cm of progress in 90 s).
//!
//! Closed loop against the dynamics `World` (corner friction, 1 ms steps), the
//! geometry of that eval task: box at the origin, the goal 3.5 m away at
//! (−1.65, 3.12, −0.82), the robot at the pre-push pose of the face the task machine
//! picks (face 1, +x: pushing along −x). The first push must bring the box at least
//! half way to the goal (before the fix it moved the box by about a millimetre and
//! stalled); what the approach does afterwards is not this test's business.

use basepush_daemon::controller::{Controller, ControllerConfig, CycleOutput};
use basepush_daemon::task::Face;
use basepush_dynamics::world::World;
use basepush_ipc_types::{Pose2, PushGoal, TaskState};

mod support;
use support::world_input::cycle_input;

#[test]
fn a_box_far_off_the_approach_line_is_pushed_towards_the_goal() {
    let wc = support::world_input::corner_world_config();
    let cfg = ControllerConfig::default();
    let clearance = cfg.task.approach.clearance;
    let x_pre = cfg.body.depth / 2.0 + cfg.robot.radius + clearance;
    let mut world = World::new(wc, [x_pre, 0.0, std::f64::consts::PI], [0.0; 3]).expect("world");
    let mut ctrl = Controller::new(cfg).expect("controller");
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(-1.648, 3.125, -0.817),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let dist = |s: &basepush_dynamics::world::WorldState| {
        (goal.pose.x - s.object[0]).hypot(goal.pose.y - s.object[1])
    };
    let d0 = dist(&world.state());
    let mut out = CycleOutput::default();
    // distance to the goal when the first push starts and when it ends (the task
    // leaves push: done, stalled, no progress or contact lost)
    let mut first_push: Option<(f64, Option<f64>)> = None;
    // 60 s bound; the first push ends well before (about 17 s)
    for cycle in 0..600u64 {
        let s = world.state();
        let input = cycle_input(&s, cycle * 100_000_000, cycle, goal, 0.0);
        ctrl.cycle(&input, &mut out);
        let pushing = out.task.0 == TaskState::Push;
        match &mut first_push {
            None if pushing => {
                // the geometry this test is about: face 1 pushed, carrot off the side
                assert_eq!(ctrl.task().face(), Face(1), "another face was chosen");
                first_push = Some((dist(&s), None));
            }
            Some((_, end @ None)) if !pushing => *end = Some(dist(&s)),
            _ => {}
        }
        if matches!(first_push, Some((_, Some(_)))) {
            break;
        }
        world.set_body_command(out.v, out.omega);
        for _ in 0..100 {
            world.step();
        }
    }
    let s = world.state();
    let Some((start, end)) = first_push else {
        panic!("never pushed");
    };
    let end = end.unwrap_or(dist(&s));
    println!(
        "first push: {start:.3} m -> {end:.3} m from the goal (box {:?}, task {:?})",
        s.object, out.task.0
    );
    assert_eq!(ctrl.task().contact_losses(), 0, "contact lost");
    // before the fix the first push moved the box by millimetres and stalled
    assert!(
        end < 0.5 * start,
        "the first push brought the box only from {start:.3} m to {end:.3} m of the goal \
         (started {d0:.3} m from it)"
    );
}
