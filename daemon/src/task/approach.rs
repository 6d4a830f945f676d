//! The contact-free approach to the pre-push pose, and the engage.
//!
//! All geometry is in the re-labelled box frame B (origin at the box centroid, x along
//! the re-labelled heading, pushed face x = −D/2). The pre-push pose is
//! P = (−D/2 − r_r − clearance, y_off) heading along +x, y_off the push's contact
//! offset ([`BoxView::offset`]: 0, or off the centre for a push that turns the box).
//! [`steer`] is the whole law:
//!
//! 1. Closer than `touch_margin` to the box no leg is safe for a unicycle that drives
//!    at up to `turn_in_place` off its bearing: [`release`] first retreats straight
//!    (forwards or in reverse), turning only in place.
//! 2. The robot drives straight to P if the straight segment keeps its disk at least
//!    `touch_margin` from the box; otherwise it orbits the box on a circle of radius
//!    R = half-diagonal + r_r + `orbit_margin` towards the polar angle of P (π), then
//!    goes straight in. The segment from the circle at angle π to P runs along the
//!    x axis behind the face, so it is clear. Towards P it brakes at `a_engage`:
//!    v ≤ min(√(2 a_engage d), k_distance d), d the distance to P (a constant
//!    deceleration within the base's `a_max`, then an exponential one over the last
//!    centimetres, where the square root's slope would overshoot P).
//! 3. Within `pos_tol` of P it turns in place onto the push's heading; within
//!    `yaw_tol` of it, it engages. The engage runs on into contact, braking at
//!    `a_engage` from the clearance to `v_engage` at [`ENGAGE_END`] from the face
//!    ([`engage_speed`]).
//!
//! Before the braking profiles (`basepush eval --tasks 40 --seed 1`), the robot slowed
//! towards P as k d (k = 1.5/s) and crept the clearance at `v_engage`: the engage alone
//! took 1.8 s at the median. A run-in along the axis without stopping at P was tried
//! and measured slower: the orbit and most straight legs reach P across the axis,
//! and the turn onto it then costs what the stop saved.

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
    /// median 43.7 s, with 0.6 and ω 1.0: 38.7 s, no approach touch).
    pub v_cruise: f64,
    /// Yaw-rate cap, rad/s.
    pub omega_cruise: f64,
    /// Heading gain, 1/s.
    pub k_heading: f64,
    /// Distance gain of the last centimetres towards the pre-push pose, 1/s: the
    /// speed there is at most k_distance d as well as √(2 a_engage d), so that it
    /// falls smoothly to zero at the pose instead of overshooting it (measured: at
    /// a_engage = a_max without this cap, most arrivals overshot the pose and turned
    /// back to it in place).
    pub k_distance: f64,
    /// Heading error above which the robot turns in place, rad.
    pub turn_in_place: f64,
    /// Position tolerance at the pre-push pose, m. Default 0.06: the engage steers the
    /// contact point onto the face's offset as it closes in, and with 0.03 a robot that
    /// stopped a few centimetres beside the pose turned to it in place, drove there and
    /// turned back (`basepush eval --tasks 200 --seed 1`: time to goal p50/p95
    /// 20.3/45.0 s with 0.03, 20.0/45.0 s with 0.06; approach p50 7.9 → 7.5 s).
    pub pos_tol: f64,
    /// Heading tolerance at the pre-push pose, rad. Default 0.08 (0.04 before): the
    /// engage steers the heading onto the face's normal as it closes in, and the
    /// align's last hundredths of a radian are the slowest (`basepush eval --tasks 200
    /// --seed 1`, riccati, with `v_engage` 0.12: see there).
    pub yaw_tol: f64,
    /// Engage speed, m/s: the engage's speed from [`ENGAGE_END`] before the face
    /// into contact. Default 0.12 (0.08 before; with `yaw_tol` 0.08 `basepush eval
    /// --tasks 200`, riccati: `--seed 1` time to goal p50/p95 18.9/37.7 → 18.7/33.1 s,
    /// `--randomize` 18.8/40.9 → 18.7/36.6 s; zero violations, losses and touches).
    pub v_engage: f64,
    /// Deceleration towards the pre-push pose and of the engage towards the face,
    /// m/s² (module docs); within the base's `a_max`, so that the base follows it.
    pub a_engage: f64,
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
            k_distance: 3.0,
            turn_in_place: 0.6,
            pos_tol: 0.06,
            yaw_tol: 0.08,
            v_engage: 0.12,
            a_engage: 0.4,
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
    (
        from_frame(b.pose, [big_r * next.cos(), big_r * next.sin()]),
        false,
    )
}

