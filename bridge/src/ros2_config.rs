//! The `[ros2]` section of the bridge's configuration: the DDS domain, the network
//! interfaces DDS may use, the quality of service of both topics and when the link
//! counts as down. Used when
//! `ros.version = 2`; the topic and node names are `[ros]`'s for both versions.

use crate::config::{InvalidKey, check, seconds};
use serde::Deserialize;
use std::net::Ipv4Addr;

/// Largest ROS domain id whose RTPS ports still fit in 16 bits (7400 + 250·232 + …).
pub const MAX_DOMAIN_ID: u16 = 232;

/// DDS reliability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reliability {
    /// Lost samples are resent (the ROS 2 default).
    Reliable,
    /// Lost samples stay lost (ROS 2's sensor-data profile).
    BestEffort,
}

/// DDS durability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Durability {
    /// Late joiners get nothing old (the ROS 2 default).
    Volatile,
    /// The writer keeps its last `depth` samples for late joiners.
    TransientLocal,
}

/// The QoS profile of one topic (history is always keep-last `depth`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QosConfig {
    /// `reliable` or `best-effort`.
    pub reliability: Reliability,
    /// `volatile` or `transient-local`.
    pub durability: Durability,
    /// Keep-last history depth (1..=1000).
    pub depth: u32,
}

impl Default for QosConfig {
    /// rclcpp's default profile (`rmw_qos_profile_default`): reliable, volatile,
    /// keep last 10. Tiago's twist_mux subscribes its inputs and the
    /// diff_drive_controller publishes its odometry with it.
    fn default() -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth: 10,
        }
    }
}

/// `[ros2]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// The ROS domain id (`ROS_DOMAIN_ID` of the robot's stack), 0..=232.
    pub domain_id: u16,
    /// IPv4 addresses of the local interfaces DDS may use (multicast joins and
    /// sends, advertised unicast locators); empty: all. `["127.0.0.1"]` keeps
    /// everything on loopback: no multicast at all (loopback is not
    /// multicast-capable), discovery by unicast to this host's well-known RTPS
    /// ports.
    pub interfaces: Vec<Ipv4Addr>,
    /// No odometry for this long → the link is reported down, s. The base
    /// controller publishes at 50 Hz, so a few periods without it mean it is gone.
    pub link_timeout_s: f64,
    /// QoS of the Twist publisher.
    pub cmd_vel_qos: QosConfig,
    /// QoS of the Odometry subscription (a reliable reader does not match a
    /// best-effort writer; a best-effort reader matches both).
    pub odom_qos: QosConfig,
    /// QoS of the pose relay's subscriptions (`[relay]`). Default best effort,
    /// volatile, keep last 10: it matches reliable and best-effort publishers alike
    /// (motion-capture and detector nodes often publish with the sensor-data
    /// profile), and a late pose is worth less than the next one.
    pub relay_qos: QosConfig,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            domain_id: 0,
            interfaces: Vec::new(),
            link_timeout_s: 0.5,
            cmd_vel_qos: QosConfig::default(),
            odom_qos: QosConfig::default(),
            relay_qos: QosConfig {
                reliability: Reliability::BestEffort,
                ..QosConfig::default()
            },
        }
    }
}

impl Ros2Config {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        check(
            self.domain_id <= MAX_DOMAIN_ID,
            "ros2.domain_id",
            self.domain_id,
            "must be in 0..=232",
        )?;
        seconds("ros2.link_timeout_s", self.link_timeout_s)?;
        check(
            self.link_timeout_s <= 3600.0,
            "ros2.link_timeout_s",
            self.link_timeout_s,
            "must be at most 3600",
        )?;
        for (key, q) in [
            ("ros2.cmd_vel_qos.depth", &self.cmd_vel_qos),
            ("ros2.odom_qos.depth", &self.odom_qos),
            ("ros2.relay_qos.depth", &self.relay_qos),
        ] {
            check(
                (1..=1000).contains(&q.depth),
                key,
                q.depth,
                "must be in 1..=1000",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::config::BridgeConfig;
    use std::net::Ipv4Addr;

    #[test]
    fn ros2_section_parses_and_is_checked() {
        let cfg = BridgeConfig::from_toml(
            "[ros]\nversion = 2\n[ros2]\ndomain_id = 42\ninterfaces = [\"127.0.0.1\"]\n\
             [ros2.odom_qos]\nreliability = \"best-effort\"\ndepth = 5\n",
            "t",
        )
        .unwrap();
        assert_eq!(cfg.ros.version, 2);
        assert_eq!(cfg.ros2.domain_id, 42);
        assert_eq!(cfg.ros2.interfaces, [Ipv4Addr::LOCALHOST]);
        assert_eq!(
            cfg.ros2.odom_qos.reliability,
            super::Reliability::BestEffort
        );
        assert_eq!(cfg.ros2.odom_qos.depth, 5);
        assert_eq!(cfg.ros2.cmd_vel_qos, super::QosConfig::default());
        for (text, key) in [
            ("[ros2]\ndomain_id = 233\n", "ros2.domain_id"),
            ("[ros2]\nlink_timeout_s = 0.0\n", "ros2.link_timeout_s"),
            ("[ros2.cmd_vel_qos]\ndepth = 0\n", "ros2.cmd_vel_qos.depth"),
            ("[ros2.relay_qos]\ndepth = 1001\n", "ros2.relay_qos.depth"),
            ("[ros]\nversion = 3\n", "ros.version"),
        ] {
            let err = BridgeConfig::from_toml(text, "t").unwrap_err();
            assert!(err.to_string().contains(key), "{text}: {err}");
        }
        let err =
            BridgeConfig::from_toml("[ros2.odom_qos]\nreliability = \"lossy\"\n", "t").unwrap_err();
        assert!(err.to_string().contains("best-effort"), "{err}");
        let err =
            BridgeConfig::from_toml("[ros2]\ninterfaces = [\"localhost\"]\n", "t").unwrap_err();
        assert!(err.to_string().contains("interfaces"), "{err}");
        let err = BridgeConfig::from_toml("[ros2]\ndomain = 1\n", "t").unwrap_err();
        assert!(err.to_string().contains("domain"), "{err}");
    }
}
