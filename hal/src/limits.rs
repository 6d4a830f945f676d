//! The base's velocity and acceleration limits, applied to every command the HAL sends.
//!
//! The limits are those of [`RobotParams`]: forward velocity `v ∈ [v_min, v_max]`,
//! yaw rate `|ω| ≤ ω_max`, and between two commands `Δt` apart `|Δv| ≤ a_max Δt`,
//! `|Δω| ≤ α_max Δt`. They are applied in body coordinates (where PAL's controller
//! states them) and converted to wheel speeds with the differential-drive relations
//! `ω_L = (v − ω b/2)/r_w`, `ω_R = (v + ω b/2)/r_w`. Each limit is applied on its own
//! axis, as `diff_drive_controller` does, so a clamped command keeps the unclamped
//! component exactly.

use basepush_dynamics::RobotParams;

/// Which limits a command hit. Empty when the command passed unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct ClampFlags {
    /// `v` was outside `[v_min, v_max]`.
    pub velocity: bool,
    /// `|ω|` exceeded `ω_max`.
    pub yaw_rate: bool,
    /// The change of `v` exceeded `a_max Δt`.
    pub acceleration: bool,
    /// The change of `ω` exceeded `α_max Δt`.
    pub yaw_acceleration: bool,
}

impl ClampFlags {
    /// True when any limit was hit.
    pub const fn any(&self) -> bool {
        self.velocity || self.yaw_rate || self.acceleration || self.yaw_acceleration
    }
}

/// What the limiter did to one command: the request, the result and the limits hit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClampReport {
    /// Requested forward velocity, m/s.
    pub requested_v: f64,
    /// Requested yaw rate, rad/s.
    pub requested_omega: f64,
    /// Forward velocity after the limits, m/s.
    pub v: f64,
    /// Yaw rate after the limits, rad/s.
    pub omega: f64,
    /// Left wheel angular velocity sent, rad/s.
    pub left: f64,
    /// Right wheel angular velocity sent, rad/s.
    pub right: f64,
    /// The limits that were hit.
    pub flags: ClampFlags,
}

impl ClampReport {
    /// True when the command was changed.
    pub const fn clamped(&self) -> bool {
        self.flags.any()
    }
}

/// Counters of the limits hit since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClampCounters {
    /// Commands that went through the limiter.
    pub commands: u64,
    /// Commands changed by at least one limit.
    pub clamped: u64,
    /// Commands clamped on `v`.
    pub velocity: u64,
    /// Commands clamped on `ω`.
    pub yaw_rate: u64,
    /// Commands clamped on the forward acceleration.
    pub acceleration: u64,
    /// Commands clamped on the yaw acceleration.
    pub yaw_acceleration: u64,
}

impl ClampCounters {
    fn count(&mut self, f: ClampFlags) {
        self.commands += 1;
        self.clamped += u64::from(f.any());
        self.velocity += u64::from(f.velocity);
        self.yaw_rate += u64::from(f.yaw_rate);
        self.acceleration += u64::from(f.acceleration);
        self.yaw_acceleration += u64::from(f.yaw_acceleration);
    }
}

/// Applies the base's limits to a stream of body-velocity commands.
///
/// It remembers the last command it let through, so the acceleration limits apply
/// between consecutive commands. [`CommandLimiter::limit`] neither allocates nor
/// blocks: it is safe on the real-time thread.
#[derive(Debug, Clone)]
pub struct CommandLimiter {
    robot: RobotParams,
    nominal_dt: f64,
    last: Option<Previous>,
    counters: ClampCounters,
}

#[derive(Debug, Clone, Copy)]
struct Previous {
    stamp_ns: u64,
    v: f64,
    omega: f64,
}

impl CommandLimiter {
    /// A limiter for `robot`. `nominal_dt` (s, > 0) is the command period: the time
    /// step assumed for the first command and the largest one credited between two
    /// commands (a late command must not earn a larger velocity jump than one period
    /// allows, since the base has been holding or braking meanwhile).
    pub fn new(robot: RobotParams, nominal_dt: f64) -> Self {
        Self {
            robot,
            nominal_dt,
            last: None,
            counters: ClampCounters::default(),
        }
    }

    /// The robot parameters the limits come from.
    pub fn robot(&self) -> &RobotParams {
        &self.robot
    }

    /// Counters since start.
    pub fn counters(&self) -> ClampCounters {
        self.counters
    }

