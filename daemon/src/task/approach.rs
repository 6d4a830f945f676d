//! The contact-free approach to the pre-push pose, and the engage creep.
//!
//! All geometry is in the re-labelled box frame B (origin at the box centroid, x along
//! the re-labelled heading, pushed face x = −D/2). The pre-push pose is
//! P = (−D/2 − r_r − clearance, y_off) heading along +x, y_off the push's contact
//! offset ([`BoxView::offset`]: 0, or off the centre for a push that turns the box). The robot drives straight to P if
//! the straight segment keeps its disk at least `touch_margin` from the box; otherwise
//! it orbits the box on a circle of radius R = half-diagonal + r_r + `orbit_margin`
//! towards the polar angle of P (π), then goes straight in. The segment from the
//! circle at angle π to P runs along the x axis behind the face, so it is clear.
//! Closer than `touch_margin` to the box, neither leg is safe for a unicycle that
//! drives at up to `turn_in_place` off its bearing: [`release`] first retreats
//! straight (forwards or in reverse), turning only in place.

use basepush_dynamics::geometry::{from_frame, to_frame};

use basepush_dynamics::wrap_angle;

/// Approach and engage settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachConfig {
    /// Gap between the robot and the face at the pre-push pose, m.
    pub clearance: f64,
    /// Extra radius of the orbit beyond the box's circumcircle plus the robot, m.
    pub orbit_margin: f64,
    /// Smallest gap a straight leg may leave, m.
    pub touch_margin: f64,
    /// Angular step of the orbit's carrot point, rad.
    pub orbit_step: f64,
    /// Cruise speed, m/s. Default 0.6 (0.4 before: `basepush eval --tasks 200 --seed 1`
    /// median 43.7 s, with 0.6, ω 1.0 and k_distance 1.5: 38.7 s, no approach touch).
    pub v_cruise: f64,
    /// Yaw-rate cap, rad/s.
    pub omega_cruise: f64,
    /// Heading gain, 1/s.
    pub k_heading: f64,
    /// Distance gain, 1/s.
    pub k_distance: f64,
    /// Heading error above which the robot turns in place, rad.
    pub turn_in_place: f64,
    /// Position tolerance at the pre-push pose, m.
    pub pos_tol: f64,
    /// Heading tolerance at the pre-push pose, rad.
    pub yaw_tol: f64,
    /// Engage creep speed, m/s.
    pub v_engage: f64,
    /// Engage lateral gain on y_c, rad/(m s).
    pub k_lateral: f64,
}

impl Default for ApproachConfig {
    fn default() -> Self {
        Self {
            clearance: 0.12,
            orbit_margin: 0.15,
            touch_margin: 0.06,
            orbit_step: 0.5,
            v_cruise: 0.6,
            omega_cruise: 1.0,
            k_heading: 2.0,
            k_distance: 1.5,
            turn_in_place: 0.6,
            pos_tol: 0.03,
            yaw_tol: 0.04,
            v_engage: 0.08,
            k_lateral: 2.0,
        }
    }
}

/// The box as the approach sees it (re-labelled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxView {
    /// Pose [x, y, θ'] with the re-labelled heading.
    pub pose: [f64; 3],
    /// Re-labelled depth D (along x'), m.
    pub depth: f64,
    /// Re-labelled width, m.
    pub width: f64,
    /// Where along the pushed face the robot should touch it, m (box frame y; 0 the
    /// face's centre): off the centre for a push that is to turn the box.
    pub offset: f64,
}

/// Signed distance from the box-frame point `p` to the rectangle (negative inside).
pub fn rect_distance(b: &BoxView, p: [f64; 2]) -> f64 {
    let qx = p[0].abs() - b.depth / 2.0;
    let qy = p[1].abs() - b.width / 2.0;
    let outside = qx.max(0.0).hypot(qy.max(0.0));
    outside + qx.max(qy).min(0.0)
}

/// The outward unit normal of the rectangle at the box-frame point `p` outside it: the
/// direction in which [`rect_distance`] grows fastest.
fn rect_normal(b: &BoxView, p: [f64; 2]) -> [f64; 2] {
    let qx = p[0].abs() - b.depth / 2.0;
    let qy = p[1].abs() - b.width / 2.0;
    let (sx, sy) = (p[0].signum(), p[1].signum());
    if qx > 0.0 && qy > 0.0 {
        // beside a corner: along the line from the corner
        let len = qx.hypot(qy);
        [sx * qx / len, sy * qy / len]
    } else if qx > qy {
        [sx, 0.0]
    } else {
        [0.0, sy]
    }
}

