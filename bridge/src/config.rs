//! The bridge's TOML configuration (`config/tiago-bridge.toml`). Unknown keys are
//! rejected by name (serde's `deny_unknown_fields`) and every value is range-checked,
//! so a typo never silently falls back to a default.

use serde::Deserialize;
use std::path::Path;

pub use basepush_hal::config::{BaseConfig, InvalidKey, ValidationConfig};

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML did not parse, or held an unknown key or a value of the wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key).
        message: String,
    },
    /// A value is outside what is allowed.
    #[error("{path}: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// The key, its value and what is allowed.
        source: InvalidKey,
    },
}

/// The ROS side: which ROS, node name, topics; the master (ROS 1). ROS 2's own
/// settings are in [`Ros2Config`](crate::ros2_config::Ros2Config).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// 1: ROS 1 (a master, rosrust); 2: ROS 2 (DDS, ros2-client on RustDDS).
    pub version: u8,
    /// The ROS master's XML-RPC URI (sets `ROS_MASTER_URI` for the ROS client; ROS 1).
    pub master_uri: String,
    /// The address other ROS nodes reach this node at (sets `ROS_IP`); empty: taken
    /// from the environment (`ROS_IP`/`ROS_HOSTNAME`), else the host name (ROS 1).
    pub ros_ip: String,
    /// The ROS node name (no slash).
    pub node_name: String,
    /// Where Twists go: `/nav_vel` (twist_mux's navigation input on Tiago, so the
    /// joystick keeps priority) or the base controller's own input, which bypasses
    /// twist_mux (`/mobile_base_controller/cmd_vel` on ROS 1,
    /// `/mobile_base_controller/cmd_vel_unstamped` on ROS 2).
    pub cmd_vel_topic: String,
    /// The base controller's odometry topic.
    pub odom_topic: String,
    /// Time between attempts to reach the master (ROS 1) or to create the DDS
    /// participant (ROS 2) while that fails, s.
    pub reconnect_period_s: f64,
    /// Time between checks that the master still knows this node, s (ROS 1).
    pub health_period_s: f64,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            version: 1,
            master_uri: "http://127.0.0.1:11311".into(),
            ros_ip: String::new(),
            node_name: "basepush_tiago_bridge".into(),
            cmd_vel_topic: "/nav_vel".into(),
            odom_topic: "/mobile_base_controller/odom".into(),
            reconnect_period_s: 1.0,
            health_period_s: 0.5,
        }
    }
}

/// The iceoryx2 side.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Service-name prefix (see [`basepush_ipc_types::ServiceNames`]).
    pub prefix: String,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            prefix: basepush_ipc_types::DEFAULT_PREFIX.into(),
        }
    }
}

/// Timing of the command path.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// A command older than this (by receipt) is stale: the base is stopped, s.
    /// Keep it inside the base controller's own 0.25 s timeout.
    pub command_timeout_s: f64,
    /// Zero Twists sent when the commands go stale (and on shutdown), then quiet.
    pub stop_repeats: u32,
    /// Twists per second while commanding (ramps between commands), Hz.
    pub publish_rate_hz: f64,
    /// Heartbeats per second, Hz.
    pub heartbeat_rate_hz: f64,
    /// Sleep between polls of the command service, s.
    pub poll_period_s: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.2,
            stop_repeats: 3,
            publish_rate_hz: 50.0,
            heartbeat_rate_hz: 10.0,
            poll_period_s: 0.0005,
        }
    }
}

/// How ROS stamps are mapped onto `CLOCK_MONOTONIC` (see [`crate::clock_map`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockMapping {
    /// The odometry is stamped on this host's `CLOCK_REALTIME`: exact offset.
    SameHost,
    /// The odometry is stamped on another host: windowed minimum of receipt − stamp.
    MinDelay,
}