    /// The last velocity let through, `(v, ω)`; `(0, 0)` before the first command.
    pub fn last_output(&self) -> (f64, f64) {
        self.last.map_or((0.0, 0.0), |p| (p.v, p.omega))
    }

    /// Forgets the previous command: the next one is limited against rest.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Limits the body command `(v, ω)` stamped `stamp_ns` and converts it to wheel
    /// speeds. Non-finite input is the caller's to reject first; a component that gets
    /// here non-finite (NaN, ±∞) is taken as zero, the safe request, and flagged as a
    /// velocity or yaw-rate clamp; the acceleration limits then ramp towards it.
    ///
    /// `Δt` is the stamp difference to the previous command, in `[0, nominal_dt]`.
    pub fn limit(&mut self, stamp_ns: u64, v: f64, omega: f64) -> ClampReport {
        let r = &self.robot;
        let (mut v_out, mut w_out, mut flags) = clamp_velocity(r, v, omega);
        let (prev_v, prev_w, dt) = match self.last {
            Some(p) => {
                let dt_ns = stamp_ns.saturating_sub(p.stamp_ns);
                let dt = (dt_ns as f64 * 1e-9).min(self.nominal_dt);
                (p.v, p.omega, dt)
            }
            None => (0.0, 0.0, self.nominal_dt),
        };
        let dv_max = r.a_max * dt;
        if v_out - prev_v > dv_max {
            v_out = prev_v + dv_max;
            flags.acceleration = true;
        } else if prev_v - v_out > dv_max {
            v_out = prev_v - dv_max;
            flags.acceleration = true;
        }
        let dw_max = r.alpha_max * dt;
        if w_out - prev_w > dw_max {
            w_out = prev_w + dw_max;
            flags.yaw_acceleration = true;
        } else if prev_w - w_out > dw_max {
            w_out = prev_w - dw_max;
            flags.yaw_acceleration = true;
        }
        let (left, right) = r.wheels_from_body(v_out, w_out);
        self.last = Some(Previous {
            stamp_ns,
            v: v_out,
            omega: w_out,
        });
        self.counters.count(flags);
        ClampReport {
            requested_v: v,
            requested_omega: omega,
            v: v_out,
            omega: w_out,
            left,
            right,
            flags,
        }
    }
}

/// Clamps the body velocity to `v ∈ [v_min, v_max]`, `|ω| ≤ ω_max`, each on its own
/// axis; a non-finite component becomes zero first (the safe request), flagged as
/// that axis' clamp. Finite values within the limits pass bit for bit.
fn clamp_velocity(robot: &RobotParams, v: f64, omega: f64) -> (f64, f64, ClampFlags) {
    let mut flags = ClampFlags::default();
    let mut v_out = v;
    if !v_out.is_finite() {
        v_out = 0.0;
        flags.velocity = true;
    }
    if v_out < robot.v_min {
        v_out = robot.v_min;
        flags.velocity = true;
    } else if v_out > robot.v_max {
        v_out = robot.v_max;
        flags.velocity = true;
    }
    let mut w_out = omega;
    if !w_out.is_finite() {
        w_out = 0.0;
        flags.yaw_rate = true;
    }
    if w_out.abs() > robot.omega_max {
        w_out = robot.omega_max.copysign(w_out);
        flags.yaw_rate = true;
    }
    (v_out, w_out, flags)
}

