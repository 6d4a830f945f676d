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
    /// Largest goal tolerance, m or rad. Default 10.
    pub max_tolerance: f64,
}

impl Default for InputBounds {
    fn default() -> Self {
        Self {
            max_abs_position: 1000.0,
            max_abs_heading: 1000.0,
            max_speed: 5.0,
            max_yaw_rate: 10.0,
            max_wheel_speed: 60.0,
            max_tolerance: 10.0,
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
    fn validate(&self, l: &InputBounds) -> Result<(), ValidationError> {
        symmetric("pose.x", self.pose.x, l.max_abs_position)?;
        symmetric("pose.y", self.pose.y, l.max_abs_position)?;
        symmetric("pose.theta", self.pose.theta, l.max_abs_heading)?;
        within(
            "pos_tolerance",
            self.pos_tolerance,
            f64::MIN_POSITIVE,
            l.max_tolerance,
        )?;
        within(
            "yaw_tolerance",
            self.yaw_tolerance,
            f64::MIN_POSITIVE,
            l.max_tolerance,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose2;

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
        assert!(r.validate_all(&InputBounds::default(), &stamps, &mut g).is_err());
        assert_eq!(g.last(), None);
        let r = robot();
        assert_eq!(r.validate_all(&InputBounds::default(), &stamps, &mut g), Ok(()));
        assert_eq!(g.last(), Some(1));
    }
}
