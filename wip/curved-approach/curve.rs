//! The curved approach: the robot drives a Dubins path of radius `turn_radius` that
//! ends with a straight lead-in of `lead_in` along the push's axis, and reaches the
//! pre-push pose aligned and still moving, so that the engage runs on without a stop
//! and a turn in place there.
//!
//! All geometry is in the box frame B of the module docs (the box is at rest during an
//! approach, and a path in its frame follows it if it is nudged). With P = (x_P, y_off)
//! the pre-push pose and P' = P − (`lead_in`, 0):
//!
//! 1. **Spin.** A circle of radius R = `turn_radius` touches the axis at P' from either
//!    side. From the robot's position the tangent onto a circle, its arc to P' and the
//!    lead-in are a path whose start heading is free ([`free_path`]); the robot turns
//!    in place towards the tangent of the quicker such path that keeps its disk
//!    `touch_margin` clear of the box while that tangent is more than `turn_in_place`
//!    off its heading (the robot does not move, so the target does not jump).
//! 2. **Commit.** Then it plans the Dubins path from its pose to P' (the quickest of
//!    the six words that clears the box, by its time at `v_cruise` on the straights
//!    and at the arc's speed on the arcs) plus the lead-in, and keeps it
//!    ([`Track`]): a path re-planned every cycle flips between near-equal words with
//!    the noise and the base's lag, and a robot that follows both turns neither way.
//! 3. **Track.** Pure pursuit of the point `max(LOOKAHEAD, LOOKAHEAD_TIME · v)` ahead
//!    of the robot's projection on the path. The speed is at most `v_cruise`, on an arc
//!    at most v_arc = 0.9 `omega_cruise` R (its yaw rate within the cruise cap, with room
//!    for the pursuit's corrections), brakes at `a_engage` before each arc, and towards
//!    P follows the engage's profile ([`engage_speed`] of the distance left plus the
//!    clearance), so that the robot reaches P at the engage's speed there. A robot
//!    more than [`MAX_OFF`] off its path, or at its end, drops it.
//!
//! Where no path clears the box (the robot in front of it or beside it) or the straight
//! leg to P with its stop and turn is quicker ([`super::steer`]), the straight legs, the
//! orbit and the turn in place at P of the module docs take over.

use basepush_dynamics::geometry::to_frame;
use basepush_dynamics::wrap_angle;

use super::dubins::{Path, Turn};
use super::{ApproachConfig, BoxView, engage_speed, rect_distance};

/// The share of the cruise yaw rate an arc is driven at: the rest is left for the
/// pursuit's corrections.
const TURN_SPEED_SHARE: f64 = 0.9;

/// The most a path may turn on its arcs, rad: longer arcs turn no faster than a turn
/// in place and add path (measured: without the limit the approach took 1.3 s longer
/// at the median, with 1.5 rad 0.1 s shorter than main's straight legs).
const MAX_ARC_TURN: f64 = 1.5;

/// Spacing of the clearance test's points along a path, m.
const SAMPLE_STEP: f64 = 0.02;

/// The pure pursuit's look-ahead along the path, m, and at speed, s (the larger
/// holds).
const LOOKAHEAD: f64 = 0.25;
const LOOKAHEAD_TIME: f64 = 0.6;

/// The smallest share of the profile's speed the pursuit keeps however far its point
/// lies off the heading.
const MIN_SPEED_SHARE: f64 = 0.3;

/// The heading error (rad) within which a robot arriving at the pre-push pose on its
/// path engages: the engage's law steers the rest out as it closes in.
pub const ARRIVE_YAW: f64 = 0.3;

/// Distance from its path at which the robot drops it, m.
pub const MAX_OFF: f64 = 0.08;

/// How far past its last projection the robot's projection on the path is searched,
/// m, and in what steps.
const PROJECT_SPAN: f64 = 0.4;
const PROJECT_STEP: f64 = 0.01;

/// A committed path and the robot's progress along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// The path, box frame.
    pub path: Path,
    /// Arc length of the robot's projection on it, m.
    pub s: f64,
}