/// Clamps wheel speeds `(left, right)` to the velocity limits only (no memory), and
/// returns them unchanged, bit for bit, when they are within the limits. This is what
/// the simulated base does with a command it accepted: its own controller saturates
/// velocities, while acceleration is limited by its wheel model.
pub fn clamp_wheel_speeds(robot: &RobotParams, left: f64, right: f64) -> (f64, f64, ClampFlags) {
    let (v, omega) = robot.body_from_wheels(left, right);
    let (v2, w2, flags) = clamp_velocity(robot, v, omega);
    if flags.any() {
        let (l, r) = robot.wheels_from_body(v2, w2);
        (l, r, flags)
    } else {
        (left, right, flags)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn limiter() -> CommandLimiter {
        CommandLimiter::new(RobotParams::pmb2(), 0.1)
    }

    #[test]
    fn commands_within_limits_pass_unchanged() {
        let mut l = limiter();
        let r = l.limit(0, 0.04, 0.1);
        assert!(!r.clamped());
        assert_eq!((r.v, r.omega), (0.04, 0.1));
        let (wl, wr) = RobotParams::pmb2().wheels_from_body(0.04, 0.1);
        assert_eq!((r.left, r.right), (wl, wr));
        let r = l.limit(100 * MS, 0.09, 0.2);
        assert!(!r.clamped(), "{r:?}");
        assert_eq!(l.counters().clamped, 0);
        assert_eq!(l.counters().commands, 2);
    }

    #[test]
    fn speed_limits_clamp_each_axis_and_are_counted() {
        let p = RobotParams::pmb2();
        let mut l = limiter();
        // Ramp up first so only the speed limit bites.
        let mut t = 0;
        let mut v = 0.0;
        while v < 1.2 {
            v += 0.05;
            t += 100 * MS;
            l.limit(t, v, 0.0);
        }
        let r = l.limit(t + 100 * MS, 1.5, 0.0);
        assert!(r.flags.velocity && !r.flags.yaw_rate);
        assert_eq!(r.v, p.v_max);
        let mut l = limiter();
        let r = l.limit(0, 0.0, -0.05);
        assert!(!r.clamped());
        let r = l.limit(100 * MS, 0.0, -5.0);
        assert!(r.flags.yaw_rate && r.flags.yaw_acceleration);
        let r = l.limit(200 * MS, -3.0, 0.0);
        assert!(r.flags.velocity);
        assert!(r.v >= p.v_min);
        assert!(l.counters().velocity >= 1 && l.counters().yaw_rate == 1);
    }

    #[test]
    fn acceleration_is_limited_by_the_time_between_commands() {
        let p = RobotParams::pmb2();
        let mut l = limiter();
        l.limit(0, 0.0, 0.0);
        let r = l.limit(100 * MS, 1.0, 0.0);
        assert!(r.flags.acceleration);
        assert!((r.v - p.a_max * 0.1).abs() < 1e-15);
        // 20 ms later only 20 ms worth of acceleration is allowed.
        let r = l.limit(120 * MS, 1.0, 0.0);
        assert!((r.v - p.a_max * 0.12).abs() < 1e-12, "{}", r.v);
        // A late command earns no more than one nominal period.
        let r = l.limit(5_000 * MS, 1.0, 0.0);
        assert!((r.v - p.a_max * 0.22).abs() < 1e-12, "{}", r.v);
        // Deceleration is limited too.
        let r = l.limit(5_100 * MS, -0.2, 0.0);
        assert!(r.flags.acceleration);
        assert!((r.v - p.a_max * 0.12).abs() < 1e-12);
        assert_eq!(l.counters().acceleration, 4);
    }

    #[test]
    fn non_finite_requests_become_zero() {
        let p = RobotParams::pmb2();
        assert!(p.v_min < 0.0, "the test needs a base that may reverse");
        // From rest: exactly zero (not reverse v_min, not −ω_max), flagged.
        for (v, w) in [(f64::NAN, f64::NAN), (f64::INFINITY, f64::NEG_INFINITY)] {
            let mut l = limiter();
            let r = l.limit(0, v, w);
            assert_eq!((r.v, r.omega), (0.0, 0.0), "{v} {w}");
            assert!(r.flags.velocity && r.flags.yaw_rate);
        }
        // While moving: the acceleration limits ramp towards zero.
        let mut l = limiter();
        let mut t = 0;
        for _ in 0..20 {
            t += 100 * MS;
            l.limit(t, 0.6, 0.5);
        }
        let r = l.limit(t + 100 * MS, f64::NAN, f64::NAN);
        assert!((r.v - (0.6 - p.a_max * 0.1)).abs() < 1e-12, "{}", r.v);
        assert!(
            (r.omega - (0.5 - p.alpha_max * 0.1)).abs() < 1e-12,
            "{}",
            r.omega
        );
        assert!(r.flags.acceleration && r.flags.yaw_acceleration);
    }

    #[test]
    fn wheel_speed_clamp_is_bit_exact_inside_the_limits() {
        let p = RobotParams::pmb2();
        let (l, r) = p.wheels_from_body(0.3, 0.2);
        let (l2, r2, f) = clamp_wheel_speeds(&p, l, r);
        assert!(!f.any());
        assert_eq!((l.to_bits(), r.to_bits()), (l2.to_bits(), r2.to_bits()));
        let (l, r) = p.wheels_from_body(2.0, 0.0);
        let (l2, r2, f) = clamp_wheel_speeds(&p, l, r);
        assert!(f.velocity);
        let (v, w) = p.body_from_wheels(l2, r2);
        assert!((v - p.v_max).abs() < 1e-12 && w.abs() < 1e-12);
    }
}
