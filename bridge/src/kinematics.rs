//! Differential-drive kinematics of the PMB2 base and its limits.
//!
//! Wheel speeds ω_L, ω_R (rad/s) and body velocities (v, ω) are related by
//! `v = r (ω_R + ω_L) / 2`, `ω = r (ω_R − ω_L) / b` with wheel radius r and separation b.

use crate::config::BaseConfig;

/// Body velocities of the base: forward v (m/s) and yaw rate ω (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyTwist {
    /// Forward velocity, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
}

/// `(v, ω)` of wheel speeds `left`, `right` (rad/s).
pub fn wheels_to_body(base: &BaseConfig, left: f64, right: f64) -> BodyTwist {
    BodyTwist {
        v: base.wheel_radius_m * (right + left) / 2.0,
        omega: base.wheel_radius_m * (right - left) / base.wheel_separation_m,
    }
}

/// Wheel speeds `(left, right)` (rad/s) of body velocities: `ω_{R,L} = (v ± ω b/2) / r`.
pub fn body_to_wheels(base: &BaseConfig, t: BodyTwist) -> (f64, f64) {
    let half = t.omega * base.wheel_separation_m / 2.0;
    (
        (t.v - half) / base.wheel_radius_m,
        (t.v + half) / base.wheel_radius_m,
    )
}

/// Clamps v into [v_min, v_max] and ω into [−ω_max, ω_max], each on its own axis as
/// PAL's `diff_drive_controller` (and the daemon's HAL limiter) do, so a clamped
/// command keeps its other component exactly. Returns the result and whether it
/// clamped.
pub fn clamp_velocity(base: &BaseConfig, t: BodyTwist) -> (BodyTwist, bool) {
    let out = BodyTwist {
        v: t.v.clamp(base.v_min, base.v_max),
        omega: t.omega.clamp(-base.omega_max, base.omega_max),
    };
    (out, out != t)
}

/// Limits the change of the published twist to the base's accelerations
/// (|Δv| ≤ a_max dt, |Δω| ≤ α_max dt per axis).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AccelLimiter {
    last: BodyTwist,
}

impl AccelLimiter {
    /// A limiter at rest.
    pub const fn new() -> Self {
        Self {
            last: BodyTwist { v: 0.0, omega: 0.0 },
        }
    }

    /// The last twist it let out.
    pub const fn last(&self) -> BodyTwist {
        self.last
    }

    /// Forgets the past: the base is assumed at rest (after a stop).
    pub fn reset(&mut self) {
        self.last = BodyTwist::default();
    }

    /// Moves from the last twist toward `target` for `dt` seconds within the limits.
    /// Returns the new twist and whether the limit bit.
    pub fn step(&mut self, base: &BaseConfig, target: BodyTwist, dt: f64) -> (BodyTwist, bool) {
        let dv_max = base.a_max * dt;
        let dw_max = base.alpha_max * dt;
        let dv = (target.v - self.last.v).clamp(-dv_max, dv_max);
        let dw = (target.omega - self.last.omega).clamp(-dw_max, dw_max);
        let limited = dv != target.v - self.last.v || dw != target.omega - self.last.omega;
        self.last = BodyTwist {
            v: self.last.v + dv,
            omega: self.last.omega + dw,
        };
        (self.last, limited)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> BaseConfig {
        BaseConfig::default()
    }

    #[test]
    fn kinematics_match_the_differential_drive_formulas() {
        let b = base();
        // Equal wheels: straight line at r ω.
        let t = wheels_to_body(&b, 2.0, 2.0);
        assert!((t.v - 0.197).abs() < 1e-12 && t.omega == 0.0);
        // Opposite wheels: turn on the spot at 2 r ω / b.
        let t = wheels_to_body(&b, -1.0, 1.0);
        assert!(t.v.abs() < 1e-15);
        assert!((t.omega - 2.0 * 0.0985 / 0.4044).abs() < 1e-12);
        // Round trip.
        let (l, r) = body_to_wheels(
            &b,
            BodyTwist {
                v: 0.3,
                omega: -0.4,
            },
        );
        let back = wheels_to_body(&b, l, r);
        assert!((back.v - 0.3).abs() < 1e-12 && (back.omega + 0.4).abs() < 1e-12);
    }

    #[test]
    fn clamping_works_per_axis() {
        let b = base();
        let (t, c) = clamp_velocity(&b, BodyTwist { v: 2.0, omega: 1.0 });
        assert!(c && t == BodyTwist { v: 1.0, omega: 1.0 });
        let (t, c) = clamp_velocity(
            &b,
            BodyTwist {
                v: -0.4,
                omega: 0.1,
            },
        );
        assert!(
            c && t
                == BodyTwist {
                    v: -0.2,
                    omega: 0.1
                }
        );
        let (t, c) = clamp_velocity(
            &b,
            BodyTwist {
                v: 0.1,
                omega: -2.1,
            },
        );
        assert!(
            c && t
                == BodyTwist {
                    v: 0.1,
                    omega: -1.05
                }
        );
        let inside = BodyTwist { v: 0.5, omega: 1.0 };
        assert_eq!(clamp_velocity(&b, inside), (inside, false));
    }

    #[test]
    fn limiter_ramps_at_the_acceleration_limits() {
        let b = base();
        let mut lim = AccelLimiter::new();
        let target = BodyTwist {
            v: 0.5,
            omega: -0.5,
        };
        let mut steps = 0;
        while lim.last() != target {
            let (t, _) = lim.step(&b, target, 0.02);
            steps += 1;
            assert!(steps < 100);
            assert!(t.v <= 0.5 && t.omega >= -0.5);
        }
        // 0.5 m/s at 0.5 m/s² takes 1 s = 50 steps of 20 ms (float rounding: ±1).
        assert!((49..=51).contains(&steps), "{steps}");
        let (t, limited) = lim.step(&b, BodyTwist::default(), 0.02);
        assert!(limited);
        assert!((t.v - 0.49).abs() < 1e-12 && (t.omega + 0.479).abs() < 1e-12);
    }
}
