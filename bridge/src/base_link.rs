//! The link to the base controller, over the ROS version the configuration names
//! (`ros.version`): [`RosLink`] (ROS 1, a master) or [`Ros2Link`] (ROS 2, DDS). The
//! main loop sees one interface; the heartbeat means the same for both (`up`: the
//! base controller can be reached; `connects`: how often that became true).

use crate::config::BridgeConfig;
use crate::kinematics::BodyTwist;
use crate::link::{LinkError, RosLink};
use crate::odometry::OdomSample;
use crate::pose_relay::RelayTx;
use crate::ros2_link::Ros2Link;
use std::sync::mpsc::SyncSender;

/// A running ROS 1 or ROS 2 link.
pub enum BaseLink {
    /// ROS 1 (rosrust).
    Ros1(RosLink),
    /// ROS 2 (ros2-client on RustDDS).
    Ros2(Ros2Link),
}

impl BaseLink {
    /// Starts the link of `cfg.ros.version`. ROS 1 needs `ROS_MASTER_URI` / `ROS_IP`
    /// set already (see `main.rs`).
    pub fn start(cfg: &BridgeConfig, odom_tx: SyncSender<OdomSample>) -> Result<Self, LinkError> {
        Ok(match cfg.ros.version {
            2 => Self::Ros2(Ros2Link::start(cfg, odom_tx)?),
            _ => Self::Ros1(RosLink::start(&cfg.ros, odom_tx)?),
        })
    }

    /// As [`BaseLink::start`], with the pose relay's topics (`cfg.relay`) handed to
    /// `relay_tx`, over the link's ROS version.
    pub fn start_with_relay(
        cfg: &BridgeConfig,
        odom_tx: SyncSender<OdomSample>,
        relay_tx: RelayTx,
    ) -> Result<Self, LinkError> {
        Ok(match cfg.ros.version {
            2 => Self::Ros2(Ros2Link::start_with_relay(cfg, odom_tx, relay_tx)?),
            _ => Self::Ros1(RosLink::start_with_relay(
                &cfg.ros, &cfg.relay, odom_tx, relay_tx,
            )?),
        })
    }

    /// Relayed pose messages dropped because the main loop fell behind.
    pub fn relay_dropped(&self) -> u64 {
        match self {
            Self::Ros1(l) => l.relay_dropped(),
            Self::Ros2(l) => l.relay_dropped(),
        }
    }

    /// Whether the base controller can be reached.
    pub fn is_up(&self) -> bool {
        match self {
            Self::Ros1(l) => l.is_up(),
            Self::Ros2(l) => l.is_up(),
        }
    }

    /// How often the link came up.
    pub fn connects(&self) -> u64 {
        match self {
            Self::Ros1(l) => l.connects(),
            Self::Ros2(l) => l.connects(),
        }
    }

    /// Odometry samples dropped because the main loop fell behind.
    pub fn odom_dropped(&self) -> u64 {
        match self {
            Self::Ros1(l) => l.odom_dropped(),
            Self::Ros2(l) => l.odom_dropped(),
        }
    }

    /// Publishes one Twist; `false` when the link cannot send.
    pub fn send(&self, t: BodyTwist) -> bool {
        match self {
            Self::Ros1(l) => l.send(t),
            Self::Ros2(l) => l.send(t),
        }
    }

    /// Stops the link (unregisters / deletes the DDS entities).
    pub fn shutdown(self) {
        match self {
            Self::Ros1(l) => l.shutdown(),
            Self::Ros2(l) => l.shutdown(),
        }
    }
}
