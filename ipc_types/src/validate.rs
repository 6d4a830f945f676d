//! Validation of inbound samples (docs/design.md §8): a rejected sample is never used.

use crate::{CommandMode, ObjectSource, PushGoal, RobotSource, WheelCommand};
use crate::{ObjectState, RobotState};

/// Why a sample was rejected. Field names are `'static` so that the real-time thread
/// can build this error without allocating.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// A number is NaN or infinite.
    #[error("field `{field}` is not finite ({value})")]
    NonFinite {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A number lies outside its allowed range.
    #[error("field `{field}` = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// The offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A code field holds no known code.
    #[error("field `{field}` holds unknown code {code}")]
    UnknownCode {
        /// The offending field.
        field: &'static str,
        /// Its value.
        code: u32,
    },
    /// The sample's stamp lies further in the future than allowed.
    #[error("stamp {stamp_ns} ns is {ahead_ns} ns in the future (allowed {max_future_ns} ns)")]
    FromTheFuture {
        /// The sample's stamp.
        stamp_ns: u64,
        /// How far ahead of now it is.
        ahead_ns: u64,
        /// The allowed lead.
        max_future_ns: u64,
    },
    /// The sample is older than allowed.
    #[error("stamp {stamp_ns} ns is {age_ns} ns old (allowed {max_age_ns} ns)")]
    TooOld {
        /// The sample's stamp.
        stamp_ns: u64,
        /// Its age.
        age_ns: u64,
        /// The allowed age.
        max_age_ns: u64,
    },
    /// The sequence number did not increase.
    #[error("sequence number went from {previous} to {got}")]
    SeqNotIncreasing {
        /// The last accepted sequence number.
        previous: u64,
        /// The rejected one.
        got: u64,
    },
    /// The tracker marked the object state invalid.
    #[error("the object state is marked invalid by its source")]
    MarkedInvalid,
    /// Another publisher than the one followed sent the sample (see [`SourceLatch`]).
    #[error("sample from publisher {got:#x} while publisher {followed:#x} is live")]
    OtherPublisher {
        /// The publisher being followed.
        followed: u128,
        /// The one that sent this sample.
        got: u128,
    },
}

/// The time window a sample's stamp must fall into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StampCheck {
    /// The receiver's current time on the same clock, ns.
    pub now_ns: u64,
    /// Oldest acceptable age, ns.
    pub max_age_ns: u64,
    /// How far ahead of `now_ns` a stamp may be (clock offsets between hosts), ns.
    pub max_future_ns: u64,
}

impl StampCheck {
    /// Checks one stamp.
    pub fn check(&self, stamp_ns: u64) -> Result<(), ValidationError> {
        if stamp_ns > self.now_ns {
            let ahead_ns = stamp_ns - self.now_ns;
            if ahead_ns > self.max_future_ns {
                return Err(ValidationError::FromTheFuture {
                    stamp_ns,
                    ahead_ns,
                    max_future_ns: self.max_future_ns,
                });
            }
        } else {
            let age_ns = self.now_ns - stamp_ns;
            if age_ns > self.max_age_ns {
                return Err(ValidationError::TooOld {
                    stamp_ns,
                    age_ns,
                    max_age_ns: self.max_age_ns,
                });
            }
        }
        Ok(())
    }
}

/// Plausibility limits for inbound samples. The defaults are generous bounds for a
/// mobile base in a building: they catch garbage, not merely unusual motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputBounds {
    /// Largest |x|, |y| of any pose, m. Default 1000.
    pub max_abs_position: f64,
    /// Largest |θ| of any pose, rad; headings need not be wrapped. Default 1000.
    pub max_abs_heading: f64,
    /// Largest linear speed of robot or box, m/s. Default 5.
    pub max_speed: f64,
    /// Largest yaw rate of robot or box, rad/s. Default 10.
    pub max_yaw_rate: f64,
    /// Largest wheel angular velocity, rad/s. Default 60.
    pub max_wheel_speed: f64,
    /// Where a goal may put the box centre: x range, m. Default [−50, 50].
    pub goal_x: (f64, f64),
    /// Where a goal may put the box centre: y range, m. Default [−50, 50].
    pub goal_y: (f64, f64),
    /// Largest goal position tolerance, m. Default 1.
    pub max_pos_tolerance: f64,
    /// Largest goal heading tolerance, rad. Default π.
    pub max_yaw_tolerance: f64,
}

impl Default for InputBounds {
    fn default() -> Self {
        Self {
            max_abs_position: 1000.0,
            max_abs_heading: 1000.0,
            max_speed: 5.0,
            max_yaw_rate: 10.0,
            max_wheel_speed: 60.0,
            goal_x: (-50.0, 50.0),
            goal_y: (-50.0, 50.0),
            max_pos_tolerance: 1.0,
            max_yaw_tolerance: core::f64::consts::PI,
        }
    }
}

