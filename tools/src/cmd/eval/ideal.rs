//! A kinematic ideal of a task's time: what a perfect forward-driving base would take,
//! for putting `time_ratio`'s straight-line bound into proportion.
//!
//! # Why
//!
//! `time_ratio`'s lower bound ([`super::phases`]) prices the approach as a straight
//! line at `v_cruise`. A differential-drive base that starts facing anywhere cannot
//! drive it: it must turn towards the pre-push pose, and arrive along the push's
//! heading. The ideal below prices those turns at the approach's own caps and nothing
//! else, so the ratio of the two says how much of `time_ratio` no controller of this
//! base can remove, and time to goal / ideal how far a run is from a perfect one.
//!
//! # Definition
//!
//! ```text
//! T_ideal = T_path + v_cruise / (2 a_max) + (clearance + |p_o,0 − p_g|) / v_push_max
//! ```
//!
//! T_path is the fastest path from the robot's start pose to the pre-push pose of the
//! first chosen face (heading along the push) whose disk stays off the box (sampled
//! every [`SAMPLE_STEP`]) among these candidates, each segment driven at its cap:
//!
//! * the six Dubins words (LSL, LSR, RSL, RSR, RLR, LRL) of each turn radius ρ in
//!   [`RADII`], `v_cruise` on a straight, min(`v_cruise`, `omega_cruise` ρ) on an arc;
//! * turn in place, straight, turn in place (at `omega_cruise` and `v_cruise`): the
//!   limit ρ → 0, which the Dubins words, forward-only, overprice;
//! * the same through one or two waypoints on two circles around the box
//!   ([`WAYPOINTS`] each, 0.05 m and 0.3 m beyond its circumcircle plus the robot):
//!   the way around a box that stands between the robot and the face.
//!
//! The second term is the start from rest at the base's a_max; the third closes the
//! clearance and pushes the box straight to the goal at `v_push_max` from the first
//! instant.
//!
//! It is optimistic on purpose: no angular acceleration, no braking at the pre-push
//! pose or at the goal, no engage creep, the box's heading change free, the speed
//! caps' corners taken instantly. It is not a proven lower bound (the candidates are
//! not every path a unicycle can drive), but no run of the real loop reaches it.

use basepush_daemon::task::approach::{BoxView, pre_push_pose, rect_distance};
use basepush_dynamics::geometry::to_frame;
use basepush_dynamics::wrap_angle;
use dubins_paths::PathType;
use dubins_paths::f64::{DubinsPath, PosRot};

use super::episode::{EpisodeSpec, Task};
use super::phases::first_push;

/// Turn radii of the Dubins candidates, m: from tight turns (slow: ω-capped) to gentle
/// arcs beyond v_cruise / omega_cruise (0.6 m by default).
pub const RADII: [f64; 12] = [0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5];

/// Spacing of the points at which a path is checked against the box, m.
pub const SAMPLE_STEP: f64 = 0.02;

/// The task's kinematic ideal (module docs), s; `None` when no candidate path keeps
/// the robot off the box.
pub fn ideal_s(spec: &EpisodeSpec, task: &Task) -> Option<f64> {
    let c = &spec.controller;
    let a = &c.task.approach;
    let radius = spec.scenario.robot.radius;
    let view = first_push(task);
    let pre = pre_push_pose(a, &view, radius);
    // the box as it is, for the clearance check: any face's labelling will do
    let body = BoxView {
        pose: task.box_pose,
        depth: task.body.depth,
        width: task.body.width,
        offset: 0.0,
    };
    let around = (body.depth / 2.0).hypot(body.width / 2.0) + radius;
    let mut waypoints = [[0.0; 2]; 2 * WAYPOINTS];
    for (i, w) in waypoints.iter_mut().enumerate() {
        let r = around + if i < WAYPOINTS { 0.05 } else { 0.3 };
        let angle = std::f64::consts::TAU * (i % WAYPOINTS) as f64 / WAYPOINTS as f64;
        *w = [
            task.box_pose[0] + r * angle.cos(),
            task.box_pose[1] + r * angle.sin(),
        ];
    }
    let caps = Caps {
        v: a.v_cruise,
        omega: a.omega_cruise,
    };
    let path = fastest_path(task.robot, pre, caps, &waypoints, |p| {
        rect_distance(&body, to_frame(body.pose, p)) >= radius
    })?;
    let push = (task.goal[0] - task.box_pose[0]).hypot(task.goal[1] - task.box_pose[1]);
    Some(
        path + caps.v / (2.0 * spec.scenario.robot.a_max) + (a.clearance + push) / c.mpc.v_push_max,
    )
}