/// The retreat of a robot closer to the box than `touch_margin` (after a push, or an
/// engage given up): `None` once it may follow the go-to law. A unicycle near the box
/// cannot: driving at up to `turn_in_place` off the bearing to a carrot beside the box
/// moves the disk into it. So while too close it only turns in place (the disk's
/// footprint does not change) or moves straight along its heading in the sense that
/// opens the gap, at half the cruise speed (0.3 m/s by default; the HAL's limiter holds
/// a reverse retreat within the base's reverse limit, 0.2 m/s on the PMB2): forwards or
/// backwards when the heading is
/// within `turn_in_place` of the outward normal or of its opposite, else it first turns
/// to the nearer of the two.
///
/// `releasing` says whether the last cycle retreated. A retreat that has begun goes on
/// until the robot is where the go-to law is known not to touch: on the orbit circle,
/// or twice `touch_margin` clear with a clear straight leg to the pre-push pose (else
/// the go-to law's curved legs bring the disk back inside the margin and the two laws
/// alternate at its boundary).
pub fn release(
    cfg: &ApproachConfig,
    b: &BoxView,
    robot: [f64; 3],
    radius: f64,
    releasing: bool,
) -> Option<(f64, f64)> {
    let rb = to_frame(b.pose, [robot[0], robot[1]]);
    let gap = rect_distance(b, rb) - radius;
    if gap >= cfg.touch_margin {
        let pp = pre_push_pose(cfg, b, radius);
        let done = !releasing
            || rb[0].hypot(rb[1]) >= orbit_radius(cfg, b, radius)
            || (gap >= 2.0 * cfg.touch_margin
                && segment_clear(
                    b,
                    [robot[0], robot[1]],
                    [pp[0], pp[1]],
                    radius,
                    cfg.touch_margin,
                ));
        if done {
            return None;
        }
    }
    let n = rect_normal(b, rb);
    let heading = wrap_angle(robot[2] - b.pose[2]);
    let along = heading.cos() * n[0] + heading.sin() * n[1];
    if along.abs() >= cfg.turn_in_place.cos() {
        return Some(((0.5 * cfg.v_cruise).copysign(along), 0.0));
    }
    let away = n[1].atan2(n[0]);
    let (e_fwd, e_back) = (
        wrap_angle(away - heading),
        wrap_angle(away + std::f64::consts::PI - heading),
    );
    let e = if e_fwd.abs() <= e_back.abs() {
        e_fwd
    } else {
        e_back
    };
    Some((
        0.0,
        (cfg.k_heading * e).clamp(-cfg.omega_cruise, cfg.omega_cruise),
    ))
}

/// The radius of the orbit around the box centroid: the box's circumcircle plus the
/// robot's radius plus `orbit_margin`.
fn orbit_radius(cfg: &ApproachConfig, b: &BoxView, radius: f64) -> f64 {
    (b.depth / 2.0).hypot(b.width / 2.0) + radius + cfg.orbit_margin
}

/// The pre-push pose, world frame.
pub fn pre_push_pose(cfg: &ApproachConfig, b: &BoxView, radius: f64) -> [f64; 3] {
    let p = from_frame(b.pose, [-b.depth / 2.0 - radius - cfg.clearance, b.offset]);
    [p[0], p[1], b.pose[2]]
}

/// Whether the straight segment from `a` to `c` (world) keeps the disk of `radius`
/// at least `margin` from the box.
pub fn segment_clear(b: &BoxView, a: [f64; 2], c: [f64; 2], radius: f64, margin: f64) -> bool {
    let len = (c[0] - a[0]).hypot(c[1] - a[1]);
    let steps = ((len / 0.02).ceil() as usize).clamp(1, 1000);
    (0..=steps).all(|i| {
        let t = i as f64 / steps as f64;
        let p = [a[0] + t * (c[0] - a[0]), a[1] + t * (c[1] - a[1])];
        rect_distance(b, to_frame(b.pose, p)) >= radius + margin
    })
}

