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
//! T_ideal = T_path + (clearance + |p_o,0 − p_g|) / v_push_max
//! ```
//!
//! T_path is the fastest way from the robot's start pose, at rest, to the pre-push
//! pose of the first chosen face (heading along the push) whose disk stays off the box
//! (sampled every [`SAMPLE_STEP`]) among these candidates:
//!
//! * the six Dubins words (LSL, LSR, RSL, RSR, RLR, LRL) of each turn radius ρ in
//!   [`RADII`], at `v_cruise` on a straight and min(`v_cruise`, `omega_cruise` ρ) on an
//!   arc, plus `v_cruise / (2 a_max)` for the start from rest;
//! * turn in place, straight, turn in place: the limit ρ → 0, which the Dubins words,
//!   forward-only, overprice. A turn in place begins and ends at rest, so each turn is
//!   priced from rest to rest (`omega_cruise`, the base's `alpha_max`) and each straight
//!   too (`v_cruise`, `a_max`), but the last when no turn follows it;
//! * the way round a box that stands between the robot and the face, through
//!   waypoints on two circles around it ([`WAYPOINTS`] each, 0.05 m and 0.3 m beyond
//!   its circumcircle plus the robot): two Dubins paths through one waypoint, heading
//!   along its circle either way, and straight legs with turns in place through one or
//!   two waypoints.
//!
//! The second term closes the clearance and pushes the box straight to the goal at
//! `v_push_max` from the first instant.
//!
//! It is optimistic on purpose: the Dubins paths change curvature and speed between
//! segments instantly and do not brake at the pre-push pose; no engage creep, no
//! braking at the goal, the box's heading change free. It is not a proven lower bound
//! (the candidates are not every path a unicycle can drive), but no run of the real
//! loop reaches it.

use basepush_daemon::task::Face;
use basepush_daemon::task::approach::{pre_push_pose, rect_distance};
use basepush_dynamics::geometry::to_frame;
use basepush_dynamics::wrap_angle;
use std::f64::consts::FRAC_PI_2;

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
    let body = Face::PAPER.view(task.box_pose, task.body.depth, task.body.width, 0.0);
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
        a: spec.scenario.robot.a_max,
        alpha: spec.scenario.robot.alpha_max,
    };
    let centre = [task.box_pose[0], task.box_pose[1]];
    let path = fastest_path(task.robot, pre, caps, (centre, &waypoints), |p| {
        rect_distance(&body, to_frame(body.pose, p)) >= radius
    })?;
    let push = (task.goal[0] - task.box_pose[0]).hypot(task.goal[1] - task.box_pose[1]);
    Some(path + (a.clearance + push) / c.mpc.v_push_max)
}

/// Waypoints per circle around the box for the candidates that go round it.
pub const WAYPOINTS: usize = 24;

/// The caps a candidate path is priced at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Caps {
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// Forward acceleration, m/s².
    pub a: f64,
    /// Yaw acceleration, rad/s².
    pub alpha: f64,
}

/// The shortest time to cover `d` from rest to rest at speed ≤ `cap` and acceleration
/// ≤ `accel` (a trapezoid, or a triangle when `d` is short).
pub fn rest_to_rest(d: f64, cap: f64, accel: f64) -> f64 {
    if d >= cap * cap / accel {
        d / cap + cap / accel
    } else {
        2.0 * (d / accel).sqrt()
    }
}

/// The shortest time to cover `d` from rest at speed ≤ `cap` and acceleration ≤ `accel`.
pub fn from_rest(d: f64, cap: f64, accel: f64) -> f64 {
    if d >= cap * cap / (2.0 * accel) {
        d / cap + cap / (2.0 * accel)
    } else {
        (2.0 * d / accel).sqrt()
    }
}

