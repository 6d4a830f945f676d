//! `nav_msgs/Odometry` → [`RobotState`] (source: odometry).

use crate::config::BaseConfig;
use crate::kinematics::{BodyTwist, body_to_wheels};
use crate::msgs::nav_msgs::Odometry;
use basepush_ipc_types::{InputBounds, Pose2, RobotSource, RobotState, Validate, ValidationError};

/// The parts of an Odometry message the bridge uses, copied out in the ROS callback
/// together with the receipt times (so the main loop need not hold the message).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdomSample {
    /// `header.stamp`, ns since the epoch (0 when unset).
    pub stamp_ns: u64,
    /// `CLOCK_MONOTONIC` at receipt, ns.
    pub mono_rx: u64,
    /// `CLOCK_REALTIME` at receipt, ns.
    pub real_rx: u64,
    /// Position x, y, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Orientation quaternion (x, y, z, w).
    pub q: [f64; 4],
    /// `twist.twist.linear.x`, m/s (body frame: the base controller's child frame).
    pub v: f64,
    /// `twist.twist.angular.z`, rad/s.
    pub omega: f64,
}

impl OdomSample {
    /// Copies the fields out of `msg`.
    pub fn from_msg(msg: &Odometry, mono_rx: u64, real_rx: u64) -> Self {
        let p = &msg.pose.pose;
        let t = &msg.twist.twist;
        Self {
            stamp_ns: u64::from(msg.header.stamp.sec) * 1_000_000_000
                + u64::from(msg.header.stamp.nsec),
            mono_rx,
            real_rx,
            x: p.position.x,
            y: p.position.y,
            q: [
                p.orientation.x,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
            ],
            v: t.linear.x,
            omega: t.angular.z,
        }
    }
}

/// Yaw of a quaternion (x, y, z, w): `atan2(2(wz + xy), 1 − 2(y² + z²))`.
/// Fails on a quaternion far from unit length (an uninitialised message is all zero).
pub fn yaw(q: [f64; 4]) -> Result<f64, ValidationError> {
    let [x, y, z, w] = q;
    let n2 = x * x + y * y + z * z + w * w;
    if !n2.is_finite() {
        return Err(ValidationError::NonFinite {
            field: "pose.orientation",
            value: n2,
        });
    }
    if !(0.81..=1.21).contains(&n2) {
        return Err(ValidationError::OutOfRange {
            field: "pose.orientation |q|²",
            value: n2,
            min: 0.81,
            max: 1.21,
        });
    }
    Ok((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
}

/// The RobotState of `sample` with its mapped monotonic stamp, validated against
/// `limits` (non-finite or implausible samples are rejected, never forwarded).
pub fn to_robot_state(
    base: &BaseConfig,
    limits: &InputBounds,
    sample: &OdomSample,
    stamp_mono_ns: u64,
    seq: u64,
) -> Result<RobotState, ValidationError> {
    let theta = yaw(sample.q)?;
    let (wheel_left, wheel_right) = body_to_wheels(
        base,
        BodyTwist {
            v: sample.v,
            omega: sample.omega,
        },
    );
    let state = RobotState {
        stamp_ns: stamp_mono_ns,
        seq,
        pose: Pose2::new(sample.x, sample.y, theta),
        v: sample.v,
        omega: sample.omega,
        wheel_left,
        wheel_right,
        source: RobotSource::Odometry.code(),
        reserved: 0,
    };
    state.validate(limits)?;
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_of_known_rotations() {
        let h = std::f64::consts::FRAC_PI_4;
        // Rotation by θ about z: q = (0, 0, sin θ/2, cos θ/2).
        for theta in [0.0, 0.3, -1.2, 3.0] {
            let q = [0.0, 0.0, (theta / 2.0f64).sin(), (theta / 2.0f64).cos()];
            assert!((yaw(q).unwrap() - theta).abs() < 1e-12);
        }
        assert!((yaw([0.0, 0.0, h.sin(), h.cos()]).unwrap() - 2.0 * h).abs() < 1e-12);
        assert!(yaw([0.0; 4]).is_err());
        assert!(yaw([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn odometry_becomes_a_valid_robot_state() {
        let base = BaseConfig::default();
        let theta: f64 = 0.5;
        let s = OdomSample {
            stamp_ns: 1,
            mono_rx: 2,
            real_rx: 3,
            x: 1.0,
            y: -2.0,
            q: [0.0, 0.0, (theta / 2.0).sin(), (theta / 2.0).cos()],
            v: 0.3,
            omega: 0.2,
        };
        let r = to_robot_state(&base, &InputBounds::default(), &s, 77, 5).unwrap();
        assert_eq!(
            (r.stamp_ns, r.seq, r.source),
            (77, 5, RobotSource::Odometry.code())
        );
        assert!((r.pose.theta - theta).abs() < 1e-12);
        let back = crate::kinematics::wheels_to_body(&base, r.wheel_left, r.wheel_right);
        assert!((back.v - 0.3).abs() < 1e-12 && (back.omega - 0.2).abs() < 1e-12);
        let bad = OdomSample { v: f64::NAN, ..s };
        assert!(to_robot_state(&base, &InputBounds::default(), &bad, 77, 6).is_err());
    }
}