/// The next point to steer at, world frame, and whether it is the pre-push pose itself.
pub fn waypoint(
    cfg: &ApproachConfig,
    b: &BoxView,
    robot: [f64; 3],
    radius: f64,
) -> ([f64; 2], bool) {
    let pp = pre_push_pose(cfg, b, radius);
    let r = [robot[0], robot[1]];
    let goal = [pp[0], pp[1]];
    if segment_clear(b, r, goal, radius, cfg.touch_margin) {
        return (goal, true);
    }
    let rb = to_frame(b.pose, r);
    let big_r = orbit_radius(cfg, b, radius);
    let beta = rb[1].atan2(rb[0]);
    let to_go = wrap_angle(std::f64::consts::PI - beta);
    let step = to_go.clamp(-cfg.orbit_step, cfg.orbit_step);
    let next = beta + step;
    let p = from_frame(b.pose, [big_r * next.cos(), big_r * next.sin()]);
    (p, false)
}

/// A unicycle go-to-point command (v, ω): turn in place while the bearing error is
/// large, then drive with speed falling off near the point.
pub fn go_to(
    cfg: &ApproachConfig,
    robot: [f64; 3],
    target: [f64; 2],
    slow_down: bool,
) -> (f64, f64) {
    let dx = target[0] - robot[0];
    let dy = target[1] - robot[1];
    let dist = dx.hypot(dy);
    let e = wrap_angle(dy.atan2(dx) - robot[2]);
    let omega = (cfg.k_heading * e).clamp(-cfg.omega_cruise, cfg.omega_cruise);
    if e.abs() > cfg.turn_in_place {
        return (0.0, omega);
    }
    let v_cap = if slow_down {
        (cfg.k_distance * dist).min(cfg.v_cruise)
    } else {
        cfg.v_cruise
    };
    (v_cap * e.cos(), omega)
}

/// Turns in place towards `heading`.
pub fn align(cfg: &ApproachConfig, robot: [f64; 3], heading: f64) -> (f64, f64) {
    let e = wrap_angle(heading - robot[2]);
    (
        0.0,
        (cfg.k_heading * e).clamp(-cfg.omega_cruise, cfg.omega_cruise),
    )
}

