//! What every HAL backend does with a command before it leaves the process: refuse
//! non-finite values and sequence numbers that do not increase, limit it to the
//! base's speeds and accelerations, and publish the resulting [`WheelCommand`] on the
//! backend's iceoryx2 command port. The backends differ only in where the port
//! points and in how they judge health.

use basepush_ipc_types::{CommandMode, SeqGuard, ValidationError, WheelCommand};

use crate::api::{BaseCommand, HalStats, SendError, SendReport, StopError};
use crate::limits::{ClampReport, CommandLimiter};
use basepush_ipc_types::ipc::{self, IpcPublisher};

/// What every backend does to a command before it leaves: refuse non-finite values
/// and sequence numbers that do not increase, limit it to the base's speeds and
/// accelerations, and turn it into the [`WheelCommand`] that goes out.
///
/// The iceoryx2 backends ([`crate::SimHal`], [`crate::TiagoHal`]) publish its output; the in-process simulator link
/// ([`crate::sim::SimLink`]) hands it to a [`SimCore`](crate::sim::SimCore) in the
/// same process. Both therefore send the same bits for the same command stream.
/// Neither method allocates or blocks.
#[derive(Debug, Clone)]
pub struct CommandShaper {
    limiter: CommandLimiter,
    seq: SeqGuard,
}

impl CommandShaper {
    /// A shaper limiting with `limiter`.
    pub fn new(limiter: CommandLimiter) -> Self {
        Self {
            limiter,
            seq: SeqGuard::new(),
        }
    }

    /// The limiter (for its counters).
    pub fn limiter(&self) -> &CommandLimiter {
        &self.limiter
    }

    fn accept_seq(&mut self, seq: u64) -> Result<(), (u64, u64)> {
        match self.seq.accept(seq) {
            Ok(()) => Ok(()),
            Err(ValidationError::SeqNotIncreasing { previous, got }) => Err((previous, got)),
            Err(_) => Err((seq, seq)),
        }
    }

    /// The wheel command for a drive command, or why it is refused (counted in
    /// `stats.refused`). A Stop-mode command goes to [`CommandShaper::stop`].
    pub fn drive(
        &mut self,
        cmd: &BaseCommand,
        stats: &mut HalStats,
    ) -> Result<(WheelCommand, ClampReport), SendError> {
        if cmd.mode == CommandMode::Stop {
            return self
                .stop(cmd.stamp_ns, cmd.seq, stats)
                .map_err(|(previous, got)| SendError::SeqNotIncreasing { previous, got });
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
        Ok((wheel, clamp))
    }

    /// The wheel command of a Stop: the base (simulator or bridge) ramps to rest
    /// within its limits; the limiter follows that braking so that a later drive
    /// command is limited against where the base then is. `Err((previous, got))`:
    /// the sequence number did not increase (counted in `stats.refused`).
    pub fn stop(
        &mut self,
        stamp_ns: u64,
        seq: u64,
        stats: &mut HalStats,
    ) -> Result<(WheelCommand, ClampReport), (u64, u64)> {
        if let Err(e) = self.accept_seq(seq) {
            stats.refused += 1;
            return Err(e);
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
        Ok((wheel, clamp))
    }
}

/// A [`CommandShaper`] publishing on an iceoryx2 port: the command path of the
/// backends that talk to another process.
pub(crate) struct CommandPort {
    publisher: IpcPublisher<WheelCommand>,
    shaper: CommandShaper,
    send_failed: bool,
}

impl CommandPort {
    /// A port publishing on `publisher`, limiting with `limiter`.
    pub(crate) fn new(publisher: IpcPublisher<WheelCommand>, limiter: CommandLimiter) -> Self {
        Self {
            publisher,
            shaper: CommandShaper::new(limiter),
            send_failed: false,
        }
    }

    /// Whether the last publish failed.
    pub(crate) fn send_failed(&self) -> bool {
        self.send_failed
    }

    /// The limiter (for its counters).
    pub(crate) fn limiter(&self) -> &CommandLimiter {
        self.shaper.limiter()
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

    /// Sends a drive command (a Stop-mode command is sent as a stop).
    pub(crate) fn send(
        &mut self,
        cmd: &BaseCommand,
        stats: &mut HalStats,
    ) -> Result<SendReport, SendError> {
        let (wheel, clamp) = self.shaper.drive(cmd, stats)?;
        let receivers = self.publish(wheel, stats).map_err(SendError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }

    /// Sends a Stop (see [`CommandShaper::stop`]).
    pub(crate) fn stop(
        &mut self,
        stamp_ns: u64,
        seq: u64,
        stats: &mut HalStats,
    ) -> Result<SendReport, StopError> {
        let (wheel, clamp) = self
            .shaper
            .stop(stamp_ns, seq, stats)
            .map_err(|(previous, got)| StopError::SeqNotIncreasing { previous, got })?;
        let receivers = self.publish(wheel, stats).map_err(StopError::Transport)?;
        Ok(SendReport { clamp, receivers })
    }
}
