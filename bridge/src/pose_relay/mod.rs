//! The pose relay's transport-independent part: a pose message from ROS (1 or 2) —
//! `geometry_msgs/PoseStamped` or `nav_msgs/Odometry` of the box, or of the robot from
//! motion capture — becomes an [`ObjectState`] or a [`RobotState`].
//!
//! Per message, in this order:
//! 1. **frame check**: `header.frame_id` must name the configured world frame (a
//!    leading `/` is ignored, as tf does); a message in another frame is rejected,
//!    counted, and [`RelayOutcome::first_of_its_kind`] says when to log it (once);
//! 2. **stamp mapping** onto `CLOCK_MONOTONIC` with the bridge's [`ClockMap`];
//! 3. **velocity**: the message's own twist when it carries one (Odometry: twist in the
//!    child frame, rotated into the world frame here), otherwise the least-squares fit
//!    of [`filter`] over the last poses; no sample leaves until the fit has two poses;
//! 4. **validation** with the daemon's own limits (finite, in range), so garbage is
//!    dropped here and counted, not forwarded.
//!
//! The ROS side ([`ros1`], [`ros2`]) only copies a message's fields into a
//! [`PoseInput`] in the link's thread and hands it over; [`publish`] relays and
//! publishes it in the bridge loop; everything that decides lives here and is tested
//! without ROS.

/// A [`PoseInput`] from a ROS message's parts, for any message types with
/// `geometry_msgs/Pose`'s field names (rosrust's ROS 1 types and the ROS 2 serde types
/// alike): `pose_input!(stamp_ns, header.frame_id, pose, mono_rx, real_rx, body_twist)`.
macro_rules! pose_input {
    ($stamp:expr, $frame:expr, $pose:expr, $mono:expr, $real:expr, $twist:expr) => {{
        let p = &$pose;
        $crate::pose_relay::PoseInput {
            stamp_ns: $stamp,
            mono_rx: $mono,
            real_rx: $real,
            frame_id: $frame.clone(),
            x: p.position.x,
            y: p.position.y,
            q: [
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ],
            body_twist: $twist,
        }
    }};
}
pub mod config;
pub mod filter;
pub mod publish;
pub mod ros1;
pub mod ros2;

use crate::clock_map::ClockMap;
use crate::odometry::yaw;
use basepush_ipc_types::{
    InputBounds, ObjectSource, ObjectState, Pose2, RobotSource, RobotState, Twist2, Validate,
    ValidationError,
};
use filter::{FilterError, Velocity, VelocityFilter};
use std::sync::mpsc::SyncSender;

/// Which relayed stream a message belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The box.
    Object,
    /// The robot (motion capture).
    Robot,
}

/// The hand-over from the ROS callbacks to the bridge loop.
pub type RelayTx = SyncSender<(Stream, PoseInput)>;

/// Capacity of the hand-over (≈ 1 s at 60 Hz).
pub const RELAY_QUEUE: usize = 64;

/// A pose message's fields, copied out in the transport's callback.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseInput {
    /// `header.stamp`, ns on the publisher's clock (ROS 1: since the epoch); 0: unset.
    pub stamp_ns: u64,
    /// `CLOCK_MONOTONIC` at receipt, ns.
    pub mono_rx: u64,
    /// `CLOCK_REALTIME` at receipt, ns (read right beside `mono_rx`).
    pub real_rx: u64,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Orientation quaternion (x, y, z, w).
    pub q: [f64; 4],
    /// Odometry only: the twist in the child (body) frame — linear x, y (m/s) and
    /// angular z (rad/s).
    pub body_twist: Option<[f64; 3]>,
}

/// What the relay is for.
#[derive(Debug, Clone, PartialEq)]
pub struct RelaySettings {
    /// The world frame poses must be given in (e.g. `map`, `world`, `mocap`).
    pub frame: String,
    /// Window of the velocity fit, s.
    pub window_s: f64,
    /// Most poses in the fit.
    pub max_samples: usize,
    /// Whether an Odometry's own twist is used (else the fit, as for PoseStamped).
    pub use_message_twist: bool,
}

/// Why a message was not relayed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RelayError {
    /// The message is in another frame.
    #[error("frame `{got}` is not the configured world frame `{expected}`")]
    WrongFrame {
        /// `header.frame_id` of the message.
        got: String,
        /// The configured frame.
        expected: String,
    },
    /// The stamp did not advance.
    #[error(transparent)]
    Stamp(#[from] FilterError),
    /// Orientation or values unusable (non-finite, out of range, not a unit quaternion).
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// The velocity fit has one pose so far: nothing is published yet.
    #[error("the velocity fit needs a second pose")]
    WarmingUp,
}

/// Counts since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RelayCounters {
    /// Samples relayed.
    pub relayed: u64,
    /// Messages in another frame.
    pub wrong_frame: u64,
    /// Messages rejected as invalid or not newer than the previous one.
    pub rejected: u64,
    /// Messages held back while the velocity fit warmed up.
    pub warming_up: u64,
}

