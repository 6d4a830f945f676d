//! The ROS 2 message types the bridge speaks, written out as serde structs in the
//! field order of their `.msg`/IDL definitions (ROS 2 Humble's `builtin_interfaces`,
//! `std_msgs`, `geometry_msgs`, `nav_msgs`): CDR, the DDS wire format, is the fields
//! in declaration order, so this order *is* the wire layout. ros2-client derives the
//! DDS type names (`geometry_msgs::msg::dds_::Twist_`, …) from the package and type
//! names given at topic creation ([`TWIST_TYPE`], [`ODOMETRY_TYPE`]).

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `(package, type)` of the command topic's messages.
pub const TWIST_TYPE: (&str, &str) = ("geometry_msgs", "Twist");
/// `(package, type)` of the odometry topic's messages.
pub const ODOMETRY_TYPE: (&str, &str) = ("nav_msgs", "Odometry");
/// ROS 2 type name of [`PoseStamped`] (package, type).
pub const POSE_STAMPED_TYPE: (&str, &str) = ("geometry_msgs", "PoseStamped");

/// `builtin_interfaces/msg/Time`: ROS time (system time, `CLOCK_REALTIME`, on a
/// robot without simulated time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the epoch.
    pub sec: i32,
    /// Nanoseconds, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch; 0 (the "unset" stamp) for a negative time.
    pub fn to_ns(self) -> u64 {
        u64::try_from(self.sec).map_or(0, |s| {
            s.saturating_mul(1_000_000_000)
                .saturating_add(u64::from(self.nanosec))
        })
    }
}

/// `std_msgs/msg/Header` (ROS 2: no `seq`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Measurement time.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// A row-major 6×6 covariance (`float64[36]`): a fixed-size array, so CDR carries
/// the 36 numbers without a length (serde's tuple form; its derive stops at 32).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance.
    pub covariance: Covariance,
}

/// `geometry_msgs/msg/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// Its covariance.
    pub covariance: Covariance,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and frame (`odom`).
    pub header: Header,
    /// Frame of the twist (`base_footprint`).
    pub child_frame_id: String,
    /// Pose in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// Twist in `child_frame_id`.
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/msg/PoseStamped` (the pose relay's input).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// Pose in `header.frame_id`.
    pub pose: Pose,
}

impl ros2_client::Message for Twist {}
impl ros2_client::Message for PoseStamped {}
impl ros2_client::Message for Odometry {}

#[cfg(test)]
mod tests {
    use super::*;
    use byteorder::LittleEndian;
    use ros2_client::dds::rustdds::cdr_encoding::{from_bytes, to_vec};

    /// The bytes Cyclone DDS for Python wrote (see `testdata/README.md`), without the
    /// 4-byte encapsulation header (`00 01 00 00`: CDR, little endian) that the DDS
    /// layer adds and strips.
    fn cyclone(hex: &str) -> Vec<u8> {
        let hex = hex.trim();
        assert_eq!(&hex[..8], "00010000", "CDR little-endian encapsulation");
        (8..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn twist_has_cyclone_ddss_wire_layout() {
        let t = Twist {
            linear: Vector3 {
                x: 0.25,
                ..Vector3::default()
            },
            angular: Vector3 {
                z: -0.5,
                ..Vector3::default()
            },
        };
        let bytes = cyclone(include_str!("../testdata/twist_cyclone.hex"));
        assert_eq!(to_vec::<_, LittleEndian>(&t).unwrap(), bytes);
        let (back, n) = from_bytes::<Twist, LittleEndian>(&bytes).unwrap();
        assert_eq!((back, n), (t, 48));
    }

    #[test]
    fn odometry_has_cyclone_ddss_wire_layout() {
        let mut covariance = [0.0; 36];
        for (i, c) in covariance.iter_mut().enumerate() {
            *c = i as f64;
        }
        let o = Odometry {
            header: Header {
                stamp: Time {
                    sec: 1_700_000_000,
                    nanosec: 123_456_789,
                },
                frame_id: "odom".into(),
            },
            child_frame_id: "base_footprint".into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: 1.5,
                        y: -2.0,
                        z: 0.0,
                    },
                    orientation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.6,
                        w: 0.8,
                    },
                },
                covariance: Covariance(covariance),
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: 0.3,
                        ..Vector3::default()
                    },
                    angular: Vector3 {
                        z: 0.2,
                        ..Vector3::default()
                    },
                },
                covariance: Covariance::default(),
            },
        };
        let bytes = cyclone(include_str!("../testdata/odometry_cyclone.hex"));
        // Cyclone pads the payload to a multiple of 4; the serde encoder does not.
        let ours = to_vec::<_, LittleEndian>(&o).unwrap();
        assert_eq!(ours[..], bytes[..ours.len()]);
        assert!(bytes[ours.len()..].iter().all(|b| *b == 0) && bytes.len() - ours.len() < 4);
        let (back, _) = from_bytes::<Odometry, LittleEndian>(&bytes).unwrap();
        assert_eq!(back, o);
        assert_eq!(back.header.stamp.to_ns(), 1_700_000_000_123_456_789);
    }
}