/// A unicycle go-to-point command (v, ω) at up to `v_cap`: turn in place while the
/// bearing error is large, else drive at `v_cap` times its cosine.
pub fn go_to(cfg: &ApproachConfig, robot: [f64; 3], target: [f64; 2], v_cap: f64) -> (f64, f64) {
    let dx = target[0] - robot[0];
    let dy = target[1] - robot[1];
    let e = wrap_angle(dy.atan2(dx) - robot[2]);
    let omega = (cfg.k_heading * e).clamp(-cfg.omega_cruise, cfg.omega_cruise);
    if e.abs() > cfg.turn_in_place {
        return (0.0, omega);
    }
    (v_cap * e.cos(), omega)
}

/// The gap to the face (m) below which the engage's speed is `v_engage`: the last few
/// centimetres before contact, where the contact test (`contact_gap`, 0.012 m by
/// default) and the sensor noise decide.
pub const ENGAGE_END: f64 = 0.03;

/// The engage's speed cap at `gap` (m) from the face, m/s:
/// √(v_engage² + 2 a_engage (gap − [`ENGAGE_END`])), at most `v_cruise`.
pub fn engage_speed(cfg: &ApproachConfig, gap: f64) -> f64 {
    let brake = 2.0 * cfg.a_engage * (gap - ENGAGE_END).max(0.0);
    (cfg.v_engage * cfg.v_engage + brake)
        .sqrt()
        .min(cfg.v_cruise)
}

/// The leg of the approach a cycle drove ([`steer`]); the next cycle's law depends on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Leg {
    /// To the pre-push pose or around the orbit, or aligning there (or not begun).
    #[default]
    Travel,
    /// A [`release`] from the box: it goes on until the robot is clear.
    Retreat,
}

/// What the approach law asks for in one cycle ([`steer`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steer {
    /// Drive at (v, ω) on `leg` (the next cycle's `last`).
    Drive {
        /// Forward speed, m/s.
        v: f64,
        /// Yaw rate, rad/s.
        omega: f64,
        /// The leg this command drives.
        leg: Leg,
    },
    /// At the pre-push pose, aligned: engage now.
    Engage,
}

/// The approach law (module docs) for the robot at `robot` (world pose) of disk
/// `radius`; `last`: the leg of the last cycle.
pub fn steer(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3], radius: f64, last: Leg) -> Steer {
    if let Some((v, omega)) = release(cfg, b, robot, radius, last == Leg::Retreat) {
        return Steer::Drive {
            v,
            omega,
            leg: Leg::Retreat,
        };
    }
    let pp = pre_push_pose(cfg, b, radius);
    let d = (pp[0] - robot[0]).hypot(pp[1] - robot[1]);
    let (v, omega) = if d <= cfg.pos_tol {
        if wrap_angle(pp[2] - robot[2]).abs() <= cfg.yaw_tol {
            return Steer::Engage;
        }
        align(cfg, robot, pp[2])
    } else {
        let (t, direct) = waypoint(cfg, b, robot, radius);
        let v_cap = if direct {
            (2.0 * cfg.a_engage * d)
                .sqrt()
                .min(cfg.k_distance * d)
                .min(cfg.v_cruise)
        } else {
            cfg.v_cruise
        };
        go_to(cfg, robot, t, v_cap)
    };
    Steer::Drive {
        v,
        omega,
        leg: Leg::Travel,
    }
}

/// Turns in place towards `heading`.
pub fn align(cfg: &ApproachConfig, robot: [f64; 3], heading: f64) -> (f64, f64) {
    let e = wrap_angle(heading - robot[2]);
    (
        0.0,
        (cfg.k_heading * e).clamp(-cfg.omega_cruise, cfg.omega_cruise),
    )
}

