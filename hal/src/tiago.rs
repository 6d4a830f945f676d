//! The `tiago` HAL backend: wheel commands to `basepush-tiago-bridge` over iceoryx2,
//! the base's wheel odometry back as feedback, and the bridge's heartbeat watched.
//!
//! The daemon never speaks ROS; the bridge does (see `bridge/README.md`). This backend
//! publishes [`WheelCommand`]s on `<prefix>/tiago/wheel_command`, takes
//! [`RobotState`] (source: odometry) from `<prefix>/robot_odometry`, and reads the
//! bridge's [`BridgeHeartbeat`] from `<prefix>/tiago/heartbeat`. It reports a fault
//! when
//! - no heartbeat came for `heartbeat_timeout_ns` (the bridge is gone or hung), or
//! - the bridge says its ROS link is down (master gone: commands cannot reach the base),
//!
//! on top of the stale-feedback and failed-send rules of every backend. Heartbeats
//! and odometry count only from the one bridge followed ([`SourceLatch`]): a stray
//! publisher on either service is refused (`HalStats::feedback_rejected`) while the
//! bridge is live, so it can neither hide a dead bridge nor feed the HAL. [`HalHealth`]
//! has no variants of its own for these yet, so they surface as
//! `StaleFeedback { age_ns: heartbeat age }` (bridge gone) and `SendFailed` (ROS link
//! down); [`TiagoHal::bridge_status`] tells them apart.

use basepush_ipc_types::{BridgeHeartbeat, RobotState, ServiceNames, SourceLatch, WheelCommand};

use crate::api::{
    BaseCommand, FeedbackError, Hal, HalBackend, HalConfig, HalHealth, HalStats, OpenError,
    SendError, SendReport, StopError,
};
use crate::command_port::CommandPort;
use crate::feedback_port::{FeedbackPort, monotonic_ns};
use crate::limits::CommandLimiter;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcSubscriber, Qos};

/// A heartbeat older than this means the bridge is gone: five beats at its default
/// 10 Hz, so one late beat on a loaded machine is not a fault.
pub const DEFAULT_HEARTBEAT_TIMEOUT_NS: u64 = 500_000_000;

/// What the bridge's heartbeat says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BridgeStatus {
    /// A fresh heartbeat with the ROS link up.
    Up,
    /// No heartbeat yet (the bridge is not running, or still starting).
    NoHeartbeat,
    /// The newest heartbeat is older than the timeout: the bridge is gone or hung.
    Gone {
        /// Age of the newest heartbeat, ns.
        age_ns: u64,
    },
    /// The bridge runs but is not connected to a ROS master.
    RosLinkDown,
}

impl BridgeStatus {
    /// The status at `now_ns` given the newest heartbeat `hb`, its receipt time
    /// `rx_ns` (our clock) and the timeout.
    pub fn of(hb: Option<(&BridgeHeartbeat, u64)>, now_ns: u64, timeout_ns: u64) -> Self {
        match hb {
            None => BridgeStatus::NoHeartbeat,
            Some((hb, rx_ns)) => {
                let age_ns = now_ns.saturating_sub(rx_ns);
                if age_ns > timeout_ns {
                    BridgeStatus::Gone { age_ns }
                } else if hb.ros_link_up != 1 {
                    BridgeStatus::RosLinkDown
                } else {
                    BridgeStatus::Up
                }
            }
        }
    }
}

/// The Tiago backend. Construct it through [`crate::open`] or [`TiagoHal::open`].
pub struct TiagoHal {
    // Ports before their services, services before the node: fields drop in order.
    commands: CommandPort,
    odometry: FeedbackPort,
    heartbeat: IpcSubscriber<BridgeHeartbeat>,
    /// Heartbeats count only from the one bridge followed: a stray publisher must
    /// not make a dead bridge look alive.
    heartbeat_latch: SourceLatch,
    _command_service: IpcPubSub<WheelCommand>,
    _odometry_service: IpcPubSub<RobotState>,
    _heartbeat_service: IpcPubSub<BridgeHeartbeat>,
    _node: IpcNode,
    last_heartbeat: Option<(BridgeHeartbeat, u64)>,
    heartbeat_timeout_ns: u64,
    clock: fn() -> u64,
    stats: HalStats,
}

impl TiagoHal {
    /// Opens the bridge's services under `config.prefix`, with the default heartbeat
    /// timeout. Heartbeats are timed by their receipt on `CLOCK_MONOTONIC` (the bridge
    /// and the daemon run on one host).
    pub fn open(config: &HalConfig) -> Result<Self, OpenError> {
        Self::open_with(config, DEFAULT_HEARTBEAT_TIMEOUT_NS, monotonic_ns)
    }

