//! The `sim` HAL backend: wheel commands to `basepush-sim` over iceoryx2, its wheel
//! odometry back as feedback.

use basepush_ipc_types::WheelCommand;
use basepush_ipc_types::{RobotState, ServiceNames};

use crate::api::{
    BaseCommand, FeedbackError, Hal, HalBackend, HalConfig, HalHealth, HalStats, OpenError,
    SendError, SendReport, StopError,
};
use crate::command_port::CommandPort;
use crate::feedback_port::{FeedbackPort, monotonic_ns};
use crate::limits::CommandLimiter;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, Qos};

/// The simulator backend. Construct it through [`crate::open`].
pub struct SimHal {
    // Ports before their services, services before the node: fields drop in order.
    commands: CommandPort,
    odometry: FeedbackPort,
    _command_service: IpcPubSub<WheelCommand>,
    _odometry_service: IpcPubSub<RobotState>,
    _node: IpcNode,
    stats: HalStats,
}

impl SimHal {
    /// Opens the simulator's command and odometry services under `config.prefix`.
    pub fn open(config: &HalConfig) -> Result<Self, OpenError> {
        let names = ServiceNames::new(config.prefix.clone());
        let node = ipc::create_node(&config.node_name, false)?;
        let cmd_name = names.sim_wheel_command();
        let command_service = ipc::open_service::<WheelCommand>(&node, &cmd_name, Qos::Commands)?;
        let commands = ipc::publisher(&command_service, &cmd_name)?;
        let odo_name = names.robot_odometry();
        let odometry_service = ipc::open_service::<RobotState>(&node, &odo_name, Qos::Samples)?;
        let odometry = ipc::subscriber(&odometry_service, &odo_name)?;
        Ok(Self {
            commands: CommandPort::new(commands, CommandLimiter::new(config.robot, config.period)),
            odometry: FeedbackPort::new(odometry, config.feedback_timeout_ns, monotonic_ns),
            _command_service: command_service,
            _odometry_service: odometry_service,
            _node: node,
            stats: HalStats::default(),
        })
    }
}

impl Hal for SimHal {
    fn send(&mut self, cmd: &BaseCommand) -> Result<SendReport, SendError> {
        self.commands.send(cmd, &mut self.stats)
    }

    fn stop(&mut self, stamp_ns: u64, seq: u64) -> Result<SendReport, StopError> {
        self.commands.stop(stamp_ns, seq, &mut self.stats)
    }

    fn feedback(&mut self) -> Result<Option<RobotState>, FeedbackError> {
        self.odometry.read(&mut self.stats)
    }

    fn health(&self, now_ns: u64) -> HalHealth {
        if self.commands.send_failed() {
            return HalHealth::SendFailed;
        }
        self.odometry.health(now_ns)
    }

    fn stats(&self) -> HalStats {
        let mut s = self.stats;
        s.clamps = self.commands.limiter().counters();
        s
    }

