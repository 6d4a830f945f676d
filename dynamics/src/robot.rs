//! The simulated base: a kinematic differential-drive cylinder (docs/design.md §4,
//! "Simulator truth").
//!
//! The wheel-speed targets become body targets (v*, ω*) through
//! [`RobotParams::body_from_wheels`]; the body velocities follow them with a first-order
//! lag of time constant τ_w and the acceleration limits, with the acceleration held
//! constant over a step:
//!
//! ```text
//!   a = clamp((v* − v)(1 − e^{−dt/τ_w}) / dt, ±a_max),   α likewise with α_max.
//! ```
//!
//! Without the clamp this reproduces the exact lag response at the step ends. Inside
//! the step v(τ) = v + aτ and ω(τ) = ω + ατ, so θ(τ) = θ + ω̄τ with the mean yaw rate
//! ω̄ = ω + ατ/2, and the centre moves on the exact arc of a unicycle with the mean
//! velocities v̄ = v + aτ/2, ω̄:
//!
//! ```text
//!   x(τ) = x + v̄/ω̄ (sin θ(τ) − sin θ) = x + v̄ τ sinc(ω̄τ/2) cos(θ + ω̄τ/2),
//!   y(τ) = y − v̄/ω̄ (cos θ(τ) − cos θ) = y + v̄ τ sinc(ω̄τ/2) sin(θ + ω̄τ/2),
//! ```
//!
//! whose second form has no singularity at ω̄ = 0. The v/ω limits of [`RobotParams`]
//! are not applied here: clamping commands is the HAL's job, the World is physics.

use crate::contact::RobotMotion;
use crate::params::RobotParams;
use crate::world::trig::sin_cos;

/// The base's kinematic state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotKinematics {
    /// Pose [x, y, θ], world frame.
    pub pose: [f64; 3],
    /// Forward velocity, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
}

/// The base's motion over one step: start state and the constant accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotStep {
    /// The state at the start of the step.
    pub start: RobotKinematics,
    /// Forward acceleration over the step, m/s².
    pub a: f64,
    /// Yaw acceleration over the step, rad/s².
    pub alpha: f64,
}

impl RobotStep {
    /// The kinematic state at time `tau` into the step.
    #[inline]
    pub fn at(&self, tau: f64) -> RobotKinematics {
        self.eval(tau).0
    }

    /// The centre's position, velocity and acceleration at time `tau` into the step.
    #[inline]
    pub fn motion(&self, tau: f64) -> RobotMotion<f64> {
        self.motion_and_state(tau).0
    }

    /// [`RobotStep::motion`] and [`RobotStep::at`] from one evaluation.
    #[inline]
    pub fn motion_and_state(&self, tau: f64) -> (RobotMotion<f64>, RobotKinematics) {
        self.motion_state_from(tau, sin_cos(self.heading(tau)))
    }

    /// [`RobotStep::motion_and_state`] with `sc` = (sin θ(τ), cos θ(τ)) supplied by the
    /// caller (for instance carried from the last step, or rotated from the start
    /// heading by `world::trig::rotate`).
    #[inline]
    pub fn motion_state_from(
        &self,
        tau: f64,
        (st, ct): (f64, f64),
    ) -> (RobotMotion<f64>, RobotKinematics) {
        let k = self.eval_with(tau, st, ct);
        (self.motion_from(&k, st, ct), k)
    }

    /// The motion at `tau` with `sc` = (sin θ(τ), cos θ(τ)) supplied by the caller; at
    /// τ = 0 that is the start heading's, exactly.
    #[inline]
    pub fn motion_sc(&self, tau: f64, sc: (f64, f64)) -> RobotMotion<f64> {
        self.motion_state_from(tau, sc).0
    }

    /// The heading θ(τ) at `tau` into the step.
    #[inline]
    pub fn heading(&self, tau: f64) -> f64 {
        self.start.pose[2] + (self.start.omega + 0.5 * self.alpha * tau) * tau
    }

    #[inline(always)]
    fn motion_from(&self, k: &RobotKinematics, st: f64, ct: f64) -> RobotMotion<f64> {
        let vw = k.v * k.omega;
        RobotMotion {
            pos: [k.pose[0], k.pose[1]],
            vel: [k.v * ct, k.v * st],
            acc: [self.a * ct - vw * st, self.a * st + vw * ct],
        }
    }