/// Clock mapping settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockConfig {
    /// `same-host` or `min-delay`.
    pub mapping: ClockMapping,
    /// Samples in the `min-delay` window (1..=1024).
    pub window: u32,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            mapping: ClockMapping::SameHost,
            window: 100,
        }
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// `[ros]`.
    pub ros: RosConfig,
    /// `[ros2]` (used when `ros.version = 2`).
    pub ros2: crate::ros2_config::Ros2Config,
    /// `[ipc]`.
    pub ipc: IpcConfig,
    /// `[base]`: the base's kinematics and limits (the daemon's table).
    pub base: BaseConfig,
    /// `[validation]`: bounds of the commands and odometry the bridge forwards, and
    /// how far ahead of our clock a command's stamp may lie (the daemon's table).
    pub validation: ValidationConfig,
    /// `[timing]`.
    pub timing: TimingConfig,
    /// `[clock]`.
    pub clock: ClockConfig,
    /// `[relay]`: pose topics relayed into ObjectState / RobotState.
    pub relay: crate::pose_relay::config::RelayConfig,
}

pub(crate) fn check(
    ok: bool,
    key: &'static str,
    value: impl ToString,
    allowed: &'static str,
) -> Result<(), InvalidKey> {
    if ok {
        Ok(())
    } else {
        Err(InvalidKey::new(key, value, allowed))
    }
}

/// The longest period or timeout any bridge key takes, s (an hour): a larger value
/// is a mistake, and would overflow a `Duration` if huge.
pub const MAX_PERIOD_S: f64 = 3600.0;

pub(crate) fn seconds(key: &'static str, v: f64) -> Result<(), InvalidKey> {
    check(
        v.is_finite() && v > 0.0 && v <= MAX_PERIOD_S,
        key,
        v,
        "must be a number of seconds in (0, 3600]",
    )
}

fn ros_name(key: &'static str, v: &str, global: bool) -> Result<(), InvalidKey> {
    let body = if global { v.strip_prefix('/') } else { Some(v) };
    let ok = body.is_some_and(|b| {
        !b.is_empty()
            && b.split('/').all(|part| {
                part.chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                    && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            })
            && (global || !b.contains('/'))
    });
    let allowed = if global {
        "must be a global ROS name like /nav_vel (letters, digits, _ and /)"
    } else {
        "must be a ROS base name (letters, digits and _, no slash)"
    };
    check(ok, key, format!("{v:?}"), allowed)
}