/// Waypoints per circle around the box for the candidates that go round it.
pub const WAYPOINTS: usize = 24;

/// The speed caps a candidate path is priced at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
}

/// The time of the fastest candidate path (module docs) from `from` to `to` (poses
/// x, y, θ) at `caps` whose every sampled point passes `clear`: the Dubins words of
/// [`RADII`], and straight legs turning in place at the corners: direct, and through
/// one or two of `waypoints`; `None` when none is clear.
pub fn fastest_path(
    from: [f64; 3],
    to: [f64; 3],
    caps: Caps,
    waypoints: &[[f64; 2]],
    clear: impl Fn([f64; 2]) -> bool,
) -> Option<f64> {
    let mut best = spun(from, &[], to, caps, &clear);
    for (i, w) in waypoints.iter().enumerate() {
        best = fastest(best, spun(from, &[*w], to, caps, &clear));
        for u in &waypoints[i + 1..] {
            best = fastest(best, spun(from, &[*w, *u], to, caps, &clear));
            best = fastest(best, spun(from, &[*u, *w], to, caps, &clear));
        }
    }
    let (q0, q1) = (
        PosRot::from_floats(from[0], from[1], from[2]),
        PosRot::from_floats(to[0], to[1], to[2]),
    );
    for rho in RADII {
        let arc_speed = caps.v.min(caps.omega * rho);
        for word in PathType::ALL {
            let Ok(path) = DubinsPath::new(q0, q1, rho, word) else {
                continue;
            };
            let straight = match word {
                PathType::RLR | PathType::LRL => 0.0,
                _ => path.segment_length(1),
            };
            let time = (path.length() - straight) / arc_speed + straight / caps.v;
            if best.is_some_and(|b| b <= time) {
                continue;
            }
            let steps = (path.length() / SAMPLE_STEP).ceil().max(1.0) as usize;
            let free = (0..=steps).all(|i| {
                let q = path.sample(path.length() * i as f64 / steps as f64);
                clear([q.x(), q.y()])
            });
            if free {
                best = Some(time);
            }
        }
    }
    best
}

