//! Transitions of the task state machine on hand-made inputs.

use super::*;
use basepush_dynamics::geometry::from_frame;
use basepush_ipc_types::{ObjectState, Pose2, PushGoal, RobotState, Twist2};

const R: f64 = 0.27;

fn machine() -> TaskMachine {
    TaskMachine::new(TaskConfig::default(), 0.565, 0.755, R).unwrap()
}

fn robot(x: f64, y: f64, th: f64) -> RobotState {
    RobotState {
        pose: Pose2::new(x, y, th),
        ..Default::default()
    }
}

fn object(x: f64, y: f64, th: f64, vx: f64) -> ObjectState {
    ObjectState {
        pose: Pose2::new(x, y, th),
        twist: Twist2 {
            vx,
            vy: 0.0,
            omega: 0.0,
        },
        valid: 1,
        ..Default::default()
    }
}

fn goal(x: f64, y: f64, th: f64) -> PushGoal {
    PushGoal {
        id: 7,
        pose: Pose2::new(x, y, th),
        pos_tolerance: 0.03,
        yaw_tolerance: 0.05,
        ..Default::default()
    }
}

fn input(r: RobotState, o: ObjectState, g: Option<PushGoal>) -> CycleInput {
    CycleInput {
        robot: Some(r),
        object: Some(o),
        goal: g,
        ..Default::default()
    }
}

/// The pre-push pose of the paper face for a box at the origin.
fn pre_push() -> RobotState {
    let x = -0.2825 - R - ApproachConfig::default().clearance;
    robot(x, 0.0, 0.0)
}

/// Engages from the pre-push pose and touches the box at rest at the origin, centred:
/// the machine pushes. Returns the touching input and the action it answered.
fn start_push(m: &mut TaskMachine, g: Option<PushGoal>) -> (CycleInput, Action) {
    let o = object(0.0, 0.0, 0.0, 0.0);
    m.update(&input(pre_push(), o, g));
    assert_eq!(m.state(), TaskState::Engage);
    let touching = input(robot(-0.5525, 0.0, 0.0), o, g);
    let action = m.update(&touching);
    assert_eq!(m.state(), TaskState::Push);
    (touching, action)
}

