//! The `sim` HAL backend: wheel commands to `basepush-sim` over iceoryx2, its wheel
//! odometry back as feedback.

use basepush_ipc_types::WheelCommand;
use basepush_ipc_types::{CommandMode, RobotState, SeqGuard, ServiceNames, ValidationError};

use crate::api::{
    BaseCommand, FeedbackError, Hal, HalBackend, HalConfig, HalHealth, HalStats, OpenError,
    SendError, SendReport, StopError,
};
use crate::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, StreamKind};
use crate::limits::CommandLimiter;

/// The simulator backend. Construct it through [`crate::open`].
pub struct SimHal {
    // Ports before their services, services before the node: fields drop in order.
    commands: IpcPublisher<WheelCommand>,
    odometry: IpcSubscriber<RobotState>,
    _command_service: IpcPubSub<WheelCommand>,
    _odometry_service: IpcPubSub<RobotState>,
    _node: IpcNode,
    limiter: CommandLimiter,
    seq: SeqGuard,
    last_feedback_ns: Option<u64>,
    send_failed: bool,
    feedback_timeout_ns: u64,
    stats: HalStats,
}

impl SimHal {
    /// Opens the simulator's command and odometry services under `config.prefix`.
    pub fn open(config: &HalConfig) -> Result<Self, OpenError> {
        let names = ServiceNames::new(config.prefix.clone());
        let node = ipc::create_node(&config.node_name, false)?;
        let cmd_name = names.sim_wheel_command();
        let command_service =
            ipc::open_service::<WheelCommand>(&node, &cmd_name, StreamKind::Commands)?;
        let commands = ipc::publisher(&command_service, &cmd_name)?;
        let odo_name = names.robot_odometry();
        let odometry_service =
            ipc::open_service::<RobotState>(&node, &odo_name, StreamKind::Samples)?;
        let odometry = ipc::subscriber(&odometry_service, &odo_name)?;
        Ok(Self {
            commands,
            odometry,
            _command_service: command_service,
            _odometry_service: odometry_service,
            _node: node,
            limiter: CommandLimiter::new(config.robot, config.period),
            seq: SeqGuard::new(),
            last_feedback_ns: None,
            send_failed: false,
            feedback_timeout_ns: config.feedback_timeout_ns,
            stats: HalStats::default(),
        })
    }

    fn accept_seq(&mut self, seq: u64) -> Result<(), (u64, u64)> {
        match self.seq.accept(seq) {
            Ok(()) => Ok(()),
            Err(ValidationError::SeqNotIncreasing { previous, got }) => Err((previous, got)),
            Err(_) => Err((seq, seq)),
        }
    }

    fn publish(&mut self, wheel: WheelCommand) -> Result<usize, iceoryx2::port::SendError> {
        match ipc::send(&self.commands, wheel) {
            Ok(n) => {
                self.send_failed = false;
                Ok(n)
            }
            Err(e) => {
                self.send_failed = true;
                self.stats.send_failures += 1;
                Err(e)
            }
        }
    }
}

impl Hal for SimHal {
    fn send(&mut self, cmd: &BaseCommand) -> Result<SendReport, SendError> {
        if cmd.mode == CommandMode::Stop {
            return self.stop(cmd.stamp_ns, cmd.seq).map_err(|e| match e {
                StopError::SeqNotIncreasing { previous, got } => {
                    SendError::SeqNotIncreasing { previous, got }
                }
                StopError::Transport(t) => SendError::Transport(t),
            });
        }
        for (field, value) in [("v", cmd.v), ("omega", cmd.omega)] {
            if !value.is_finite() {
                self.stats.refused += 1;
                return Err(SendError::NonFinite { field, value });
            }
        }
        if let Err((previous, got)) = self.accept_seq(cmd.seq) {
            self.stats.refused += 1;
            return Err(SendError::SeqNotIncreasing { previous, got });
        }
        let clamp = self.limiter.limit(cmd.stamp_ns, cmd.v, cmd.omega);
        let wheel = WheelCommand {
            stamp_ns: cmd.stamp_ns,
            seq: cmd.seq,
            left: clamp.left,
            right: clamp.right,
            mode: CommandMode::Drive.code(),
            reserved: 0,
        };
        let receivers = self.publish(wheel).map_err(SendError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }

    fn stop(&mut self, stamp_ns: u64, seq: u64) -> Result<SendReport, StopError> {
        if let Err((previous, got)) = self.accept_seq(seq) {
            self.stats.refused += 1;
            return Err(StopError::SeqNotIncreasing { previous, got });
        }
        // The base brakes on its own; the limiter follows the braking so that a drive
        // command after the stop is limited against where the base then is.
        let clamp = self.limiter.limit(stamp_ns, 0.0, 0.0);
        let wheel = WheelCommand {
            stamp_ns,
            seq,
            left: 0.0,
            right: 0.0,
            mode: CommandMode::Stop.code(),
            reserved: 0,
        };
        let receivers = self.publish(wheel).map_err(StopError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }

    fn feedback(&mut self) -> Result<Option<RobotState>, FeedbackError> {
        let latest = ipc::receive_latest(&self.odometry).map_err(FeedbackError::Transport)?;
        if let Some(s) = latest {
            self.stats.feedback_samples += 1;
            self.last_feedback_ns = Some(s.stamp_ns);
        }
        Ok(latest)
    }

    fn health(&self, now_ns: u64) -> HalHealth {
        if self.send_failed {
            return HalHealth::SendFailed;
        }
        match self.last_feedback_ns {
            None => HalHealth::NoFeedback,
            Some(t) => {
                let age_ns = now_ns.saturating_sub(t);
                if age_ns > self.feedback_timeout_ns {
                    HalHealth::StaleFeedback { age_ns }
                } else {
                    HalHealth::Ok
                }
            }
        }
    }

    fn stats(&self) -> HalStats {
        let mut s = self.stats;
        s.clamps = self.limiter.counters();
        s
    }

    fn backend(&self) -> HalBackend {
        HalBackend::Sim
    }
}