/// The smaller of two candidate times.
fn fastest(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// The time of straight legs from `from` through `via` to `to`, turning in place at
/// every corner (and at both ends onto the pose's heading); `None` when a leg is not
/// clear.
fn spun(
    from: [f64; 3],
    via: &[[f64; 2]],
    to: [f64; 3],
    caps: Caps,
    clear: &impl Fn([f64; 2]) -> bool,
) -> Option<f64> {
    let mut time = 0.0;
    let (mut at, mut heading) = ([from[0], from[1]], from[2]);
    for next in via.iter().chain(std::iter::once(&[to[0], to[1]])) {
        let (dx, dy) = (next[0] - at[0], next[1] - at[1]);
        let len = dx.hypot(dy);
        if len > 1e-9 {
            let bearing = dy.atan2(dx);
            time += wrap_angle(bearing - heading).abs() / caps.omega + len / caps.v;
            heading = bearing;
            let steps = (len / SAMPLE_STEP).ceil().max(1.0) as usize;
            let free = (0..=steps).all(|i| {
                let f = i as f64 / steps as f64;
                clear([at[0] + f * dx, at[1] + f * dy])
            });
            if !free {
                return None;
            }
        }
        at = *next;
    }
    Some(time + wrap_angle(to[2] - heading).abs() / caps.omega)
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::super::episode::{draw_task, task_seed};
    use super::super::phases::bound_parts;
    use super::*;

    fn spec() -> EpisodeSpec {
        super::super::episode::test_spec()
    }

    /// The pre-push pose's x of the paper face of a box at the origin.
    fn pre_x(spec: &EpisodeSpec) -> f64 {
        -spec.scenario.body.depth / 2.0
            - spec.scenario.robot.radius
            - spec.controller.task.approach.clearance
    }

    #[test]
    fn a_robot_behind_the_face_drives_straight_in() {
        let spec = spec();
        let c = &spec.controller;
        let a = &c.task.approach;
        let task = Task {
            seed: 0,
            body: spec.scenario.body,
            robot: [pre_x(&spec) - 1.0, 0.0, 0.0],
            box_pose: [0.0, 0.0, 0.0],
            goal: [2.0, 0.0, 0.0],
        };
        let want = 1.0 / a.v_cruise
            + a.v_cruise / (2.0 * spec.scenario.robot.a_max)
            + (a.clearance + 2.0) / c.mpc.v_push_max;
        let got = ideal_s(&spec, &task).unwrap();
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn a_turn_on_the_spot_costs_the_angle_over_the_yaw_rate() {
        // already at the pose, facing the other way: half a turn
        let caps = Caps { v: 0.6, omega: 1.0 };
        let got = fastest_path([0.0, 0.0, PI], [0.0, 0.0, 0.0], caps, &[], |_| true).unwrap();
        assert!((got - PI).abs() < 1e-12, "{got}");
        // a quarter turn and 1 m ahead: turn, drive (no Dubins path is faster)
        let got = fastest_path([0.0, 0.0, 0.0], [0.0, 1.0, PI / 2.0], caps, &[], |_| true).unwrap();
        assert!(got <= PI / 2.0 + 1.0 / 0.6 + 1e-12, "{got}");
    }

    #[test]
    fn a_path_through_the_box_is_never_taken() {
        // the robot on the far side of the box, facing the pushed face's pose
        // through it: the straight line crosses the box
        let spec = spec();
        let a = &spec.controller.task.approach;
        let x0 = -pre_x(&spec);
        let task = Task {
            seed: 0,
            body: spec.scenario.body,
            robot: [x0, 0.0, PI],
            box_pose: [0.0, 0.0, 0.0],
            goal: [2.0, 0.0, 0.0],
        };
        let through = 2.0 * x0 / a.v_cruise;
        let view = first_push(&task);
        let pre = pre_push_pose(a, &view, spec.scenario.robot.radius);
        let caps = Caps {
            v: a.v_cruise,
            omega: a.omega_cruise,
        };
        let open = fastest_path(task.robot, pre, caps, &[], |_| true).unwrap();
        assert!(open <= through + PI / a.omega_cruise + 1e-9, "{open}");
        let fixed = a.v_cruise / (2.0 * spec.scenario.robot.a_max)
            + (a.clearance + 2.0) / spec.controller.mpc.v_push_max;
        let around = ideal_s(&spec, &task).unwrap() - fixed;
        assert!(
            around > open + 0.5,
            "around the box {around} s, through it {open} s"
        );
    }

    #[test]
    fn the_ideal_is_never_below_the_straight_bound() {
        let spec = spec();
        let a = &spec.controller.task.approach;
        let floor = a.v_cruise / (2.0 * spec.scenario.robot.a_max)
            + a.clearance / spec.controller.mpc.v_push_max;
        for i in 0..100 {
            let task = draw_task(&spec, task_seed(7, i));
            let (approach, push) = bound_parts(&spec, &task);
            if let Some(ideal) = ideal_s(&spec, &task) {
                assert!(
                    ideal >= approach + push + floor - 1e-9,
                    "task {i}: {ideal} vs {approach} + {push}"
                );
            }
        }
    }
}
