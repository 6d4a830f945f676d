//! The simulated base's command rules: validate every command, hold the last good one
//! for a while when no good one follows, then brake to rest within the acceleration
//! limits.
//!
//! The rules are those of PAL's base controller: a command lives until its timeout
//! (0.25 s on the PMB2), after which the base stops, and it never exceeds its own
//! velocity limits (a command beyond them is saturated, not refused). Commands that
//! are not numbers, absurd (|wheel speed| beyond [`InputBounds::max_wheel_speed`]), carry an
//! unknown mode or a sequence number that does not increase are refused and counted.

use basepush_dynamics::RobotParams;
use basepush_ipc_types::{
    CommandMode, InputBounds, SeqGuard, Validate, ValidationError, WheelCommand,
};

use crate::limits::{ClampFlags, clamp_wheel_speeds};

/// What the simulated base is doing with its commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BaseMode {
    /// No command accepted yet: at rest.
    #[default]
    Rest,
    /// Tracking a fresh command.
    Drive,
    /// Tracking a command that is older than the expected command period (late).
    Hold,
    /// The last good command timed out: braking to rest within the limits.
    Brake,
    /// A stop command: braking to rest within the limits.
    Stop,
}

impl BaseMode {
    /// Lower-case name for logs and summaries.
    pub const fn as_str(self) -> &'static str {
        match self {
            BaseMode::Rest => "rest",
            BaseMode::Drive => "drive",
            BaseMode::Hold => "hold",
            BaseMode::Brake => "brake",
            BaseMode::Stop => "stop",
        }
    }
}

/// The timing of the rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRules {
    /// How long the last good command is held when no good one follows, ns
    /// (then the base brakes). Default 0.25 s, the PMB2 controller's command timeout.
    pub hold_ns: u64,
    /// A command older than this counts as late (once per command), ns. Default 1.5
    /// control periods.
    pub late_ns: u64,
    /// What counts as absurd.
    pub limits: InputBounds,
}

/// What happened to one submitted command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Taken; the flags say which velocity limits saturated it.
    Accepted(ClampFlags),
    /// Refused; the base goes on with its previous command (hold, then brake).
    Rejected(ValidationError),
}

/// Counters of the command stream since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CommandCounters {
    /// Commands submitted.
    pub received: u64,
    /// Commands accepted.
    pub accepted: u64,
    /// Commands rejected, all reasons.
    pub rejected: u64,
    /// … of which a field was NaN or infinite.
    pub rejected_non_finite: u64,
    /// … of which a wheel speed was absurd.
    pub rejected_out_of_range: u64,
    /// … of which the mode code was unknown.
    pub rejected_unknown_mode: u64,
    /// … of which the sequence number did not increase.
    pub rejected_seq: u64,
    /// Accepted commands saturated at the velocity limits.
    pub clamped: u64,
    /// Commands that became late (no good successor within `late_ns`).
    pub late: u64,
    /// Times the base started braking because its command timed out.
    pub timeouts: u64,
    /// Stop commands accepted.
    pub stops: u64,
}

#[derive(Debug, Clone, Copy)]
struct Good {
    left: f64,
    right: f64,
    stop: bool,
    accepted_ns: u64,
}

/// The rules applied to one command stream.
#[derive(Debug, Clone)]
pub(crate) struct Gate {
    robot: RobotParams,
    rules: CommandRules,
    guard: SeqGuard,
    good: Option<Good>,
    late_counted: bool,
    braking: Option<(f64, f64)>,
    in_force: (f64, f64),
    mode: BaseMode,
    counters: CommandCounters,
    last_rejection: Option<ValidationError>,
}

impl Gate {
    pub(crate) fn new(robot: RobotParams, rules: CommandRules) -> Self {
        Self {
            robot,
            rules,
            guard: SeqGuard::new(),
            good: None,
            late_counted: false,
            braking: None,
            in_force: (0.0, 0.0),
            mode: BaseMode::Rest,
            counters: CommandCounters::default(),
            last_rejection: None,
        }
    }