/// The engage creep: forward at `v_engage`, steering the heading onto the box's and the
/// contact point onto the face's middle.
pub fn engage(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3]) -> (f64, f64) {
    let rb = to_frame(b.pose, [robot[0], robot[1]]);
    let e = wrap_angle(b.pose[2] - robot[2]);
    let omega = (cfg.k_heading * e - cfg.k_lateral * (rb[1] - b.offset)).clamp(-0.3, 0.3);
    (cfg.v_engage, omega)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_box(pose: [f64; 3]) -> BoxView {
        BoxView {
            pose,
            depth: 0.565,
            width: 0.755,
            offset: 0.0,
        }
    }

    #[test]
    fn rectangle_distance_has_known_values() {
        let b = paper_box([0.0, 0.0, 0.0]);
        assert!((rect_distance(&b, [1.0, 0.0]) - (1.0 - 0.2825)).abs() < 1e-12);
        assert!((rect_distance(&b, [0.0, 0.0]) + 0.2825).abs() < 1e-12);
        let c = rect_distance(&b, [0.2825 + 0.3, 0.3775 + 0.4]);
        assert!((c - 0.5).abs() < 1e-12);
    }

    #[test]
    fn robot_behind_the_face_goes_straight_robot_in_front_orbits() {
        let cfg = ApproachConfig::default();
        let b = paper_box([1.0, 1.0, 0.3]);
        let r = 0.27;
        let pp = pre_push_pose(&cfg, &b, r);
        // from further behind on the axis: straight
        let behind = from_frame(b.pose, [-2.0, 0.1]);
        let (w, direct) = waypoint(&cfg, &b, [behind[0], behind[1], 0.0], r);
        assert!(direct);
        assert!((w[0] - pp[0]).abs() < 1e-12 && (w[1] - pp[1]).abs() < 1e-12);
        // from in front of the box: orbit, the carrot clear of the box
        let front = from_frame(b.pose, [1.5, 0.0]);
        let (w, direct) = waypoint(&cfg, &b, [front[0], front[1], 0.0], r);
        assert!(!direct);
        assert!(rect_distance(&b, to_frame(b.pose, w)) > r + cfg.orbit_margin * 0.5);
    }

    /// The approach law of the task machine (release, then go-to and align) on the
    /// kinematic unicycle, from `x` until it arrives at the pre-push pose; panics when
    /// the disk's gap ever falls below `floor`.
    fn drive_to_pre_push(cfg: &ApproachConfig, b: &BoxView, mut x: [f64; 3], floor: f64) {
        let r = 0.27;
        let pp = pre_push_pose(cfg, b, r);
        let mut releasing = false;
        for _ in 0..4000 {
            let d = (pp[0] - x[0]).hypot(pp[1] - x[1]);
            let retreat = release(cfg, b, x, r, releasing);
            releasing = retreat.is_some();
            let (v, w) = if let Some(cmd) = retreat {
                cmd
            } else if d <= cfg.pos_tol {
                if wrap_angle(pp[2] - x[2]).abs() < cfg.yaw_tol {
                    return;
                }
                align(cfg, x, pp[2])
            } else {
                let (t, direct) = waypoint(cfg, b, x, r);
                go_to(cfg, x, t, direct)
            };
            let dt = 0.01;
            x[0] += v * x[2].cos() * dt;
            x[1] += v * x[2].sin() * dt;
            x[2] += w * dt;
            let gap = rect_distance(b, to_frame(b.pose, [x[0], x[1]])) - r;
            assert!(gap >= floor, "{x:?}: gap {gap} below {floor}");
        }
        panic!(
            "did not arrive: at {x:?}, gap {}, release {:?}, waypoint {:?}",
            rect_distance(b, to_frame(b.pose, [x[0], x[1]])) - r,
            release(cfg, b, x, r, releasing),
            waypoint(cfg, b, x, r)
        );
    }

    /// From touching the box on any face or corner, at any heading (where a push or an
    /// engage can leave the robot), the approach never closes the gap further and
    /// still arrives.
    #[test]
    fn approach_from_contact_only_opens_the_gap() {
        let cfg = ApproachConfig::default();
        let b = paper_box([0.5, -0.2, -0.7]);
        let r = 0.27;
        for i in 0..16 {
            // a point on the disk-offset outline: every face and every corner region
            let ang = i as f64 * std::f64::consts::TAU / 16.0 + 0.1;
            let dir = [ang.cos(), ang.sin()];
            let mut s = 1.0;
            while rect_distance(&b, [s * dir[0], s * dir[1]]) > r {
                s -= 1e-4;
            }
            let p = from_frame(b.pose, [s * dir[0], s * dir[1]]);
            for k in 0..8 {
                let heading = k as f64 * std::f64::consts::TAU / 8.0;
                let start = [p[0], p[1], heading];
                let gap0 = rect_distance(&b, to_frame(b.pose, [p[0], p[1]])) - r;
                drive_to_pre_push(&cfg, &b, start, gap0 - 1e-12);
            }
        }
    }

    /// Driving the kinematic unicycle with the approach law from all around the box
    /// reaches the pre-push pose without the disk ever touching the box.
    #[test]
    fn simulated_approach_never_touches_and_arrives() {
        let cfg = ApproachConfig::default();
        let b = paper_box([0.0, 0.0, 0.4]);
        let r = 0.27;
        for i in 0..12 {
            let ang = i as f64 * std::f64::consts::TAU / 12.0;
            let start = from_frame(b.pose, [1.6 * ang.cos(), 1.6 * ang.sin()]);
            let mut x = [start[0], start[1], ang + 2.0];
            let pp = pre_push_pose(&cfg, &b, r);
            let mut arrived = false;
            for _ in 0..2000 {
                let d = (pp[0] - x[0]).hypot(pp[1] - x[1]);
                let (v, w) = if d <= cfg.pos_tol {
                    let (v, w) = align(&cfg, x, pp[2]);
                    if wrap_angle(pp[2] - x[2]).abs() < cfg.yaw_tol {
                        arrived = true;
                        break;
                    }
                    (v, w)
                } else {
                    let (t, direct) = waypoint(&cfg, &b, x, r);
                    go_to(&cfg, x, t, direct)
                };
                let dt = 0.05;
                x[0] += v * x[2].cos() * dt;
                x[1] += v * x[2].sin() * dt;
                x[2] += w * dt;
                let gap = rect_distance(&b, to_frame(b.pose, [x[0], x[1]])) - r;
                assert!(gap > 0.0, "start {i}: touched the box (gap {gap})");
            }
            assert!(arrived, "start {i}: did not arrive");
        }
    }
}