/// The time of the fastest candidate path (module docs) from `from` to `to` (poses
/// x, y, θ) at `caps` whose every sampled point passes `clear`: the Dubins words of
/// [`RADII`], direct or through one of `waypoints` heading along its circle round
/// `centre`, and straight legs turning in place at the corners, direct or through one
/// or two of `waypoints`; `None` when none is clear.
pub fn fastest_path(
    from: [f64; 3],
    to: [f64; 3],
    caps: Caps,
    (centre, waypoints): ([f64; 2], &[[f64; 2]]),
    clear: impl Fn([f64; 2]) -> bool,
) -> Option<f64> {
    let mut best = spun(from, &[], to, caps, None, &clear);
    for (i, w) in waypoints.iter().enumerate() {
        best = fastest(best, spun(from, &[*w], to, caps, best, &clear));
        for u in &waypoints[i + 1..] {
            best = fastest(best, spun(from, &[*w, *u], to, caps, best, &clear));
            best = fastest(best, spun(from, &[*u, *w], to, caps, best, &clear));
        }
    }
    let start = caps.v / (2.0 * caps.a);
    best = fastest(
        best,
        dubins(from, to, caps, best.map(|b| b - start), &clear).map(|t| t + start),
    );
    // round the box on arcs: two Dubins legs through a pose on a circle, heading along it
    for w in waypoints {
        let beta = (w[1] - centre[1]).atan2(w[0] - centre[0]);
        for turn in [FRAC_PI_2, -FRAC_PI_2] {
            let via = [w[0], w[1], beta + turn];
            let Some(first) = dubins(from, via, caps, best.map(|b| b - start), &clear) else {
                continue;
            };
            let left = best.map(|b| b - start - first);
            if let Some(second) = dubins(via, to, caps, left, &clear) {
                best = fastest(best, Some(start + first + second));
            }
        }
    }
    best
}

/// The fastest clear Dubins path (module docs) from `from` to `to` over [`RADII`] and
/// the six words, without the start from rest; only paths faster than `under` (when
/// given) are checked against the box.
fn dubins(
    from: [f64; 3],
    to: [f64; 3],
    caps: Caps,
    under: Option<f64>,
    clear: &impl Fn([f64; 2]) -> bool,
) -> Option<f64> {
    let (q0, q1) = (
        PosRot::from_floats(from[0], from[1], from[2]),
        PosRot::from_floats(to[0], to[1], to[2]),
    );
    let mut best: Option<f64> = None;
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
            if best.or(under).is_some_and(|b| b <= time) {
                continue;
            }
            let free = sampled_clear(path.length(), clear, |s| {
                let q = path.sample(s);
                [q.x(), q.y()]
            });
            if free {
                best = Some(time);
            }
        }
    }
    best
}