    /// Judges `cmd`, received at `now_ns`.
    pub(crate) fn submit(&mut self, cmd: &WheelCommand, now_ns: u64) -> Verdict {
        self.counters.received += 1;
        let checked = cmd
            .validate(&self.rules.limits)
            .and_then(|()| self.guard.accept(cmd.seq));
        if let Err(e) = checked {
            self.counters.rejected += 1;
            match e {
                ValidationError::NonFinite { .. } => self.counters.rejected_non_finite += 1,
                ValidationError::OutOfRange { .. } => self.counters.rejected_out_of_range += 1,
                ValidationError::UnknownCode { .. } => self.counters.rejected_unknown_mode += 1,
                ValidationError::SeqNotIncreasing { .. } => self.counters.rejected_seq += 1,
                _ => {}
            }
            self.last_rejection = Some(e);
            return Verdict::Rejected(e);
        }
        self.counters.accepted += 1;
        self.late_counted = false;
        let stop = cmd.mode == CommandMode::Stop.code();
        let (left, right, flags) = if stop {
            self.counters.stops += 1;
            (0.0, 0.0, ClampFlags::default())
        } else {
            self.braking = None;
            clamp_wheel_speeds(&self.robot, cmd.left, cmd.right)
        };
        self.counters.clamped += u64::from(flags.any());
        self.good = Some(Good {
            left,
            right,
            stop,
            accepted_ns: now_ns,
        });
        Verdict::Accepted(flags)
    }

    /// Forgets the sequence history (the command publisher restarted).
    pub(crate) fn reset_sequence(&mut self) {
        self.guard.reset();
    }

    /// The wheel targets for the step of length `dt` (s) starting at `now_ns`.
    pub(crate) fn setpoint(&mut self, now_ns: u64, dt: f64) -> (f64, f64) {
        let Some(g) = self.good else {
            self.mode = BaseMode::Rest;
            return (0.0, 0.0);
        };
        let age = now_ns.saturating_sub(g.accepted_ns);
        if age > self.rules.late_ns && !self.late_counted {
            self.late_counted = true;
            self.counters.late += 1;
        }
        if !g.stop && age <= self.rules.hold_ns {
            self.mode = if age > self.rules.late_ns {
                BaseMode::Hold
            } else {
                BaseMode::Drive
            };
            self.in_force = self.robot.body_from_wheels(g.left, g.right);
            return (g.left, g.right);
        }
        if self.braking.is_none() && !g.stop {
            self.counters.timeouts += 1;
        }
        self.mode = if g.stop {
            BaseMode::Stop
        } else {
            BaseMode::Brake
        };
        let (v, w) = self.braking.unwrap_or(self.in_force);
        let dv = self.robot.a_max * dt;
        let dw = self.robot.alpha_max * dt;
        let v = v - v.clamp(-dv, dv);
        let w = w - w.clamp(-dw, dw);
        self.braking = Some((v, w));
        self.in_force = (v, w);
        self.robot.wheels_from_body(v, w)
    }

    pub(crate) fn mode(&self) -> BaseMode {
        self.mode
    }

    pub(crate) fn counters(&self) -> CommandCounters {
        self.counters
    }