impl BridgeConfig {
    /// Parses TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        cfg.validate().map_err(|source| ConfigError::Invalid {
            path: origin.into(),
            source,
        })?;
        Ok(cfg)
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: origin.clone(),
            source,
        })?;
        Self::from_toml(&text, &origin)
    }

    /// Checks every value; the first bad key is named with its value and range.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        let r = &self.ros;
        check(
            matches!(r.version, 1 | 2),
            "ros.version",
            r.version,
            "must be 1 (ROS 1: a master) or 2 (ROS 2: DDS)",
        )?;
        check(
            r.master_uri.starts_with("http://") && r.master_uri.len() > "http://".len(),
            "ros.master_uri",
            format!("{:?}", r.master_uri),
            "must be an http:// URI such as http://127.0.0.1:11311",
        )?;
        check(
            r.ros_ip
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || ".-:".contains(c)),
            "ros.ros_ip",
            format!("{:?}", r.ros_ip),
            "must be an IP address or host name, or empty",
        )?;
        ros_name("ros.node_name", &r.node_name, false)?;
        ros_name("ros.cmd_vel_topic", &r.cmd_vel_topic, true)?;
        ros_name("ros.odom_topic", &r.odom_topic, true)?;
        seconds("ros.reconnect_period_s", r.reconnect_period_s)?;
        seconds("ros.health_period_s", r.health_period_s)?;
        check(
            !self.ipc.prefix.is_empty()
                && !self.ipc.prefix.ends_with('/')
                && self
                    .ipc
                    .prefix
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-/.".contains(c)),
            "ipc.prefix",
            format!("{:?}", self.ipc.prefix),
            "must be non-empty, without a trailing slash, of letters, digits and _-/.",
        )?;
        self.base.validate()?;
        self.validation.validate()?;
        let t = &self.timing;
        seconds("timing.command_timeout_s", t.command_timeout_s)?;
        check(
            (1..=100).contains(&t.stop_repeats),
            "timing.stop_repeats",
            t.stop_repeats,
            "must be in 1..=100",
        )?;
        check(
            t.publish_rate_hz.is_finite() && (1.0..=1000.0).contains(&t.publish_rate_hz),
            "timing.publish_rate_hz",
            t.publish_rate_hz,
            "must be in [1, 1000]",
        )?;
        check(
            t.heartbeat_rate_hz.is_finite() && (1.0..=1000.0).contains(&t.heartbeat_rate_hz),
            "timing.heartbeat_rate_hz",
            t.heartbeat_rate_hz,
            "must be in [1, 1000]",
        )?;
        check(
            t.poll_period_s.is_finite() && (1e-5..=0.05).contains(&t.poll_period_s),
            "timing.poll_period_s",
            t.poll_period_s,
            "must be in [0.00001, 0.05]",
        )?;
        self.ros2.validate()?;
        check(
            (1..=1024).contains(&self.clock.window),
            "clock.window",
            self.clock.window,
            "must be in 1..=1024",
        )?;
        let relay = &self.relay;
        for (key, topic) in [
            ("relay.object_topic", &relay.object_topic),
            ("relay.robot_topic", &relay.robot_topic),
        ] {
            if !topic.is_empty() {
                ros_name(key, topic, true)?;
            }
        }
        relay.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_pmb2() {
        let cfg = BridgeConfig::from_toml("", "empty").unwrap();
        assert_eq!(cfg.ros.cmd_vel_topic, "/nav_vel");
        assert_eq!(cfg.base, BaseConfig::default());
        assert_eq!(cfg.validation, ValidationConfig::default());
        assert_eq!(cfg.timing.command_timeout_s, 0.2);
    }

    #[test]
    fn shipped_config_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/tiago-bridge.toml");
        let cfg = BridgeConfig::load(&path).unwrap();
        assert_eq!(cfg, BridgeConfig::default());
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = BridgeConfig::from_toml("[ros]\nmaster_url = \"http://x:1\"\n", "t").unwrap_err();
        assert!(err.to_string().contains("master_url"), "{err}");
        let err = BridgeConfig::from_toml("[rosx]\n", "t").unwrap_err();
        assert!(err.to_string().contains("rosx"), "{err}");
    }

    #[test]
    fn huge_durations_are_refused_with_their_key() {
        for key in [
            "ros.reconnect_period_s",
            "ros.health_period_s",
            "timing.command_timeout_s",
        ] {
            let (table, leaf) = key.split_once('.').unwrap();
            for v in ["1e300", "3600.5"] {
                let text = format!("[{table}]\n{leaf} = {v}\n");
                let err = BridgeConfig::from_toml(&text, "t").unwrap_err();
                let msg = err.to_string();
                assert!(msg.contains(key) && msg.contains("3600"), "{text}: {msg}");
            }
        }
        let ok = "[ros]\nreconnect_period_s = 3600.0\n";
        assert!(BridgeConfig::from_toml(ok, "t").is_ok());
    }

    #[test]
    fn bad_values_are_named() {
        for (text, key) in [
            ("[base]\nwheel_radius_m = -1.0\n", "base.wheel_radius_m"),
            ("[base]\nv_max = nan\n", "base.v_max"),
            (
                "[validation]\nmax_speed_mps = 0.0\n",
                "validation.max_speed_mps",
            ),
            ("[base]\nv_min = 0.1\n", "base.v_min"),
            ("[ros]\ncmd_vel_topic = \"nav vel\"\n", "ros.cmd_vel_topic"),
            ("[ros]\nnode_name = \"a/b\"\n", "ros.node_name"),
            (
                "[ros]\nmaster_uri = \"127.0.0.1:11311\"\n",
                "ros.master_uri",
            ),
            ("[timing]\nstop_repeats = 0\n", "timing.stop_repeats"),
            (
                "[timing]\npublish_rate_hz = nan\n",
                "timing.publish_rate_hz",
            ),
            ("[clock]\nwindow = 0\n", "clock.window"),
            (
                "[relay]\nobject_topic = \"box pose\"\n",
                "relay.object_topic",
            ),
            ("[relay]\nwindow_s = 0\n", "relay.window_s"),
            ("[relay]\nmax_samples = 100\n", "relay.max_samples"),
            ("[relay]\nframe = \"\"\n", "relay.frame"),
        ] {
            let err = BridgeConfig::from_toml(text, "t").unwrap_err();
            assert!(err.to_string().contains(key), "{text}: {err}");
        }
        let err = BridgeConfig::from_toml("[clock]\nmapping = \"ntp\"\n", "t").unwrap_err();
        assert!(err.to_string().contains("same-host"), "{err}");
    }
}