    fn backend(&self) -> HalBackend {
        HalBackend::Sim
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::{HalHealth, open};
    use basepush_dynamics::RobotParams;
    use basepush_ipc_types::{CommandMode, WheelCommand};

    const MS: u64 = 1_000_000;

    fn config(tag: &str) -> HalConfig {
        let prefix = format!("haltest_{}_{tag}", std::process::id());
        HalConfig {
            node_name: format!("{prefix}_hal"),
            prefix,
            ..HalConfig::default()
        }
    }

    fn cmd(seq: u64, v: f64, omega: f64) -> BaseCommand {
        BaseCommand {
            stamp_ns: seq * 100 * MS,
            seq,
            v,
            omega,
            mode: CommandMode::Drive,
        }
    }

    #[test]
    fn commands_leave_limited_and_feedback_sets_the_health() {
        let cfg = config("a");
        let names = ServiceNames::new(cfg.prefix.clone());
        let node = ipc::create_node(&format!("{}_peer", cfg.prefix), false).unwrap();
        let cmd_s =
            ipc::open_service::<WheelCommand>(&node, &names.sim_wheel_command(), Qos::Commands)
                .unwrap();
        let sim_side = ipc::subscriber(&cmd_s, "cmd").unwrap();
        let odo_s =
            ipc::open_service::<RobotState>(&node, &names.robot_odometry(), Qos::Samples).unwrap();
        let odo_pub = ipc::publisher(&odo_s, "odo").unwrap();

        let mut hal = open(&cfg).unwrap();
        assert_eq!(hal.backend(), HalBackend::Sim);
        let r = hal.send(&cmd(0, 0.03, 0.0)).unwrap();
        assert!(!r.clamp.clamped());
        assert_eq!(r.receivers, 1);
        // A jump to 1 m/s is limited to a_max over one period and reported.
        let r = hal.send(&cmd(1, 1.0, 0.0)).unwrap();
        assert!(r.clamp.flags.acceleration);
        assert!((r.clamp.v - (0.03 + 0.05)).abs() < 1e-12);
        let got = ipc::receive_latest(&sim_side).unwrap().unwrap();
        let (wl, wr) = RobotParams::pmb2().wheels_from_body(r.clamp.v, 0.0);
        assert_eq!((got.seq, got.left, got.right), (1, wl, wr));
        assert_eq!(got.mode, CommandMode::Drive.code());
        // Refused before sending: not a number, or the sequence going backwards.
        assert!(matches!(
            hal.send(&cmd(2, f64::NAN, 0.0)),
            Err(SendError::NonFinite { field: "v", .. })
        ));
        assert!(matches!(
            hal.send(&cmd(1, 0.0, 0.0)),
            Err(SendError::SeqNotIncreasing {
                previous: 1,
                got: 1
            })
        ));
        let r = hal.stop(300 * MS, 3).unwrap();
        assert_eq!(r.receivers, 1);
        let got = ipc::receive_latest(&sim_side).unwrap().unwrap();
        assert_eq!(got.mode, CommandMode::Stop.code());
        let s = hal.stats();
        assert_eq!(
            (s.clamps.commands, s.clamps.acceleration, s.refused),
            (3, 2, 2)
        );

        assert_eq!(hal.health(0), HalHealth::NoFeedback);
        let odo = RobotState {
            stamp_ns: 1_000 * MS,
            source: basepush_ipc_types::RobotSource::Odometry.code(),
            ..RobotState::default()
        };
        ipc::send(&odo_pub, odo).unwrap();
        assert_eq!(hal.feedback().unwrap(), Some(odo));
        assert_eq!(hal.health(1_100 * MS), HalHealth::Ok);
        assert!(
            matches!(hal.health(2_000 * MS), HalHealth::StaleFeedback { age_ns } if age_ns == 1_000 * MS)
        );
        assert!(hal.health(2_000 * MS).is_fault());

        // issue 17: a stray publisher on the odometry service is refused at
        // connection while the simulator's is live (the service admits one); the
        // HAL's source latch (ipc_types::SourceLatch, tested there) would still
        // ignore one whose predecessor died.
        assert!(matches!(
            ipc::publisher(&odo_s, "stray"),
            Err(ipc::IpcError::Publisher { .. })
        ));
        assert_eq!(hal.stats().feedback_rejected, 0);
        // and a future stamp from the followed one does not count as fresh
        let ahead = RobotState {
            stamp_ns: 60_000 * MS,
            seq: 1,
            ..odo
        };
        ipc::send(&odo_pub, ahead).unwrap();
        assert_eq!(hal.feedback().unwrap(), Some(ahead));
        assert!(matches!(
            hal.health(1_100 * MS),
            HalHealth::FutureFeedback { .. }
        ));
    }

    #[test]
    fn the_backend_is_chosen_by_configuration_and_bad_periods_are_named() {
        let mut cfg = config("b");
        cfg.backend = HalBackend::Tiago;
        let hal = open(&cfg).unwrap();
        assert_eq!(hal.backend(), HalBackend::Tiago);
        // No bridge runs: a fault, never a healthy link.
        assert!(hal.health(0).is_fault());
        let mut cfg = config("c");
        cfg.period = 0.0;
        let e = open(&cfg).err().unwrap();
        assert!(e.to_string().contains("period"), "{e}");
        assert_eq!("tiago".parse::<HalBackend>(), Ok(HalBackend::Tiago));
        assert!("ros".parse::<HalBackend>().is_err());
    }
}