    pub(crate) fn last_rejection(&self) -> Option<ValidationError> {
        self.last_rejection
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn gate() -> Gate {
        Gate::new(
            RobotParams::pmb2(),
            CommandRules {
                hold_ns: 250 * MS,
                late_ns: 150 * MS,
                limits: InputBounds::default(),
            },
        )
    }

    fn cmd(seq: u64, v: f64, omega: f64) -> WheelCommand {
        let (left, right) = RobotParams::pmb2().wheels_from_body(v, omega);
        WheelCommand {
            stamp_ns: seq * 100 * MS,
            seq,
            left,
            right,
            mode: CommandMode::Drive.code(),
            reserved: 0,
        }
    }

    #[test]
    fn bad_commands_are_rejected_and_counted_by_reason() {
        let mut g = gate();
        assert!(matches!(g.submit(&cmd(5, 0.2, 0.0), 0), Verdict::Accepted(f) if !f.any()));
        let mut nan = cmd(6, 0.2, 0.0);
        nan.left = f64::NAN;
        assert!(matches!(
            g.submit(&nan, 0),
            Verdict::Rejected(ValidationError::NonFinite { .. })
        ));
        let mut absurd = cmd(7, 0.2, 0.0);
        absurd.right = 1e4;
        assert!(matches!(
            g.submit(&absurd, 0),
            Verdict::Rejected(ValidationError::OutOfRange { .. })
        ));
        assert!(matches!(
            g.submit(&cmd(3, 0.2, 0.0), 0),
            Verdict::Rejected(ValidationError::SeqNotIncreasing {
                previous: 5,
                got: 3
            })
        ));
        let mut mode = cmd(8, 0.0, 0.0);
        mode.mode = 42;
        assert!(matches!(
            g.submit(&mode, 0),
            Verdict::Rejected(ValidationError::UnknownCode { .. })
        ));
        let c = g.counters();
        assert_eq!((c.received, c.accepted, c.rejected), (5, 1, 4));
        assert_eq!(
            (
                c.rejected_non_finite,
                c.rejected_out_of_range,
                c.rejected_seq,
                c.rejected_unknown_mode
            ),
            (1, 1, 1, 1)
        );
        // Too fast for the base but not absurd: saturated, not refused.
        assert!(matches!(g.submit(&cmd(9, 2.0, 0.0), 0), Verdict::Accepted(f) if f.velocity));
        assert_eq!(g.counters().clamped, 1);
    }

    #[test]
    fn holds_for_the_timeout_then_brakes_within_the_limits() {
        let p = RobotParams::pmb2();
        let mut g = gate();
        let c = cmd(0, 0.4, 0.3);
        g.submit(&c, 0);
        let dt = 0.001;
        let mut t = 0;
        // Held, bit for bit, until 250 ms after acceptance.
        while t <= 250 * MS {
            assert_eq!(g.setpoint(t, dt), (c.left, c.right));
            assert!(matches!(g.mode(), BaseMode::Drive | BaseMode::Hold));
            t += MS;
        }
        assert_eq!(g.counters().late, 1);
        // Then braking: each step at most a_max dt and alpha_max dt slower, to rest.
        let mut prev = (0.4, 0.3);
        let mut steps = 0;
        loop {
            let (l, r) = g.setpoint(t, dt);
            assert_eq!(g.mode(), BaseMode::Brake);
            let (v, w) = p.body_from_wheels(l, r);
            assert!(prev.0 - v <= p.a_max * dt + 1e-12 && v <= prev.0 && v >= 0.0);
            assert!(prev.1 - w <= p.alpha_max * dt + 1e-12 && w <= prev.1 && w >= 0.0);
            prev = (v, w);
            steps += 1;
            t += MS;
            if v.abs() < 1e-12 && w.abs() < 1e-12 {
                break;
            }
            assert!(steps < 10_000);
        }
        // 0.4 m/s at 0.5 m/s² takes 0.8 s.
        assert!((799..=801).contains(&steps), "{steps}");
        assert_eq!(g.counters().timeouts, 1);
        // A good command ends the braking at once.
        let c2 = cmd(1, 0.1, 0.0);
        g.submit(&c2, t);
        assert_eq!(g.setpoint(t, dt), (c2.left, c2.right));
        assert_eq!(g.mode(), BaseMode::Drive);
    }

    #[test]
    fn stop_brakes_from_the_command_in_force() {
        let p = RobotParams::pmb2();
        let mut g = gate();
        g.submit(&cmd(0, 0.2, 0.0), 0);
        g.setpoint(0, 0.001);
        let mut stop = cmd(1, 0.0, 0.0);
        stop.mode = CommandMode::Stop.code();
        g.submit(&stop, MS);
        let (l, r) = g.setpoint(MS, 0.001);
        assert_eq!(g.mode(), BaseMode::Stop);
        let (v, _) = p.body_from_wheels(l, r);
        assert!((v - (0.2 - 0.0005)).abs() < 1e-12, "{v}");
        assert_eq!(g.counters().stops, 1);
        assert_eq!(g.counters().timeouts, 0);
    }

    #[test]
    fn at_rest_before_any_command() {
        let mut g = gate();
        assert_eq!(g.setpoint(0, 0.001), (0.0, 0.0));
        assert_eq!(g.mode(), BaseMode::Rest);
    }
}