#[test]
fn without_a_goal_the_machine_idles_and_a_goal_starts_the_approach() {
    let mut m = machine();
    let a = m.update(&input(
        robot(-2.0, 0.0, 0.0),
        object(0.0, 0.0, 0.0, 0.0),
        None,
    ));
    assert_eq!(m.state(), TaskState::Idle);
    assert_eq!(a, Action::Drive { v: 0.0, omega: 0.0 });
    let a = m.update(&input(
        robot(-2.0, 0.0, 0.0),
        object(0.0, 0.0, 0.0, 0.0),
        Some(goal(2.0, 0.0, 0.0)),
    ));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.face(), Face(3));
    match a {
        Action::Drive { v, .. } => assert!(v > 0.0, "drives towards the pre-push pose"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn approach_engage_push_done() {
    let mut m = machine();
    let g = Some(goal(2.0, 0.0, 0.0));
    let o = object(0.0, 0.0, 0.0, 0.0);
    m.update(&input(pre_push(), o, g));
    assert_eq!(
        m.state(),
        TaskState::Engage,
        "at the pre-push pose: engage at once"
    );
    // still clear of the box: on towards it, at the engage speed of the clearance
    let a = m.update(&input(pre_push(), o, g));
    assert_eq!(m.state(), TaskState::Engage);
    let cfg = ApproachConfig::default();
    assert!((m.gap() - cfg.clearance).abs() < 1e-9, "gap {}", m.gap());
    assert!(approach::engage_speed(&cfg, m.gap()) > cfg.v_engage);
    assert_eq!(
        a,
        Action::Drive {
            v: approach::engage_speed(&cfg, m.gap()),
            omega: 0.0
        }
    );
    // touching: push
    let touching = robot(-0.2825 - R + 0.001, 0.0, 0.0);
    let a = m.update(&input(touching, o, g));
    assert_eq!(m.state(), TaskState::Push);
    assert_eq!(
        a,
        Action::Push {
            face: Face(3),
            contact: 0.0
        }
    );
    assert_eq!(m.contact(), ContactState::Closed);
    // the box arrives: done, zero velocity
    let a = m.update(&input(
        robot(1.45, 0.0, 0.0),
        object(2.01, 0.0, 0.01, 0.0),
        g,
    ));
    assert_eq!(m.state(), TaskState::Done);
    assert_eq!(a, Action::Drive { v: 0.0, omega: 0.0 });
    assert_eq!(m.contact_losses(), 0);
    assert_eq!(m.approach_touches(), 0);
}

#[test]
fn a_moving_box_counts_as_contact_in_engage_only_when_the_robot_is_near() {
    let mut m = machine();
    let g = Some(goal(2.0, 0.0, 0.0));
    m.update(&input(pre_push(), object(0.0, 0.0, 0.0, 0.0), g));
    assert_eq!(m.state(), TaskState::Engage);
    // at the pre-push pose (gap = clearance) a moving box is noise or drift, not contact
    m.update(&input(pre_push(), object(0.0, 0.0, 0.0, 0.1), g));
    assert_eq!(m.state(), TaskState::Engage);
    // 3 cm away (within lost_gap, beyond contact_gap): the robot is what moves it
    let near = robot(-0.2825 - R - 0.03, 0.0, 0.0);
    m.update(&input(near, object(0.0, 0.0, 0.0, 0.1), g));
    assert_eq!(m.state(), TaskState::Push);
}

#[test]
fn contact_lost_while_pushing_goes_back_to_approach_and_is_counted() {
    let mut m = machine();
    let g = Some(goal(2.0, 0.0, 0.0));
    let o = object(0.0, 0.0, 0.0, 0.0);
    start_push(&mut m, g);
    let away = robot(-0.8, 0.0, 0.0);
    for _ in 0..TaskConfig::default().lost_cycles - 1 {
        m.update(&input(away, o, g));
        assert_eq!(m.state(), TaskState::Push, "a short gap is tolerated");
    }
    m.update(&input(away, o, g));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.contact_losses(), 1);
}

#[test]
fn a_push_whose_box_has_passed_the_goal_goes_back_to_approach_at_once() {
    let mut m = machine();
    // the goal 0.4 m beside the box's line, 1 m ahead: a centred push of face 3
    let g = Some(goal(1.0, 0.4, 0.0));
    start_push(&mut m, g);
    assert_eq!(m.face(), Face(3));
    // pushed on along its line to beside the goal: still ahead by 1 cm, pushing on
    let beside = object(0.99, 0.0, 0.0, 0.2);
    m.update(&input(robot(0.99 - 0.5525, 0.0, 0.0), beside, g));
    assert_eq!(m.state(), TaskState::Push);
    // 1 cm past it: re-approach in this cycle, without waiting for the stall rule
    let past = object(1.01, 0.0, 0.0, 0.2);
    m.update(&input(robot(1.01 - 0.5525, 0.0, 0.0), past, g));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.reapproaches(), 1);
}

#[test]
fn a_touch_during_approach_is_counted_once_per_touch() {
    let mut m = machine();
    let g = Some(goal(2.0, 0.0, 0.0));
    // touching the far face (+x) while approaching the −x face
    let r = robot(0.2825 + R - 0.001, 0.0, 0.0);
    m.update(&input(r, object(0.0, 0.0, 0.0, 0.0), g));
    assert_eq!(m.state(), TaskState::Approach);
    m.update(&input(r, object(0.0, 0.0, 0.0, 0.0), g));
    assert_eq!(m.approach_touches(), 1);
}

