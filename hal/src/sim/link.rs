//! [`SimLink`]: the `sim` HAL backend for a [`SimCore`](super::SimCore) in the same
//! process, as `basepush eval` runs it.
//!
//! It is [`SimHal`](crate::SimHal) without the shared memory: the same
//! [`CommandShaper`] (refusals, sequence check, the base's limits, the conversion to
//! wheel speeds) and the same feedback-age health, so that a command stream written
//! through it leaves with the bits `SimHal` would have published. The caller moves
//! the values: [`SimLink::deliver_feedback`] with the odometry a tick delivered
//! (what `SimHal`'s subscriber would have received), and [`SimLink::take_command`]
//! for the wheel command to [`submit`](super::SimCore::submit).

use basepush_ipc_types::{RobotState, WheelCommand};

use crate::api::{
    BaseCommand, FeedbackError, Hal, HalBackend, HalConfig, HalHealth, HalStats, OpenError,
    SendError, SendReport, StopError,
};
use crate::command_port::CommandShaper;
use crate::feedback_port::feedback_health;
use crate::limits::CommandLimiter;

/// The in-process simulator link: [`SimHal`](crate::SimHal) without the shared
/// memory. It runs the same [`CommandShaper`] (refusals, sequence check, the base's
/// limits, the conversion to wheel speeds) and the same feedback-age health, so a
/// command stream written through it leaves with the bits `SimHal` would publish.
/// The caller moves the values: [`SimLink::deliver_feedback`] with the odometry a
/// tick delivered, [`SimLink::take_command`] for the command to submit.
#[derive(Debug, Clone)]
pub struct SimLink {
    shaper: CommandShaper,
    outbox: Option<WheelCommand>,
    pending_feedback: Option<RobotState>,
    last_feedback_ns: Option<u64>,
    feedback_timeout_ns: u64,
    stats: HalStats,
}

impl SimLink {
    /// A link with the limits, period and feedback timeout of `config` (its prefix
    /// and node name are not used: nothing leaves the process).
    pub fn new(config: &HalConfig) -> Result<Self, OpenError> {
        if !(config.period.is_finite() && config.period > 0.0) {
            return Err(OpenError::InvalidConfig {
                key: "period",
                value: config.period.to_string(),
                allowed: "a finite number of seconds > 0",
            });
        }
        Ok(Self {
            shaper: CommandShaper::new(CommandLimiter::new(config.robot, config.period)),
            outbox: None,
            pending_feedback: None,
            last_feedback_ns: None,
            feedback_timeout_ns: config.feedback_timeout_ns,
            stats: HalStats::default(),
        })
    }

    /// Hands the link the odometry samples that arrived since the last call, oldest
    /// first. Like `SimHal`'s latest-value subscriber, only the newest one counts.
    pub fn deliver_feedback(&mut self, odometry: &[RobotState]) {
        if let Some(s) = odometry.last() {
            self.pending_feedback = Some(*s);
        }
    }

    /// The wheel command written since the last call, if any.
    pub fn take_command(&mut self) -> Option<WheelCommand> {
        self.outbox.take()
    }
}

impl Hal for SimLink {
    fn send(&mut self, cmd: &BaseCommand) -> Result<SendReport, SendError> {
        let (wheel, clamp) = self.shaper.drive(cmd, &mut self.stats)?;
        self.outbox = Some(wheel);
        Ok(SendReport {
            clamp,
            receivers: 1,
        })
    }

    fn stop(&mut self, stamp_ns: u64, seq: u64) -> Result<SendReport, StopError> {
        let (wheel, clamp) = self
            .shaper
            .stop(stamp_ns, seq, &mut self.stats)
            .map_err(|(previous, got)| StopError::SeqNotIncreasing { previous, got })?;
        self.outbox = Some(wheel);
        Ok(SendReport {
            clamp,
            receivers: 1,
        })
    }

    fn feedback(&mut self) -> Result<Option<RobotState>, FeedbackError> {
        let latest = self.pending_feedback.take();
        if let Some(s) = latest {
            self.stats.feedback_samples += 1;
            self.last_feedback_ns = Some(s.stamp_ns);
        }
        Ok(latest)
    }

    fn health(&self, now_ns: u64) -> HalHealth {
        feedback_health(self.last_feedback_ns, now_ns, self.feedback_timeout_ns)
    }

    fn stats(&self) -> HalStats {
        let mut s = self.stats;
        s.clamps = self.shaper.limiter().counters();
        s
    }

    fn backend(&self) -> HalBackend {
        HalBackend::Sim
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_dynamics::RobotParams;
    use basepush_ipc_types::CommandMode;

    const MS: u64 = 1_000_000;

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
    fn commands_are_limited_like_the_published_ones_and_feedback_sets_the_health() {
        let mut link = SimLink::new(&HalConfig::default()).unwrap();
        assert_eq!(link.take_command(), None);
        link.send(&cmd(0, 0.03, 0.0)).unwrap();
        let r = link.send(&cmd(1, 1.0, 0.0)).unwrap();
        // a_max = 0.5 m/s² over one 0.1 s period from 0.03 m/s.
        assert!(r.clamp.flags.acceleration);
        assert!((r.clamp.v - 0.08).abs() < 1e-12);
        let w = link.take_command().unwrap();
        let (l, rt) = RobotParams::pmb2().wheels_from_body(r.clamp.v, 0.0);
        assert_eq!((w.seq, w.left, w.right), (1, l, rt));
        assert_eq!(link.take_command(), None, "taken once");
        assert!(matches!(
            link.send(&cmd(1, 0.0, 0.0)),
            Err(SendError::SeqNotIncreasing {
                previous: 1,
                got: 1
            })
        ));
        link.stop(200 * MS, 2).unwrap();
        assert_eq!(link.take_command().unwrap().mode, CommandMode::Stop.code());

        assert_eq!(link.health(0), HalHealth::NoFeedback);
        let odo = |t: u64| RobotState {
            stamp_ns: t * MS,
            ..RobotState::default()
        };
        link.deliver_feedback(&[odo(100), odo(120)]);
        assert_eq!(link.feedback().unwrap(), Some(odo(120)));
        assert_eq!(link.feedback().unwrap(), None);
        assert_eq!(link.health(200 * MS), HalHealth::Ok);
        assert!(link.health(700 * MS).is_fault());
        let s = link.stats();
        assert_eq!(
            (s.clamps.commands, s.refused, s.feedback_samples),
            (3, 1, 1)
        );
    }
}