    /// [`TiagoHal::open`] with an explicit heartbeat timeout and receipt clock (the
    /// clock must be the one `health(now_ns)` is called with).
    pub fn open_with(
        config: &HalConfig,
        heartbeat_timeout_ns: u64,
        clock: fn() -> u64,
    ) -> Result<Self, OpenError> {
        let names = ServiceNames::new(config.prefix.clone());
        let node = ipc::create_node(&config.node_name, false)?;
        let cmd_name = names.tiago_wheel_command();
        let command_service = ipc::open_service::<WheelCommand>(&node, &cmd_name, Qos::Commands)?;
        let commands = ipc::publisher(&command_service, &cmd_name)?;
        let odo_name = names.robot_odometry();
        let odometry_service = ipc::open_service::<RobotState>(&node, &odo_name, Qos::Samples)?;
        let odometry = ipc::subscriber(&odometry_service, &odo_name)?;
        let hb_name = names.tiago_heartbeat();
        let heartbeat_service =
            ipc::open_service::<BridgeHeartbeat>(&node, &hb_name, Qos::Samples)?;
        let heartbeat = ipc::subscriber(&heartbeat_service, &hb_name)?;
        Ok(Self {
            commands: CommandPort::new(commands, CommandLimiter::new(config.robot, config.period)),
            odometry: FeedbackPort::new(odometry, config.feedback_timeout_ns, clock),
            heartbeat,
            heartbeat_latch: SourceLatch::new(),
            _command_service: command_service,
            _odometry_service: odometry_service,
            _heartbeat_service: heartbeat_service,
            _node: node,
            last_heartbeat: None,
            heartbeat_timeout_ns,
            clock,
            stats: HalStats::default(),
        })
    }

    /// The bridge's state at `now_ns`, from the heartbeats read so far (they are read
    /// by [`Hal::feedback`], which the daemon calls every cycle).
    pub fn bridge_status(&self, now_ns: u64) -> BridgeStatus {
        BridgeStatus::of(
            self.last_heartbeat.as_ref().map(|(h, rx)| (h, *rx)),
            now_ns,
            self.heartbeat_timeout_ns,
        )
    }

    /// The newest heartbeat and its receipt time, if any.
    pub fn last_heartbeat(&self) -> Option<(BridgeHeartbeat, u64)> {
        self.last_heartbeat
    }

    fn read_heartbeats(&mut self) -> Result<(), FeedbackError> {
        while let Some(sample) = self.heartbeat.receive().map_err(FeedbackError::Transport)? {
            let hb = *sample.payload();
            let origin = sample.header().publisher_id().value();
            let rx_ns = (self.clock)();
            match self
                .heartbeat_latch
                .accept(origin, hb.seq, rx_ns, self.heartbeat_timeout_ns)
            {
                Ok(()) => self.last_heartbeat = Some((hb, rx_ns)),
                Err(_) => self.stats.feedback_rejected += 1,
            }
        }
        Ok(())
    }
}

impl Hal for TiagoHal {
    fn send(&mut self, cmd: &BaseCommand) -> Result<SendReport, SendError> {
        self.commands.send(cmd, &mut self.stats)
    }

    fn stop(&mut self, stamp_ns: u64, seq: u64) -> Result<SendReport, StopError> {
        self.commands.stop(stamp_ns, seq, &mut self.stats)
    }

    fn feedback(&mut self) -> Result<Option<RobotState>, FeedbackError> {
        self.read_heartbeats()?;
        self.odometry.read(&mut self.stats)
    }

    fn health(&self, now_ns: u64) -> HalHealth {
        if self.commands.send_failed() {
            return HalHealth::SendFailed;
        }
        match self.bridge_status(now_ns) {
            BridgeStatus::Up => {}
            BridgeStatus::NoHeartbeat => return HalHealth::NoFeedback,
            BridgeStatus::Gone { age_ns } => return HalHealth::StaleFeedback { age_ns },
            BridgeStatus::RosLinkDown => return HalHealth::SendFailed,
        }
        self.odometry.health(now_ns)
    }

    fn stats(&self) -> HalStats {
        let mut s = self.stats;
        s.clamps = self.commands.limiter().counters();
        s
    }

    fn backend(&self) -> HalBackend {
        HalBackend::Tiago
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hb(link: u32) -> BridgeHeartbeat {
        BridgeHeartbeat {
            ros_link_up: link,
            ..BridgeHeartbeat::default()
        }
    }

    #[test]
    fn heartbeat_rules() {
        let t = 500;
        assert_eq!(BridgeStatus::of(None, 10, t), BridgeStatus::NoHeartbeat);
        assert_eq!(
            BridgeStatus::of(Some((&hb(1), 100)), 600, t),
            BridgeStatus::Up
        );
        assert_eq!(
            BridgeStatus::of(Some((&hb(1), 100)), 601, t),
            BridgeStatus::Gone { age_ns: 501 }
        );
        assert_eq!(
            BridgeStatus::of(Some((&hb(0), 100)), 200, t),
            BridgeStatus::RosLinkDown
        );
        // A beat older than the timeout is "gone" whatever it says.
        assert_eq!(
            BridgeStatus::of(Some((&hb(0), 0)), 1000, t),
            BridgeStatus::Gone { age_ns: 1000 }
        );
    }
}