    /// The state at `tau` with sin θ(τ), cos θ(τ). One sin_cos for the usual small
    /// turn per step: the chord's direction θ + Δ/2 = θ(τ) − Δ/2 is rotated back from
    /// θ(τ) with the series of sin and cos of Δ/2.
    #[inline]
    fn eval(&self, tau: f64) -> (RobotKinematics, f64, f64) {
        let (st, ct) = sin_cos(self.heading(tau));
        (self.eval_with(tau, st, ct), st, ct)
    }

    /// [`RobotStep::eval`]'s state with (sin θ(τ), cos θ(τ)) given.
    #[inline(always)]
    fn eval_with(&self, tau: f64, st: f64, ct: f64) -> RobotKinematics {
        let s = &self.start;
        let v_mean = s.v + 0.5 * self.a * tau;
        let delta = (s.omega + 0.5 * self.alpha * tau) * tau;
        let theta = s.pose[2] + delta;
        let u = 0.5 * delta;
        let (su, cu, sinc_u) = if u.abs() < 0.025 {
            // truncation below u⁹/9! < 1e-20 (sin), u¹⁰/10! < 3e-23 (cos)
            let u2 = u * u;
            // multiplications by the reciprocals: a division by a constant that is not
            // a power of two stays a division, and the divider is this step's
            // bottleneck (the friction's square roots and divisions queue there too)
            let sinc_u =
                1.0 - u2 * (1.0 / 6.0) * (1.0 - u2 * (1.0 / 20.0) * (1.0 - u2 * (1.0 / 42.0)));
            let cu = 1.0
                - u2 * 0.5
                    * (1.0
                        - u2 * (1.0 / 12.0)
                            * (1.0 - u2 * (1.0 / 30.0) * (1.0 - u2 * (1.0 / 56.0))));
            (u * sinc_u, cu, sinc_u)
        } else {
            let (su, cu) = sin_cos(u);
            (su, cu, su / u)
        };
        let chord = v_mean * tau * sinc_u;
        let (sm, cm) = (st * cu - ct * su, ct * cu + st * su);
        RobotKinematics {
            pose: [s.pose[0] + chord * cm, s.pose[1] + chord * sm, theta],
            v: s.v + self.a * tau,
            omega: s.omega + self.alpha * tau,
        }
    }
}

/// The simulated base: kinematic state, wheel-speed targets and the lag model.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    params: RobotParams,
    state: RobotKinematics,
    target: (f64, f64),
    wheel_target: (f64, f64),
    /// (1 − e^{−dt/τ_w}) / dt: the lag's step gain over dt, so that a step multiplies.
    rate: f64,
    dt: f64,
}

impl Robot {
    /// A base at rest at `pose`, stepped by `dt`. The caller validates the parameters.
    pub fn new(params: RobotParams, pose: [f64; 3], dt: f64) -> Self {
        let gain = if params.wheel_lag > 0.0 {
            -(-dt / params.wheel_lag).exp_m1()
        } else {
            1.0
        };
        Self {
            params,
            state: RobotKinematics {
                pose,
                v: 0.0,
                omega: 0.0,
            },
            target: (0.0, 0.0),
            wheel_target: (0.0, 0.0),
            rate: gain / dt,
            dt,
        }
    }

    /// Sets the wheel angular velocity targets (left, right), rad/s.
    pub fn set_wheel_command(&mut self, left: f64, right: f64) {
        self.wheel_target = (left, right);
        self.target = self.params.body_from_wheels(left, right);
    }

    /// Sets body velocity targets (v, ω), turned into wheel targets.
    pub fn set_body_command(&mut self, v: f64, omega: f64) {
        let (l, r) = self.params.wheels_from_body(v, omega);
        self.set_wheel_command(l, r);
    }

    /// The wheel targets (left, right), rad/s.
    pub fn wheel_command(&self) -> (f64, f64) {
        self.wheel_target
    }

    /// The motion over the next step under the current targets.
    #[inline]
    pub fn plan(&self) -> RobotStep {
        let p = &self.params;
        let s = self.state;
        let a = ((self.target.0 - s.v) * self.rate).clamp(-p.a_max, p.a_max);
        let alpha = ((self.target.1 - s.omega) * self.rate).clamp(-p.alpha_max, p.alpha_max);
        RobotStep { start: s, a, alpha }
    }

    /// Moves to the end of the step `step` (from [`Robot::plan`]).
    #[inline]
    pub fn finish(&mut self, step: &RobotStep) {
        self.state = step.at(self.dt);
    }