#[test]
fn unhealthy_inputs_safe_stop_and_healthy_ones_return_to_idle() {
    let g = Some(goal(2.0, 0.0, 0.0));
    let ok = input(robot(-2.0, 0.0, 0.0), object(0.0, 0.0, 0.0, 0.0), g);
    type Spoil = fn(&mut CycleInput);
    let cases: [(Spoil, SafeStopReason); 4] = [
        (|i| i.robot_stale = true, SafeStopReason::StaleRobotState),
        (|i| i.object_stale = true, SafeStopReason::StaleObjectState),
        (|i| i.hal_fault = true, SafeStopReason::HalFault),
        (|i| i.shutdown = true, SafeStopReason::Shutdown),
    ];
    for (spoil, reason) in cases {
        let mut m = machine();
        m.update(&ok);
        assert_eq!(m.state(), TaskState::Approach);
        let mut bad = ok;
        spoil(&mut bad);
        assert_eq!(m.update(&bad), Action::Stop);
        assert_eq!(m.state(), TaskState::SafeStop);
        assert_eq!(m.safe_stop_reason(), reason);
        assert_eq!(
            m.update(&ok),
            Action::Stop,
            "one stopped cycle on the way back"
        );
        assert_eq!(m.state(), TaskState::Idle);
        assert_eq!(m.safe_stop_reason(), SafeStopReason::None);
        m.update(&ok);
        assert_eq!(m.state(), TaskState::Approach, "the goal restarts");
    }
    // a lost track is a stale object
    let mut m = machine();
    m.update(&ok);
    let mut lost = ok;
    lost.object = Some(ObjectState {
        valid: 0,
        ..object(0.0, 0.0, 0.0, 0.0)
    });
    m.update(&lost);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::StaleObjectState);
}

#[test]
fn a_rejected_sample_does_not_interrupt_a_push() {
    // issue 17: one rejected sample (a NaN, or an honest `valid = 0` from a tracker
    // that lost the box for a frame) used to safe-stop with BadInput and send the
    // task back to approach. The runtime now keeps the last valid sample, so the
    // machine sees the same states with `rejected_input` set, and keeps pushing.
    let mut m = machine();
    let (touching, action) = start_push(&mut m, Some(goal(2.0, 0.0, 0.0)));
    assert_eq!(
        action,
        Action::Push {
            face: m.face(),
            contact: 0.0
        }
    );
    for _ in 0..5 {
        let rejected = CycleInput {
            rejected_input: true,
            ..touching
        };
        m.report_mpc(true, 0.1);
        assert_eq!(
            m.update(&rejected),
            Action::Push {
                face: m.face(),
                contact: 0.0
            }
        );
        assert_eq!(m.state(), TaskState::Push);
        assert_eq!(m.safe_stop_reason(), SafeStopReason::None);
    }
    assert_eq!(m.contact_losses(), 0);
}

#[test]
fn simultaneous_hazards_stop_for_the_most_urgent_reason() {
    let g = Some(goal(2.0, 0.0, 0.0));
    let ok = input(robot(-2.0, 0.0, 0.0), object(0.0, 0.0, 0.0, 0.0), g);
    let mut m = machine();
    m.update(&ok);
    let all = CycleInput {
        robot_stale: true,
        object_stale: true,
        hal_fault: true,
        ..ok
    };
    m.update(&all);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::HalFault);
    m.update(&CycleInput {
        shutdown: true,
        ..all
    });
    assert_eq!(m.safe_stop_reason(), SafeStopReason::Shutdown);
    m.update(&CycleInput {
        hal_fault: false,
        ..all
    });
    assert_eq!(m.safe_stop_reason(), SafeStopReason::StaleRobotState);
}

#[test]
fn repeated_solver_failures_while_pushing_safe_stop() {
    let mut m = machine();
    let (touching, _) = start_push(&mut m, Some(goal(2.0, 0.0, 0.0)));
    for _ in 0..TaskConfig::default().solver_failures {
        m.report_mpc(false, 0.1);
        m.update(&touching);
    }
    assert_eq!(m.state(), TaskState::SafeStop);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::SolverFailure);
}

#[test]
fn a_push_without_progress_re_approaches() {
    // the box stays put here, which the rest rule would catch first
    let cfg = TaskConfig {
        rest_cycles: 0,
        ..TaskConfig::default()
    };
    let mut m = TaskMachine::new(cfg, 0.565, 0.755, R).unwrap();
    let (touching, _) = start_push(&mut m, Some(goal(2.0, 0.0, 0.0)));
    for _ in 0..TaskConfig::default().progress_cycles {
        m.report_mpc(true, 0.1);
        m.update(&touching);
        assert_eq!(m.state(), TaskState::Push);
    }
    m.report_mpc(true, 0.1);
    m.update(&touching);
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.contact_losses(), 0, "not a contact loss");
}