/// The gap a path keeps from the box, m: `touch_margin` plus what the pursuit may
/// stray ([`MAX_OFF`]), at most 1 cm inside the clearance (the lead-in's gap at P).
fn path_margin(cfg: &ApproachConfig) -> f64 {
    (cfg.touch_margin + MAX_OFF).min(cfg.clearance - 0.01).max(cfg.touch_margin)
}

/// The pre-push pose's x in the box frame.
fn x_pre(cfg: &ApproachConfig, b: &BoxView, radius: f64) -> f64 {
    -b.depth / 2.0 - radius - cfg.clearance
}

/// The start of the lead-in, P', box frame (heading 0, along the axis).
fn lead_start(cfg: &ApproachConfig, b: &BoxView, radius: f64) -> [f64; 3] {
    [x_pre(cfg, b, radius) - cfg.lead_in, b.offset, 0.0]
}

/// The arcs' speed, m/s.
fn arc_speed(cfg: &ApproachConfig) -> f64 {
    TURN_SPEED_SHARE * cfg.omega_cruise * cfg.turn_radius
}

/// A rough time of driving `p`: its straights at `v_cruise`, its arcs at their speed.
fn path_time(cfg: &ApproachConfig, p: &Path) -> f64 {
    p.turns
        .iter()
        .zip(&p.lengths)
        .map(|(t, l)| match t {
            Turn::Straight => l / cfg.v_cruise,
            _ => l / arc_speed(cfg),
        })
        .sum()
}

/// The path from the box-frame point `x` along the tangent onto the circle on `left`
/// (or the right) side of the axis at P', its arc to P' and the lead-in; `None` inside
/// the circle. Its start heading is the tangent's direction.
pub fn free_path(cfg: &ApproachConfig, b: &BoxView, radius: f64, x: [f64; 2], left: bool) -> Option<Path> {
    let r = cfg.turn_radius;
    let sg = if left { 1.0 } else { -1.0 };
    let p1 = lead_start(cfg, b, radius);
    let c = [p1[0], p1[1] + sg * r];
    let (dx, dy) = (c[0] - x[0], c[1] - x[1]);
    let dist = dx.hypot(dy);
    if dist <= r {
        return None;
    }
    let straight = (dist * dist - r * r).sqrt();
    let heading = dy.atan2(dx) - sg * (r / dist).asin();
    let touch = [x[0] + straight * heading.cos(), x[1] + straight * heading.sin()];
    let from = (touch[1] - c[1]).atan2(touch[0] - c[0]);
    let to = (p1[1] - c[1]).atan2(p1[0] - c[0]);
    let turn = (sg * (to - from)).rem_euclid(std::f64::consts::TAU);
    Some(Path {
        start: [x[0], x[1], heading],
        radius: r,
        turns: [
            Turn::Straight,
            if left { Turn::Left } else { Turn::Right },
            Turn::Straight,
            Turn::Straight,
        ],
        lengths: [straight, turn * r, cfg.lead_in, 0.0],
    })
}

/// The robot's box-frame pose.
fn in_box(b: &BoxView, robot: [f64; 3]) -> [f64; 3] {
    let x = to_frame(b.pose, [robot[0], robot[1]]);
    [x[0], x[1], wrap_angle(robot[2] - b.pose[2])]
}

/// The heading (box frame) the robot should spin to before it commits: the start of
/// the quicker clear [`free_path`]; `None` when neither clears the box (or the curved
/// approach is off). With it, the path's time from that heading.
pub fn spin_target(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3], radius: f64) -> Option<(f64, f64)> {
    if cfg.turn_radius <= 0.0 {
        return None;
    }
    let x = in_box(b, robot);
    [true, false]
        .into_iter()
        .filter_map(|left| free_path(cfg, b, radius, [x[0], x[1]], left))
        .filter(|p| path_clear(b, p, radius, path_margin(cfg)))
        .filter(|p| p.lengths[1] / p.radius <= MAX_ARC_TURN)
        .map(|p| (p.start[2], path_time(cfg, &p)))
        .min_by(|a, c| a.1.total_cmp(&c.1))
}