/// The engage: forward at the [`engage_speed`] of the robot's `gap` (m) to the face,
/// steering the heading onto the box's and the contact point onto the push's offset.
pub fn engage(cfg: &ApproachConfig, b: &BoxView, robot: [f64; 3], gap: f64) -> (f64, f64) {
    let rb = to_frame(b.pose, [robot[0], robot[1]]);
    let e = wrap_angle(b.pose[2] - robot[2]);
    let omega = (cfg.k_heading * e - cfg.k_lateral * (rb[1] - b.offset)).clamp(-0.3, 0.3);
    (engage_speed(cfg, gap), omega)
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
        // from further behind on the axis: straight, at cruise
        let behind = from_frame(b.pose, [-2.0, 0.1]);
        let (w, direct) = waypoint(&cfg, &b, [behind[0], behind[1], 0.0], r);
        assert!(direct);
        assert!((w[0] - pp[0]).abs() < 1e-12 && (w[1] - pp[1]).abs() < 1e-12);
        let bearing = (pp[1] - behind[1]).atan2(pp[0] - behind[0]);
        let s = steer(&cfg, &b, [behind[0], behind[1], bearing], r, Leg::Travel);
        assert_eq!(
            s,
            Steer::Drive {
                v: cfg.v_cruise,
                omega: 0.0,
                leg: Leg::Travel
            }
        );
        // 0.1 m before the pre-push pose: braking, v = √(2 a d)
        let near = from_frame(b.pose, [-0.2825 - r - cfg.clearance - 0.1, 0.0]);
        let Steer::Drive { v, .. } = steer(&cfg, &b, [near[0], near[1], 0.3], r, Leg::Travel)
        else {
            panic!()
        };
        assert!((v - (2.0 * cfg.a_engage * 0.1).sqrt()).abs() < 1e-9, "{v}");
        // at it, aligned: engage
        assert_eq!(steer(&cfg, &b, pp, r, Leg::Travel), Steer::Engage);
        // from in front of the box: orbit, the carrot clear of the box
        let front = from_frame(b.pose, [1.5, 0.0]);
        let (w, direct) = waypoint(&cfg, &b, [front[0], front[1], 0.0], r);
        assert!(!direct);
        assert!(rect_distance(&b, to_frame(b.pose, w)) > r + cfg.orbit_margin * 0.5);
    }

    #[test]
    fn engage_speed_falls_to_the_engage_speed_at_the_face() {
        let cfg = ApproachConfig::default();
        assert_eq!(engage_speed(&cfg, 0.0), cfg.v_engage);
        assert_eq!(engage_speed(&cfg, ENGAGE_END), cfg.v_engage);
        assert_eq!(engage_speed(&cfg, 10.0), cfg.v_cruise);
        // v² − v_e² = 2 a (g − g_e): a constant deceleration a_engage
        let g = 0.2;
        let v = engage_speed(&cfg, g);
        let a = (v * v - cfg.v_engage * cfg.v_engage) / (2.0 * (g - ENGAGE_END));
        assert!((a - cfg.a_engage).abs() < 1e-12);
    }

    /// [`steer`] on the kinematic unicycle from `x`, period `dt`, until it engages;
    /// panics when the disk's gap ever falls below `floor` or it does not engage.
    fn drive_to_engage(cfg: &ApproachConfig, b: &BoxView, mut x: [f64; 3], floor: f64, dt: f64) {
        let r = 0.27;
        let mut last = Leg::Travel;
        for _ in 0..(200.0 / dt) as usize {
            let (v, w) = match steer(cfg, b, x, r, last) {
                Steer::Engage => return,
                Steer::Drive { v, omega, leg } => {
                    last = leg;
                    (v, omega)
                }
            };
            x[0] += v * x[2].cos() * dt;
            x[1] += v * x[2].sin() * dt;
            x[2] += w * dt;
            let gap = rect_distance(b, to_frame(b.pose, [x[0], x[1]])) - r;
            assert!(gap >= floor, "{x:?}: gap {gap} below {floor}");
        }
        panic!(
            "did not engage: at {x:?}, gap {}, steer {:?}",
            rect_distance(b, to_frame(b.pose, [x[0], x[1]])) - r,
            steer(cfg, b, x, r, last)
        );
    }

    /// From touching the box on any face or corner, at any heading (where a push or an
    /// engage can leave the robot), the approach never closes the gap further and
    /// still engages.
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
                drive_to_engage(&cfg, &b, start, gap0 - 1e-12, 0.01);
            }
        }
    }

    /// Driving the kinematic unicycle with the approach law from all around the box,
    /// off-centre contacts too, engages without the disk ever touching the box.
    #[test]
    fn simulated_approach_never_touches_and_engages() {
        let cfg = ApproachConfig::default();
        for offset in [0.0, 0.2, -0.25] {
            let b = BoxView {
                offset,
                ..paper_box([0.0, 0.0, 0.4])
            };
            for i in 0..12 {
                let ang = i as f64 * std::f64::consts::TAU / 12.0;
                let start = from_frame(b.pose, [1.6 * ang.cos(), 1.6 * ang.sin()]);
                let x = [start[0], start[1], ang + 2.0];
                drive_to_engage(&cfg, &b, x, 0.0, 0.05);
            }
        }
    }
}