/// A push from the pre-push pose with the box at the origin; then `cycles` cycles with
/// the box at `x(k)` (and the robot touching it); returns the state after each.
fn push_box_along(m: &mut TaskMachine, cycles: u32, x: impl Fn(u32) -> f64) -> Vec<TaskState> {
    let g = Some(goal(2.0, 0.0, 0.0));
    start_push(m, g);
    (0..cycles)
        .map(|k| {
            let xo = x(k);
            m.report_mpc(true, 0.1);
            m.update(&input(
                robot(xo - 0.5525, 0.0, 0.0),
                object(xo, 0.0, 0.0, 0.0),
                g,
            ));
            m.state()
        })
        .collect()
}

#[test]
fn a_push_whose_box_stays_put_re_approaches_after_rest_cycles() {
    let rest = TaskConfig::default().rest_cycles as usize;
    // within rest_distance of where it stopped (sensor noise of a few mm)
    let mut m = machine();
    let states = push_box_along(&mut m, rest as u32 + 1, |k| 0.004 * (k % 2) as f64);
    assert!(states[..rest - 1].iter().all(|&s| s == TaskState::Push));
    assert_eq!(states[rest], TaskState::Approach);
    assert_eq!(m.reapproaches(), 1);
    // a box that keeps creeping forward (1.5 cm per rest period) is not at rest
    let mut m = machine();
    let creep = 0.015 / rest as f64;
    let states = push_box_along(&mut m, 3 * rest as u32, |k| creep * k as f64);
    assert!(states.iter().all(|&s| s == TaskState::Push), "{states:?}");
    // rest_cycles 0 turns the rule off
    let mut m = TaskMachine::new(
        TaskConfig {
            rest_cycles: 0,
            ..TaskConfig::default()
        },
        0.565,
        0.755,
        R,
    )
    .unwrap();
    let states = push_box_along(&mut m, 2 * rest as u32, |_| 0.0);
    assert!(states.iter().all(|&s| s == TaskState::Push));
}

/// One contact loss from the pre-push pose: engage, push, the gap opens for
/// `lost_cycles`; returns the state after it.
fn push_and_lose_contact(m: &mut TaskMachine, g: Option<PushGoal>) -> TaskState {
    let o = object(0.0, 0.0, 0.0, 0.0);
    start_push(m, g);
    for _ in 0..TaskConfig::default().lost_cycles {
        m.update(&input(robot(-0.8, 0.0, 0.0), o, g));
    }
    m.state()
}

#[test]
fn a_push_that_cannot_finish_gives_up_after_the_configured_re_approaches() {
    let cfg = TaskConfig {
        max_reapproaches: 2,
        ..TaskConfig::default()
    };
    let mut m = TaskMachine::new(cfg, 0.565, 0.755, R).unwrap();
    let g = Some(goal(2.0, 0.0, 0.0));
    for k in 1..=2 {
        assert_eq!(push_and_lose_contact(&mut m, g), TaskState::Approach);
        assert_eq!(m.reapproaches(), k);
    }
    assert_eq!(push_and_lose_contact(&mut m, g), TaskState::Failed);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::GaveUp);
    let o = object(0.0, 0.0, 0.0, 0.0);
    // it stays given up, through a safe stop too
    assert_eq!(m.update(&input(pre_push(), o, g)), Action::Stop);
    assert_eq!(m.state(), TaskState::Failed);
    let mut stale = input(pre_push(), o, g);
    stale.object_stale = true;
    m.update(&stale);
    assert_eq!(m.state(), TaskState::SafeStop);
    m.update(&input(pre_push(), o, g));
    m.update(&input(pre_push(), o, g));
    assert_eq!(m.state(), TaskState::Failed);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::GaveUp);
    // a new goal starts afresh
    let mut g2 = goal(2.0, 0.0, 0.0);
    g2.id += 1;
    m.update(&input(pre_push(), o, Some(g2)));
    assert_eq!(m.state(), TaskState::Engage);
    assert_eq!(m.reapproaches(), 0);
    assert_eq!(m.safe_stop_reason(), SafeStopReason::None);
}