    /// Moves to `end`, which must be `step.at(dt)` of the planned step (saves
    /// re-evaluating it when the caller has it already).
    #[inline]
    pub fn finish_at(&mut self, end: RobotKinematics) {
        self.state = end;
    }

    /// The kinematic state.
    pub fn state(&self) -> RobotKinematics {
        self.state
    }

    /// The actual wheel angular velocities (left, right), rad/s.
    pub fn wheel_speeds(&self) -> (f64, f64) {
        self.params.wheels_from_body(self.state.v, self.state.omega)
    }

    /// The parameters.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free_params() -> RobotParams {
        RobotParams {
            a_max: 1e9,
            alpha_max: 1e9,
            ..RobotParams::pmb2()
        }
    }

    #[test]
    fn unlimited_lag_matches_the_exponential_response() {
        let dt = 0.001;
        let mut r = Robot::new(free_params(), [0.0; 3], dt);
        r.set_body_command(0.3, 0.5);
        for _ in 0..100 {
            let s = r.plan();
            r.finish(&s);
        }
        let f = 1.0 - (-0.1_f64 / 0.05).exp();
        assert!((r.state().v - 0.3 * f).abs() < 1e-12, "{:?}", r.state());
        assert!((r.state().omega - 0.5 * f).abs() < 1e-12);
    }

    #[test]
    fn acceleration_limit_gives_a_ramp() {
        let dt = 0.001;
        let mut r = Robot::new(RobotParams::pmb2(), [0.0; 3], dt);
        r.set_body_command(1.0, 0.0);
        for _ in 0..200 {
            let s = r.plan();
            r.finish(&s);
        }
        // 0.5 m/s² for 0.2 s: v = 0.1, x = a t²/2 = 0.01
        assert!((r.state().v - 0.1).abs() < 1e-12);
        assert!((r.state().pose[0] - 0.01).abs() < 1e-12);
    }

    /// Constant v and ω: the centre stays on the circle of radius v/ω, exactly.
    #[test]
    fn constant_turn_follows_the_exact_circle() {
        let step = RobotStep {
            start: RobotKinematics {
                pose: [0.0, 0.0, 0.3],
                v: 0.4,
                omega: 0.8,
            },
            a: 0.0,
            alpha: 0.0,
        };
        let radius = 0.5;
        let centre = [-radius * 0.3_f64.sin(), radius * 0.3_f64.cos()];
        for tau in [0.0, 0.01, 1.0, 3.0] {
            let k = step.at(tau);
            let d = (k.pose[0] - centre[0]).hypot(k.pose[1] - centre[1]);
            assert!((d - radius).abs() < 1e-14, "{tau}: {d}");
            assert!((k.pose[2] - (0.3 + 0.8 * tau)).abs() < 1e-14);
        }
    }

    /// The series branch for small turns and the sin_cos branch agree where they meet.
    #[test]
    fn small_and_large_turns_agree_at_the_switch() {
        let mk = |omega: f64| RobotStep {
            start: RobotKinematics {
                pose: [0.1, 0.2, 2.9],
                v: 0.5,
                omega,
            },
            a: 0.0,
            alpha: 0.0,
        };
        let (a, b) = (
            mk(0.05 * (1.0 - 1e-12)).at(1.0),
            mk(0.05 * (1.0 + 1e-12)).at(1.0),
        );
        for i in 0..3 {
            assert!((a.pose[i] - b.pose[i]).abs() < 1e-13, "{a:?} {b:?}");
        }
        let m = mk(0.05).motion(1.0);
        assert!((m.vel[0] - 0.5 * 2.95_f64.cos()).abs() < 1e-15);
    }

    /// Position, velocity and acceleration of the step's motion are consistent: the
    /// velocity is the derivative of the position (up to the arc's O(dt²) approximation).
    #[test]
    fn motion_is_consistent_with_finite_differences() {
        let step = RobotStep {
            start: RobotKinematics {
                pose: [0.2, -0.1, 0.7],
                v: 0.3,
                omega: -0.4,
            },
            a: 0.2,
            alpha: 0.5,
        };
        let (tau, e) = (0.0005, 1e-6);
        let (p, m) = (step.motion(tau + e).pos, step.motion(tau - e).pos);
        let vel = step.motion(tau).vel;
        for i in 0..2 {
            assert!(((p[i] - m[i]) / (2.0 * e) - vel[i]).abs() < 1e-6);
        }
    }
}