fn finite(field: &'static str, value: f64) -> Result<(), ValidationError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::NonFinite { field, value })
    }
}

fn within(field: &'static str, value: f64, min: f64, max: f64) -> Result<(), ValidationError> {
    finite(field, value)?;
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ValidationError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

fn symmetric(field: &'static str, value: f64, bound: f64) -> Result<(), ValidationError> {
    within(field, value, -bound, bound)
}

fn code<T>(
    field: &'static str,
    value: u32,
    parse: fn(u32) -> Option<T>,
) -> Result<(), ValidationError> {
    parse(value)
        .map(|_| ())
        .ok_or(ValidationError::UnknownCode { field, code: value })
}

/// Content checks of an inbound payload: finite, in range, known codes. Stamps are
/// checked separately with [`StampCheck`] because only the receiver knows "now", and
/// sequence numbers with [`SeqGuard`] because only it knows the previous one.
pub trait Validate {
    /// Checks the sample's content against `limits`.
    fn validate(&self, limits: &InputBounds) -> Result<(), ValidationError>;

    /// The sample's stamp.
    fn stamp_ns(&self) -> u64;

    /// The sample's sequence number.
    fn seq(&self) -> u64;

    /// Content, stamp and sequence checks together; on success `guard` accepts `seq`.
    fn validate_all(
        &self,
        limits: &InputBounds,
        stamps: &StampCheck,
        guard: &mut SeqGuard,
    ) -> Result<(), ValidationError> {
        self.validate(limits)?;
        stamps.check(self.stamp_ns())?;
        guard.accept(self.seq())
    }
}

impl Validate for RobotState {
    fn validate(&self, l: &InputBounds) -> Result<(), ValidationError> {
        symmetric("pose.x", self.pose.x, l.max_abs_position)?;
        symmetric("pose.y", self.pose.y, l.max_abs_position)?;
        symmetric("pose.theta", self.pose.theta, l.max_abs_heading)?;
        symmetric("v", self.v, l.max_speed)?;
        symmetric("omega", self.omega, l.max_yaw_rate)?;
        symmetric("wheel_left", self.wheel_left, l.max_wheel_speed)?;
        symmetric("wheel_right", self.wheel_right, l.max_wheel_speed)?;
        code("source", self.source, RobotSource::from_code)
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Validate for ObjectState {
    fn validate(&self, l: &InputBounds) -> Result<(), ValidationError> {
        code("source", self.source, ObjectSource::from_code)?;
        if self.valid != 1 {
            return Err(ValidationError::MarkedInvalid);
        }
        symmetric("pose.x", self.pose.x, l.max_abs_position)?;
        symmetric("pose.y", self.pose.y, l.max_abs_position)?;
        symmetric("pose.theta", self.pose.theta, l.max_abs_heading)?;
        symmetric("twist.vx", self.twist.vx, l.max_speed)?;
        symmetric("twist.vy", self.twist.vy, l.max_speed)?;
        symmetric("twist.omega", self.twist.omega, l.max_yaw_rate)
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Validate for PushGoal {
    /// A cancel ([`PushGoal::is_cancel`]) carries no target: only its stamp and
    /// sequence number are checked. A goal must put the box centre inside the
    /// configured workspace, with tolerances in their own units' bounds.
    fn validate(&self, l: &InputBounds) -> Result<(), ValidationError> {
        if self.is_cancel() {
            return Ok(());
        }
        within("pose.x", self.pose.x, l.goal_x.0, l.goal_x.1)?;
        within("pose.y", self.pose.y, l.goal_y.0, l.goal_y.1)?;
        symmetric("pose.theta", self.pose.theta, l.max_abs_heading)?;
        within(
            "pos_tolerance",
            self.pos_tolerance,
            f64::MIN_POSITIVE,
            l.max_pos_tolerance,
        )?;
        within(
            "yaw_tolerance",
            self.yaw_tolerance,
            f64::MIN_POSITIVE,
            l.max_yaw_tolerance,
        )
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Validate for WheelCommand {
    fn validate(&self, l: &InputBounds) -> Result<(), ValidationError> {
        code("mode", self.mode, CommandMode::from_code)?;
        symmetric("left", self.left, l.max_wheel_speed)?;
        symmetric("right", self.right, l.max_wheel_speed)
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn seq(&self) -> u64 {
        self.seq
    }
}

/// Remembers the last accepted sequence number of one stream and rejects any that
/// does not increase (a restarted publisher is detected by the caller, who resets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqGuard {
    last: Option<u64>,
}

impl SeqGuard {
    /// A guard that accepts any first sequence number.
    pub const fn new() -> Self {
        Self { last: None }
    }

    /// The last accepted sequence number.
    pub const fn last(&self) -> Option<u64> {
        self.last
    }

    /// Accepts `seq` if it is larger than the last accepted one.
    pub fn accept(&mut self, seq: u64) -> Result<(), ValidationError> {
        match self.last {
            Some(previous) if seq <= previous => {
                Err(ValidationError::SeqNotIncreasing { previous, got: seq })
            }
            _ => {
                self.last = Some(seq);
                Ok(())
            }
        }
    }

    /// Forgets the stream's history (for a publisher known to have restarted).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// Follows one publisher of a stream that must have exactly one (the daemon's
/// commands to the bridge, the bridge's heartbeat and odometry to the HAL): samples of
/// any other publisher are refused while the followed one is live, so a stray
/// publisher can neither take over nor keep a dead source looking alive. Once the
/// followed publisher has been silent for longer than `live_ns`, the next one to
/// speak is followed, with a fresh [`SeqGuard`] (a restarted source).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SourceLatch {
    followed: Option<u128>,
    guard: SeqGuard,
    heard_ns: u64,
}

impl SourceLatch {
    /// A latch that follows the first publisher it hears.
    pub const fn new() -> Self {
        Self {
            followed: None,
            guard: SeqGuard::new(),
            heard_ns: 0,
        }
    }

    /// The publisher followed, if any yet.
    pub const fn followed(&self) -> Option<u128> {
        self.followed
    }

    /// Accepts a sample numbered `seq` from publisher `origin`, received at `now_ns`
    /// (the receiver's clock): it must come from the followed publisher (or the
    /// followed one must have been silent for more than `live_ns`), with a sequence
    /// number larger than that publisher's last.
    pub fn accept(
        &mut self,
        origin: u128,
        seq: u64,
        now_ns: u64,
        live_ns: u64,
    ) -> Result<(), ValidationError> {
        match self.followed {
            Some(followed) if followed != origin => {
                if now_ns.saturating_sub(self.heard_ns) <= live_ns {
                    return Err(ValidationError::OtherPublisher {
                        followed,
                        got: origin,
                    });
                }
                *self = Self::new();
            }
            _ => {}
        }
        self.guard.accept(seq)?;
        self.followed = Some(origin);
        self.heard_ns = now_ns;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose2;

    #[test]
    fn a_latch_follows_one_publisher_until_it_falls_silent() {
        let mut l = SourceLatch::new();
        assert_eq!(l.accept(7, 1, 100, 50), Ok(()));
        assert_eq!(l.followed(), Some(7));
        // a stray publisher, even with a larger seq, is refused while 7 is live
        assert_eq!(
            l.accept(9, 1_000, 140, 50),
            Err(ValidationError::OtherPublisher {
                followed: 7,
                got: 9
            })
        );
        assert_eq!(l.accept(7, 2, 145, 50), Ok(()));
        assert!(matches!(
            l.accept(7, 2, 150, 50),
            Err(ValidationError::SeqNotIncreasing { .. })
        ));
        // refused samples do not keep the followed publisher alive
        assert!(l.accept(9, 5, 190, 50).is_err());
        // 7 silent for more than 50: the next publisher is followed, seq afresh
        assert_eq!(l.accept(9, 1, 196, 50), Ok(()));
        assert_eq!(l.followed(), Some(9));
        assert!(l.accept(7, 3, 197, 50).is_err());
    }

    fn robot() -> RobotState {
        RobotState {
            stamp_ns: 1_000,
            seq: 1,
            pose: Pose2::new(1.0, 2.0, 0.5),
            v: 0.3,
            source: RobotSource::MotionCapture.code(),
            ..Default::default()
        }
    }

    #[test]
    fn good_samples_pass() {
        assert_eq!(robot().validate(&InputBounds::default()), Ok(()));
        let goal = PushGoal {
            pos_tolerance: 0.05,
            yaw_tolerance: 0.08,
            ..Default::default()
        };
        assert_eq!(goal.validate(&InputBounds::default()), Ok(()));
    }

    #[test]
    fn non_finite_and_out_of_range_are_named() {
        let mut r = robot();
        r.pose.y = f64::NAN;
        assert!(matches!(
            r.validate(&InputBounds::default()),
            Err(ValidationError::NonFinite {
                field: "pose.y",
                ..
            })
        ));
        let mut r = robot();
        r.v = 40.0;
        let e = r.validate(&InputBounds::default()).unwrap_err();
        assert!(e.to_string().contains("`v` = 40"), "{e}");
        let mut r = robot();
        r.source = 77;
        assert_eq!(
            r.validate(&InputBounds::default()),
            Err(ValidationError::UnknownCode {
                field: "source",
                code: 77
            })
        );
    }

    #[test]
    fn invalid_object_and_zero_tolerance_are_rejected() {
        let o = ObjectState {
            source: ObjectSource::Vision.code(),
            valid: 0,
            ..Default::default()
        };
        assert_eq!(
            o.validate(&InputBounds::default()),
            Err(ValidationError::MarkedInvalid)
        );
        let g = PushGoal::default();
        assert!(g.validate(&InputBounds::default()).is_err());
    }

    #[test]
    fn goals_must_lie_in_the_workspace_with_tolerances_in_their_units_bounds() {
        let l = InputBounds {
            goal_x: (-1.0, 4.0),
            goal_y: (-2.0, 2.0),
            max_pos_tolerance: 0.5,
            max_yaw_tolerance: 0.3,
            ..InputBounds::default()
        };
        let ok = PushGoal {
            id: 3,
            pose: Pose2::new(3.9, -1.9, 0.0),
            pos_tolerance: 0.5,
            yaw_tolerance: 0.3,
            ..Default::default()
        };
        assert_eq!(ok.validate(&l), Ok(()));
        let out = |f: fn(&mut PushGoal)| {
            let mut g = ok;
            f(&mut g);
            g.validate(&l).unwrap_err()
        };
        let field = |e: ValidationError| match e {
            ValidationError::OutOfRange { field, .. } => field,
            e => panic!("{e}"),
        };
        assert_eq!(field(out(|g| g.pose.x = 4.01)), "pose.x");
        assert_eq!(field(out(|g| g.pose.x = -1.5)), "pose.x");
        assert_eq!(field(out(|g| g.pose.y = 2.5)), "pose.y");
        // 0.4 is a fine position tolerance in metres but too loose a heading one
        assert_eq!(field(out(|g| g.yaw_tolerance = 0.4)), "yaw_tolerance");
        assert_eq!(field(out(|g| g.pos_tolerance = 0.6)), "pos_tolerance");
        assert!(matches!(
            out(|g| g.pose.x = f64::NAN),
            ValidationError::NonFinite {
                field: "pose.x",
                ..
            }
        ));
    }

    #[test]
    fn a_cancel_needs_no_target() {
        let c = PushGoal::cancel(5, 6);
        assert!(c.is_cancel());
        assert_eq!((c.stamp_ns, c.seq), (5, 6));
        let garbage = PushGoal {
            pose: Pose2::new(f64::NAN, 1e300, -1e300),
            pos_tolerance: -1.0,
            ..c
        };
        assert_eq!(garbage.validate(&InputBounds::default()), Ok(()));
        assert!(!PushGoal { id: 1, ..c }.is_cancel());
    }

    #[test]
    fn wheel_command_checks_mode_and_speed() {
        let mut c = WheelCommand {
            left: 1.0,
            right: -1.0,
            ..Default::default()
        };
        assert_eq!(c.validate(&InputBounds::default()), Ok(()));
        c.right = f64::INFINITY;
        assert!(c.validate(&InputBounds::default()).is_err());
        c.right = 0.0;
        c.mode = 9;
        assert!(c.validate(&InputBounds::default()).is_err());
    }

    #[test]
    fn stamps_too_old_or_from_the_future_are_rejected() {
        let check = StampCheck {
            now_ns: 10_000,
            max_age_ns: 1_000,
            max_future_ns: 100,
        };
        assert_eq!(check.check(9_500), Ok(()));
        assert_eq!(check.check(10_050), Ok(()));
        assert!(matches!(
            check.check(8_000),
            Err(ValidationError::TooOld { age_ns: 2_000, .. })
        ));
        assert!(matches!(
            check.check(10_500),
            Err(ValidationError::FromTheFuture { ahead_ns: 500, .. })
        ));
    }

    #[test]
    fn sequence_numbers_must_increase() {
        let mut g = SeqGuard::new();
        assert_eq!(g.accept(5), Ok(()));
        assert_eq!(g.accept(6), Ok(()));
        assert_eq!(
            g.accept(6),
            Err(ValidationError::SeqNotIncreasing {
                previous: 6,
                got: 6
            })
        );
        assert!(g.accept(2).is_err());
        assert_eq!(g.last(), Some(6));
        g.reset();
        assert_eq!(g.accept(2), Ok(()));
    }

    #[test]
    fn validate_all_does_not_advance_the_guard_on_failure() {
        let mut g = SeqGuard::new();
        let stamps = StampCheck {
            now_ns: 1_000,
            max_age_ns: 500,
            max_future_ns: 0,
        };
        let mut r = robot();
        r.v = f64::NAN;
        assert!(
            r.validate_all(&InputBounds::default(), &stamps, &mut g)
                .is_err()
        );
        assert_eq!(g.last(), None);
        let r = robot();
        assert_eq!(
            r.validate_all(&InputBounds::default(), &stamps, &mut g),
            Ok(())
        );
        assert_eq!(g.last(), Some(1));
    }
}