/// The result of one message.
#[derive(Debug, Clone, PartialEq)]
pub struct RelayOutcome<T> {
    /// The sample to publish, or why there is none.
    pub result: Result<T, RelayError>,
    /// True for the first rejection of its kind (wrong frame, invalid, stamp), so that
    /// the transport logs each kind once instead of at the message rate.
    pub first_of_its_kind: bool,
}

/// One relayed stream (the box, or the robot).
#[derive(Debug, Clone)]
pub struct PoseRelay {
    settings: RelaySettings,
    clock: ClockMap,
    filter: VelocityFilter,
    seq: u64,
    counters: RelayCounters,
    logged: [bool; 3],
}

impl PoseRelay {
    /// A relay with `settings`, mapping stamps with `clock`.
    pub fn new(settings: RelaySettings, clock: ClockMap) -> Self {
        let filter = VelocityFilter::new(settings.window_s, settings.max_samples);
        Self {
            settings,
            clock,
            filter,
            seq: 0,
            counters: RelayCounters::default(),
            logged: [false; 3],
        }
    }

    /// The counters.
    pub fn counters(&self) -> RelayCounters {
        self.counters
    }

    /// The box's state from one message.
    pub fn object(&mut self, m: &PoseInput, limits: &InputBounds) -> RelayOutcome<ObjectState> {
        let r = self.common(m).and_then(|(stamp, pose, vel)| {
            let s = ObjectState {
                stamp_ns: stamp,
                seq: self.seq + 1,
                pose,
                twist: Twist2 {
                    vx: vel.vx,
                    vy: vel.vy,
                    omega: vel.omega,
                },
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
            };
            s.validate(limits)?;
            Ok(s)
        });
        self.finish(r)
    }

    /// The robot's state from one message (motion capture of the base): the world
    /// velocity becomes the forward speed `v = ẋ cos θ + ẏ sin θ` and `ω = θ̇`.
    pub fn robot(&mut self, m: &PoseInput, limits: &InputBounds) -> RelayOutcome<RobotState> {
        let r = self.common(m).and_then(|(stamp, pose, vel)| {
            let (s, c) = pose.theta.sin_cos();
            let state = RobotState {
                stamp_ns: stamp,
                seq: self.seq + 1,
                pose,
                v: vel.vx * c + vel.vy * s,
                omega: vel.omega,
                source: RobotSource::MotionCapture.code(),
                ..RobotState::default()
            };
            state.validate(limits)?;
            Ok(state)
        });
        self.finish(r)
    }

    /// Frame check, stamp, pose and velocity.
    fn common(&mut self, m: &PoseInput) -> Result<(u64, Pose2, Velocity), RelayError> {
        let expected = self.settings.frame.trim_start_matches('/');
        if m.frame_id.trim_start_matches('/') != expected {
            return Err(RelayError::WrongFrame {
                got: m.frame_id.clone(),
                expected: expected.to_owned(),
            });
        }
        for (field, v) in [("pose.position.x", m.x), ("pose.position.y", m.y)] {
            if !v.is_finite() {
                return Err(ValidationError::NonFinite { field, value: v }.into());
            }
        }
        let theta = yaw(m.q)?;
        let stamp = self.clock.map(m.stamp_ns, m.mono_rx, m.real_rx);
        let fitted = self.filter.push(stamp, m.x, m.y, theta)?;
        let vel = match (m.body_twist, self.settings.use_message_twist) {
            (Some([bx, by, w]), true) => {
                let (s, c) = theta.sin_cos();
                Velocity {
                    vx: c * bx - s * by,
                    vy: s * bx + c * by,
                    omega: w,
                }
            }
            _ => fitted.ok_or(RelayError::WarmingUp)?,
        };
        Ok((stamp, Pose2::new(m.x, m.y, theta), vel))
    }