#[test]
fn done_restarts_the_push_when_the_box_is_knocked_out_of_tolerance() {
    let mut m = machine();
    let g = Some(goal(2.0, 0.0, 0.0));
    let at_goal =
        |dx: f64, dth: f64| input(robot(1.4, 0.0, 0.0), object(2.0 + dx, 0.0, dth, 0.0), g);
    m.update(&at_goal(0.01, 0.0));
    assert_eq!(m.state(), TaskState::Done);
    // out of the tolerance (0.03 m) but within 1.5 times it: still done (noise)
    assert_eq!(
        m.update(&at_goal(-0.04, 0.0)),
        Action::Drive { v: 0.0, omega: 0.0 }
    );
    assert_eq!(m.state(), TaskState::Done);
    // knocked 10 cm away: push again
    m.update(&at_goal(-0.1, 0.0));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.face(), Face(3));
    assert_eq!(m.reapproaches(), 1);
    // turned by 10° (tolerance 0.05 rad): the same
    let mut m = machine();
    m.update(&at_goal(0.0, 0.0));
    assert_eq!(m.state(), TaskState::Done);
    m.update(&at_goal(0.0, 10f64.to_radians()));
    assert_ne!(m.state(), TaskState::Done);
}

#[test]
fn near_the_goal_with_the_heading_off_the_push_touches_off_centre_on_the_turning_side() {
    // the box 5 cm short of the goal, 8° clockwise of its heading (the goal's 0.05 rad
    // tolerance): a push at y_c turns the box by −y_c F, so a counter-clockwise turn
    // wants the contact on the face's −y side
    let turn = 8f64.to_radians();
    let g = Some(goal(0.05, 0.0, 0.0));
    let o = object(0.0, 0.0, -turn, 0.0);
    let mut m = machine();
    let far = robot(-2.0, 0.0, 0.0);
    m.update(&input(far, o, g));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.face(), Face(3));
    let want = -(2.0 * turn).min(0.755 / 2.0 - 0.08);
    assert!(
        (m.contact_offset() - want).abs() < 1e-12,
        "{}",
        m.contact_offset()
    );
    // the pre-push pose lies off the centre by that offset, in the box frame
    let b = m.box_view([o.pose.x, o.pose.y, o.pose.theta], m.face());
    let pp = approach::pre_push_pose(&ApproachConfig::default(), &b, R);
    let local = to_frame(b.pose, [pp[0], pp[1]]);
    assert!((local[1] - want).abs() < 1e-12, "{local:?}");
    // touching there: the MPC's contact reference follows the heading error, and it
    // moves back to the centre as the heading comes right
    m.update(&input(robot(pp[0], pp[1], pp[2]), o, g));
    assert_eq!(m.state(), TaskState::Engage);
    let touch = from_frame(b.pose, [-0.2825 - R + 0.001, want]);
    let r = robot(touch[0], touch[1], -turn);
    m.update(&input(r, o, g));
    assert_eq!(m.state(), TaskState::Push);
    let Action::Push { contact, .. } = m.update(&input(r, o, g)) else {
        panic!("pushes")
    };
    assert!((contact - want).abs() < 1e-12);
    let half = object(0.0, 0.0, -turn / 2.0, 0.0);
    let Action::Push { contact, .. } = m.update(&input(r, half, g)) else {
        panic!("pushes")
    };
    assert!((contact - want / 2.0).abs() < 1e-9, "{contact}");
    // a turning push may hold the box in place while the contact slides along the
    // face: the rest rule leaves it alone
    for _ in 0..TaskConfig::default().rest_cycles + 5 {
        m.report_mpc(true, 0.1);
        m.update(&input(r, half, g));
        assert_eq!(m.state(), TaskState::Push);
    }
}

#[test]
fn far_from_the_goal_or_with_the_heading_right_the_push_touches_the_centre() {
    let mut m = machine();
    m.update(&input(
        robot(-2.0, 0.0, 0.0),
        object(0.0, 0.0, -0.3, 0.0),
        Some(goal(1.0, 0.0, 0.0)),
    ));
    assert_eq!(m.state(), TaskState::Approach);
    assert_eq!(m.contact_offset(), 0.0, "1 m away");
    let mut m = machine();
    m.update(&input(
        robot(-2.0, 0.0, 0.0),
        object(0.0, 0.0, -0.02, 0.0),
        Some(goal(0.05, 0.0, 0.0)),
    ));
    assert_eq!(m.contact_offset(), 0.0, "within the heading tolerance");
}
