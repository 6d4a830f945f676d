//! What every HAL backend does with a command before it leaves the process: refuse
//! non-finite values and sequence numbers that do not increase, limit it to the
//! base's speeds and accelerations, and publish the resulting [`WheelCommand`] on the
//! backend's iceoryx2 command port. The backends differ only in where the port
//! points and in how they judge health.

use basepush_ipc_types::{CommandMode, SeqGuard, ValidationError, WheelCommand};

use crate::api::{BaseCommand, HalHealth, HalStats, SendError, SendReport, StopError};
use crate::ipc::{self, IpcPublisher};
use crate::limits::CommandLimiter;

/// A limited, sequence-checked command publisher shared by the backends.
pub(crate) struct CommandPort {
    publisher: IpcPublisher<WheelCommand>,
    limiter: CommandLimiter,
    seq: SeqGuard,
    send_failed: bool,
}

impl CommandPort {
    /// A port publishing on `publisher`, limiting with `limiter`.
    pub(crate) fn new(publisher: IpcPublisher<WheelCommand>, limiter: CommandLimiter) -> Self {
        Self {
            publisher,
            limiter,
            seq: SeqGuard::new(),
            send_failed: false,
        }
    }

    /// Whether the last publish failed.
    pub(crate) fn send_failed(&self) -> bool {
        self.send_failed
    }

    /// The limiter (for its counters).
    pub(crate) fn limiter(&self) -> &CommandLimiter {
        &self.limiter
    }

    fn accept_seq(&mut self, seq: u64) -> Result<(), (u64, u64)> {
        match self.seq.accept(seq) {
            Ok(()) => Ok(()),
            Err(ValidationError::SeqNotIncreasing { previous, got }) => Err((previous, got)),
            Err(_) => Err((seq, seq)),
        }
    }

    fn publish(
        &mut self,
        wheel: WheelCommand,
        stats: &mut HalStats,
    ) -> Result<usize, iceoryx2::port::SendError> {
        match ipc::send(&self.publisher, wheel) {
            Ok(n) => {
                self.send_failed = false;
                Ok(n)
            }
            Err(e) => {
                self.send_failed = true;
                stats.send_failures += 1;
                Err(e)
            }
        }
    }

    /// Sends a drive command (a Stop-mode command goes to [`CommandPort::stop`]).
    pub(crate) fn send(
        &mut self,
        cmd: &BaseCommand,
        stats: &mut HalStats,
    ) -> Result<SendReport, SendError> {
        if cmd.mode == CommandMode::Stop {
            return self
                .stop(cmd.stamp_ns, cmd.seq, stats)
                .map_err(|e| match e {
                    StopError::SeqNotIncreasing { previous, got } => {
                        SendError::SeqNotIncreasing { previous, got }
                    }
                    StopError::Transport(t) => SendError::Transport(t),
                });
        }
        for (field, value) in [("v", cmd.v), ("omega", cmd.omega)] {
            if !value.is_finite() {
                stats.refused += 1;
                return Err(SendError::NonFinite { field, value });
            }
        }
        if let Err((previous, got)) = self.accept_seq(cmd.seq) {
            stats.refused += 1;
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
        let receivers = self.publish(wheel, stats).map_err(SendError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }

    /// Sends a Stop: the base (simulator or bridge) ramps to rest within its limits;
    /// the limiter follows that braking so that a later drive command is limited
    /// against where the base then is.
    pub(crate) fn stop(
        &mut self,
        stamp_ns: u64,
        seq: u64,
        stats: &mut HalStats,
    ) -> Result<SendReport, StopError> {
        if let Err((previous, got)) = self.accept_seq(seq) {
            stats.refused += 1;
            return Err(StopError::SeqNotIncreasing { previous, got });
        }
        let clamp = self.limiter.limit(stamp_ns, 0.0, 0.0);
        let wheel = WheelCommand {
            stamp_ns,
            seq,
            left: 0.0,
            right: 0.0,
            mode: CommandMode::Stop.code(),
            reserved: 0,
        };
        let receivers = self.publish(wheel, stats).map_err(StopError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }
}

/// Health from the age of the newest feedback sample: none yet, too old, or fine.
pub(crate) fn feedback_health(last_ns: Option<u64>, now_ns: u64, timeout_ns: u64) -> HalHealth {
    match last_ns {
        None => HalHealth::NoFeedback,
        Some(t) => {
            let age_ns = now_ns.saturating_sub(t);
            if age_ns > timeout_ns {
                HalHealth::StaleFeedback { age_ns }
            } else {
                HalHealth::Ok
            }
        }
    }
}