    fn finish<T>(&mut self, result: Result<T, RelayError>) -> RelayOutcome<T> {
        let kind = match &result {
            Ok(_) => {
                self.seq += 1;
                self.counters.relayed += 1;
                None
            }
            Err(RelayError::WarmingUp) => {
                self.counters.warming_up += 1;
                None
            }
            Err(RelayError::WrongFrame { .. }) => {
                self.counters.wrong_frame += 1;
                Some(0)
            }
            Err(RelayError::Invalid(_)) => {
                self.counters.rejected += 1;
                Some(1)
            }
            Err(RelayError::Stamp(_)) => {
                self.counters.rejected += 1;
                Some(2)
            }
        };
        let first_of_its_kind = kind.is_some_and(|k| !std::mem::replace(&mut self.logged[k], true));
        RelayOutcome {
            result,
            first_of_its_kind,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ClockConfig;

    fn relay(frame: &str) -> PoseRelay {
        PoseRelay::new(
            RelaySettings {
                frame: frame.into(),
                window_s: 0.3,
                max_samples: 32,
                use_message_twist: true,
            },
            ClockMap::new(&ClockConfig::default()),
        )
    }

    /// A message at time `t` s of a track on this host's clocks (ROS 1 stamps are
    /// realtime; receipt 1 ms later).
    fn msg(t: f64, x: f64, y: f64, theta: f64, frame: &str) -> PoseInput {
        let real = 1_700_000_000_000_000_000u64 + (t * 1e9) as u64;
        let mono = 50_000_000_000u64 + (t * 1e9) as u64;
        PoseInput {
            stamp_ns: real,
            mono_rx: mono + 1_000_000,
            real_rx: real + 1_000_000,
            frame_id: frame.into(),
            x,
            y,
            q: [0.0, 0.0, (theta / 2.0).sin(), (theta / 2.0).cos()],
            body_twist: None,
        }
    }

    #[test]
    fn a_constant_velocity_pose_track_becomes_object_states_with_its_velocity() {
        let mut r = relay("map");
        let lim = InputBounds::default();
        let mut out = Vec::new();
        for i in 0..30 {
            let t = i as f64 / 30.0;
            let o = r.object(
                &msg(t, 1.0 + 0.25 * t, 0.5 - 0.1 * t, 0.2 + 0.05 * t, "map"),
                &lim,
            );
            if let Ok(s) = o.result {
                out.push(s);
            }
        }
        assert_eq!(out.len(), 29, "the first pose only warms the fit up");
        let s = out.last().unwrap();
        assert!((s.twist.vx - 0.25).abs() < 1e-6, "{s:?}");
        assert!((s.twist.vy + 0.1).abs() < 1e-6, "{s:?}");
        assert!((s.twist.omega - 0.05).abs() < 1e-6, "{s:?}");
        // The stamp is the measurement's, mapped onto the monotonic clock.
        let t = 29.0 / 30.0;
        assert_eq!(s.stamp_ns, 50_000_000_000 + (t * 1e9) as u64);
        assert_eq!((s.seq, s.valid), (29, 1));
        assert_eq!(r.counters().relayed, 29);
    }

    #[test]
    fn another_frame_is_rejected_counted_and_logged_once() {
        let mut r = relay("/map");
        let lim = InputBounds::default();
        let a = r.object(&msg(0.0, 0.0, 0.0, 0.0, "odom"), &lim);
        let b = r.object(&msg(0.1, 0.0, 0.0, 0.0, "odom"), &lim);
        assert!(matches!(a.result, Err(RelayError::WrongFrame { .. })));
        assert!(a.first_of_its_kind && !b.first_of_its_kind);
        assert_eq!(r.counters().wrong_frame, 2);
        // "map" and "/map" are the same frame.
        let c = r.object(&msg(0.2, 0.0, 0.0, 0.0, "map"), &lim);
        assert_eq!(c.result, Err(RelayError::WarmingUp));
    }

    #[test]
    fn garbage_is_rejected_not_relayed() {
        let mut r = relay("map");
        let lim = InputBounds::default();
        let nan = r.object(&msg(0.0, f64::NAN, 0.0, 0.0, "map"), &lim);
        assert!(matches!(nan.result, Err(RelayError::Invalid(_))));
        let mut zero_q = msg(0.1, 0.0, 0.0, 0.0, "map");
        zero_q.q = [0.0; 4];
        let zq = r.object(&zero_q, &lim);
        assert!(matches!(zq.result, Err(RelayError::Invalid(_))) && !zq.first_of_its_kind);
        r.object(&msg(0.2, 0.0, 0.0, 0.0, "map"), &lim);
        let same = r.object(&msg(0.2, 0.0, 0.0, 0.0, "map"), &lim);
        assert!(matches!(same.result, Err(RelayError::Stamp(_))) && same.first_of_its_kind);
        // 2000 m from the origin: outside the daemon's limits.
        let far = r.object(&msg(0.3, 2000.0, 0.0, 0.0, "map"), &lim);
        assert!(matches!(far.result, Err(RelayError::Invalid(_))));
        assert_eq!(r.counters().rejected, 4);
    }

    #[test]
    fn an_odometry_twist_is_rotated_into_the_world_frame() {
        let mut r = relay("map");
        let th = std::f64::consts::FRAC_PI_2;
        let mut m = msg(0.0, 1.0, 1.0, th, "map");
        // 0.3 m/s forward in the body frame while facing +y.
        m.body_twist = Some([0.3, 0.0, 0.1]);
        let s = r.object(&m, &InputBounds::default()).result.unwrap();
        assert!(s.twist.vx.abs() < 1e-12 && (s.twist.vy - 0.3).abs() < 1e-12);
        assert!((s.twist.omega - 0.1).abs() < 1e-15);
    }

    #[test]
    fn the_robot_gets_its_forward_speed() {
        let mut r = relay("map");
        let lim = InputBounds::default();
        let th: f64 = 0.7;
        let mut last = None;
        for i in 0..10 {
            let t = i as f64 * 0.02;
            let (x, y) = (0.4 * th.cos() * t, 0.4 * th.sin() * t);
            last = r.robot(&msg(t, x, y, th, "map"), &lim).result.ok();
        }
        let s = last.unwrap();
        assert!((s.v - 0.4).abs() < 1e-6 && s.omega.abs() < 1e-6, "{s:?}");
        assert_eq!(s.source, RobotSource::MotionCapture.code());
    }
}