/// Whether every point `point_at(s)`, s every [`SAMPLE_STEP`] or less from 0 to
/// `length` (both ends included), passes `clear`.
fn sampled_clear(
    length: f64,
    clear: &impl Fn([f64; 2]) -> bool,
    point_at: impl Fn(f64) -> [f64; 2],
) -> bool {
    let steps = (length / SAMPLE_STEP).ceil().max(1.0) as usize;
    (0..=steps).all(|i| clear(point_at(length * i as f64 / steps as f64)))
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
/// clear. A turn in place begins and ends at rest, so every turn is priced from rest to
/// rest at `alpha`, and every leg from rest to rest at `a`, but the last when no turn
/// follows it (it may run on into the engage). A way that takes `under` (when given)
/// or longer before its last turn is not checked further: `None`.
fn spun(
    from: [f64; 3],
    via: &[[f64; 2]],
    to: [f64; 3],
    caps: Caps,
    under: Option<f64>,
    clear: &impl Fn([f64; 2]) -> bool,
) -> Option<f64> {
    let turn = |angle: f64| rest_to_rest(wrap_angle(angle).abs(), caps.omega, caps.alpha);
    let mut time = 0.0;
    let (mut at, mut heading) = ([from[0], from[1]], from[2]);
    let legs = via.len() + 1;
    for (k, next) in via
        .iter()
        .chain(std::iter::once(&[to[0], to[1]]))
        .enumerate()
    {
        let (dx, dy) = (next[0] - at[0], next[1] - at[1]);
        let len = dx.hypot(dy);
        if len > 1e-9 {
            let bearing = dy.atan2(dx);
            let stops = k + 1 < legs || wrap_angle(to[2] - bearing).abs() > 1e-9;
            time += turn(bearing - heading)
                + if stops {
                    rest_to_rest(len, caps.v, caps.a)
                } else {
                    from_rest(len, caps.v, caps.a)
                };
            heading = bearing;
            if under.is_some_and(|b| b <= time)
                || !sampled_clear(len, clear, |s| [at[0] + s / len * dx, at[1] + s / len * dy])
            {
                return None;
            }
        }
        at = *next;
    }
    Some(time + turn(to[2] - heading))
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::super::episode::{draw_task, task_seed, test_spec};
    use super::super::phases::bound_parts;
    use super::*;

    /// The pre-push pose's x of the paper face of a box at the origin.
    fn pre_x(spec: &EpisodeSpec) -> f64 {
        -spec.scenario.body.depth / 2.0
            - spec.scenario.robot.radius
            - spec.controller.task.approach.clearance
    }

    #[test]
    fn a_robot_behind_the_face_drives_straight_in() {
        let spec = test_spec();
        let c = &spec.controller;
        let a = &c.task.approach;
        let task = Task {
            seed: 0,
            body: spec.scenario.body,
            robot: [pre_x(&spec) - 1.0, 0.0, 0.0],
            box_pose: [0.0, 0.0, 0.0],
            goal: [2.0, 0.0, 0.0],
        };
        // straight in from rest, on into the engage
        let want = from_rest(1.0, a.v_cruise, spec.scenario.robot.a_max)
            + (a.clearance + 2.0) / c.mpc.v_push_max;
        let got = ideal_s(&spec, &task).unwrap();
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }

    #[test]
    fn a_turn_on_the_spot_is_priced_from_rest_to_rest() {
        // already at the pose, facing the other way: half a turn
        let caps = Caps {
            v: 0.6,
            omega: 1.0,
            a: 0.5,
            alpha: 1.05,
        };
        // half a turn from rest to rest: ω / α to speed up and slow down, π / ω in all
        let got = fastest_path(
            [0.0, 0.0, PI],
            [0.0, 0.0, 0.0],
            caps,
            ([0.0, 0.0], &[]),
            |_| true,
        )
        .unwrap();
        assert!((got - (PI + 1.0 / 1.05)).abs() < 1e-12, "{got}");
        // a small turn never reaches the cap: a triangle, 2 √(θ / α)
        assert!((rest_to_rest(0.5, 1.0, 1.05) - 2.0 * (0.5_f64 / 1.05).sqrt()).abs() < 1e-12);
        // a quarter turn and 1 m ahead: turn, drive on (no Dubins path is faster)
        let got = fastest_path(
            [0.0, 0.0, 0.0],
            [0.0, 1.0, PI / 2.0],
            caps,
            ([0.0, 0.0], &[]),
            |_| true,
        )
        .unwrap();
        let want = rest_to_rest(PI / 2.0, 1.0, 1.05) + from_rest(1.0, 0.6, 0.5);
        assert!(got <= want + 1e-12, "{got} vs {want}");
    }

    #[test]
    fn a_path_through_the_box_is_never_taken() {
        // the robot on the far side of the box, facing the pushed face's pose
        // through it: the straight line crosses the box
        let spec = test_spec();
        let a = &spec.controller.task.approach;
        let x0 = -pre_x(&spec);
        let task = Task {
            seed: 0,
            body: spec.scenario.body,
            robot: [x0, 0.0, PI],
            box_pose: [0.0, 0.0, 0.0],
            goal: [2.0, 0.0, 0.0],
        };
        // straight through the box, then half a turn at the pose
        let through = rest_to_rest(2.0 * x0, a.v_cruise, spec.scenario.robot.a_max)
            + rest_to_rest(PI, a.omega_cruise, spec.scenario.robot.alpha_max);
        let view = first_push(&task);
        let pre = pre_push_pose(a, &view, spec.scenario.robot.radius);
        let caps = Caps {
            v: a.v_cruise,
            omega: a.omega_cruise,
            a: spec.scenario.robot.a_max,
            alpha: spec.scenario.robot.alpha_max,
        };
        let open = fastest_path(task.robot, pre, caps, ([0.0, 0.0], &[]), |_| true).unwrap();
        assert!(open <= through + 1e-9, "{open} vs {through}");
        let fixed = (a.clearance + 2.0) / spec.controller.mpc.v_push_max;
        let around = ideal_s(&spec, &task).unwrap() - fixed;
        assert!(
            around > open + 0.5,
            "around the box {around} s, through it {open} s"
        );
    }

    #[test]
    fn the_ideal_is_never_below_the_straight_bound() {
        let spec = test_spec();
        let a = &spec.controller.task.approach;
        // every candidate is at least as long as the straight line and no faster
        let floor = a.clearance / spec.controller.mpc.v_push_max;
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