/// The quickest Dubins path from the robot's pose to P' plus the lead-in that keeps
/// the disk `touch_margin` clear of the box, box frame; `None` when none does.
pub fn commit(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3], radius: f64) -> Option<Track> {
    if cfg.turn_radius <= 0.0 {
        return None;
    }
    let words = Path::all(in_box(b, robot), lead_start(cfg, b, radius), cfg.turn_radius)?;
    words
        .into_iter()
        .flatten()
        .map(|p| p.with_tail(cfg.lead_in))
        .filter(|p| path_clear(b, p, radius, path_margin(cfg)))
        .filter(|p| {
            let turning: f64 = p
                .turns
                .iter()
                .zip(&p.lengths)
                .filter(|(t, _)| **t != Turn::Straight)
                .map(|(_, l)| l / p.radius)
                .sum();
            turning <= MAX_ARC_TURN
        })
        .min_by(|a, c| path_time(cfg, a).total_cmp(&path_time(cfg, c)))
        .map(|path| Track { path, s: 0.0 })
}

/// Whether the disk of `radius` stays `margin` clear of the box along the whole
/// box-frame path.
pub fn path_clear(b: &BoxView, p: &Path, radius: f64, margin: f64) -> bool {
    let len = p.length();
    let steps = ((len / SAMPLE_STEP).ceil() as usize).clamp(1, 5000);
    let centred = BoxView {
        pose: [0.0, 0.0, 0.0],
        ..*b
    };
    (0..=steps).all(|i| {
        let q = p.at(len * i as f64 / steps as f64);
        rect_distance(&centred, [q[0], q[1]]) >= radius + margin
    })
}

/// The segment at arc length `s` of `p` and the distance to its end, m.
fn segment_at(p: &Path, s: f64) -> (usize, f64) {
    let mut end = 0.0;
    for (i, &l) in p.lengths.iter().enumerate() {
        end += l;
        if s < end {
            return (i, end - s);
        }
    }
    (3, 0.0)
}

/// One cycle of `track` for the robot at `robot` (world pose): the command (v, ω) and
/// the track advanced, or `None` when the robot has left the path or reached its end.
pub fn follow(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3], track: Track) -> Option<((f64, f64), Track)> {
    let p = &track.path;
    let len = p.length();
    let x = in_box(b, robot);
    // the projection: the nearest sampled point a little past the last one
    let n = (PROJECT_SPAN / PROJECT_STEP) as usize;
    let (mut s, mut off) = (track.s, f64::INFINITY);
    for i in 0..=n {
        let si = (track.s + i as f64 * PROJECT_STEP).min(len);
        let q = p.at(si);
        let d = (q[0] - x[0]).hypot(q[1] - x[1]);
        if d < off {
            (s, off) = (si, d);
        }
    }
    if off > MAX_OFF || s >= len - 1e-9 {
        return None;
    }
    let (seg, left_in_seg) = segment_at(p, s);
    let v_arc = arc_speed(cfg);
    let mut v = cfg.v_cruise.min(engage_speed(cfg, len - s + cfg.clearance));
    if p.turns[seg] != Turn::Straight {
        v = v.min(v_arc);
    } else if let Some(next) = (seg + 1..4).find(|&k| p.lengths[k] > 1e-9) {
        if p.turns[next] != Turn::Straight {
            v = v.min((v_arc * v_arc + 2.0 * cfg.a_engage * left_in_seg).sqrt());
        }
    }
    let look = (s + LOOKAHEAD.max(LOOKAHEAD_TIME * v)).min(len);
    let q = p.at(look);
    let (dx, dy) = (q[0] - x[0], q[1] - x[1]);
    let alpha = wrap_angle(dy.atan2(dx) - x[2]);
    let ell = dx.hypot(dy).max(1e-3);
    let kappa = 2.0 * alpha.sin() / ell;
    let v = v * alpha.cos().max(MIN_SPEED_SHARE);
    let v = v.min(cfg.omega_cruise / kappa.abs().max(1e-9));
    let omega = (v * kappa).clamp(-cfg.omega_cruise, cfg.omega_cruise);
    Some(((v, omega), Track { s, ..track }))
}
