//! `[relay]` of the bridge's configuration: which pose topics are relayed.

use super::RelaySettings;
use crate::config::InvalidKey;
use serde::Deserialize;

/// The message type of a relayed topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseMessage {
    /// `geometry_msgs/PoseStamped`: the velocity comes from the fit.
    PoseStamped,
    /// `nav_msgs/Odometry`: its twist is used when `use_message_twist`.
    Odometry,
}

/// `[relay]`: pose topics of the box (and optionally the robot) relayed into
/// `ObjectState` / `RobotState`. An empty topic relays nothing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RelayConfig {
    /// The box's pose topic, e.g. `/box/pose` (empty: no box relay).
    pub object_topic: String,
    /// Its type: `pose-stamped` or `odometry`.
    pub object_type: PoseMessage,
    /// The robot's pose topic from motion capture (empty: none).
    pub robot_topic: String,
    /// Its type.
    pub robot_type: PoseMessage,
    /// The world frame the poses must be in (`header.frame_id`).
    pub frame: String,
    /// Window of the velocity fit, s (0.02–2).
    pub window_s: f64,
    /// Most poses in the fit (2–64).
    pub max_samples: u32,
    /// Use an Odometry's own twist instead of the fit.
    pub use_message_twist: bool,
}

impl Default for RelayConfig {
    fn default() -> Self {
        Self {
            object_topic: String::new(),
            object_type: PoseMessage::PoseStamped,
            robot_topic: String::new(),
            robot_type: PoseMessage::PoseStamped,
            frame: "map".into(),
            window_s: 0.3,
            max_samples: 32,
            use_message_twist: true,
        }
    }
}

impl RelayConfig {
    /// The relay settings of one stream.
    pub fn settings(&self) -> RelaySettings {
        RelaySettings {
            frame: self.frame.clone(),
            window_s: self.window_s,
            max_samples: self.max_samples as usize,
            use_message_twist: self.use_message_twist,
        }
    }

    /// Checks every value (topic names are checked by the caller's ROS-name rule).
    pub fn validate(&self) -> Result<(), InvalidKey> {
        let frame_ok = !self.frame.trim_start_matches('/').is_empty()
            && self
                .frame
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_/".contains(c));
        if !frame_ok {
            return Err(InvalidKey::new(
                "relay.frame",
                format!("{:?}", self.frame),
                "must be a frame id of letters, digits, _ and /",
            ));
        }
        if !(self.window_s.is_finite() && (0.02..=2.0).contains(&self.window_s)) {
            return Err(InvalidKey::new(
                "relay.window_s",
                self.window_s.to_string(),
                "must be in [0.02, 2] s",
            ));
        }
        if !(2..=super::filter::MAX_SAMPLES as u32).contains(&self.max_samples) {
            return Err(InvalidKey::new(
                "relay.max_samples",
                self.max_samples.to_string(),
                "must be in 2..=64",
            ));
        }
        Ok(())
    }
}
