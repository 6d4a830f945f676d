//! The real-time runtime of `basepushd` (docs/design.md §6, issue 5): the injected clock,
//! the loop body, the deadline monitor, the watchdogs and the telemetry path.
//!
//! ```text
//!  control thread (pinned, SCHED_FIFO)           telemetry thread (normal)
//!  Clock::next_tick ─► Inputs::drain ─► validate     ┌─► tracing (throttled)
//!  ─► ControlLaw::cycle ─► CommandSink::send ─► ring ┼─► ControllerStatus, Plan
//!                                                    └─► sd_notify WATCHDOG=1
//! ```
//!
//! The loop body ([`cycle::LoopCore::cycle`]) is generic over the control law, the
//! input source, the command sink and the clock, so that the very same code runs
//! over iceoryx2 in the daemon, over in-memory sources in the allocation test, and
//! against an in-process simulator in [`harness::SimHarness`] (what `basepush eval`
//! runs, bit-identical to the daemon in lockstep).

pub mod clock;
pub mod cycle;
pub mod daemon;
pub mod harness;
pub mod law;
pub mod monitor;
pub mod os;
pub mod ports;
pub mod telemetry;

use basepush_hal::BaseCommand;
use basepush_ipc_types::{ObjectState, PushGoal, RobotState};

use crate::controller::{CycleInput, CycleOutput};

pub use clock::{Clock, LockstepClock, MonotonicClock, Tick, TickSource, Wait};
pub use cycle::{CoreSettings, LoopCore, Verdict};
pub use monitor::{DeadlineCounters, DeadlineMonitor, TimingStats};
pub use telemetry::{Counters, Telemetry, TelemetryWorker};

/// The control law the runtime runs each cycle (the task state machine and MPC).
///
/// Implementations must not allocate, lock, log or block.
pub trait ControlLaw {
    /// One cycle: read `input`, overwrite `out`.
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput);
}

/// One inbound sample, before validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sample {
    /// A robot state.
    Robot(RobotState),
    /// An object state.
    Object(ObjectState),
    /// A goal.
    Goal(PushGoal),
}

/// Who published a sample: iceoryx2's unique publisher id (a restarted process has
/// a new one), or [`Origin::LOCAL`] for in-process sources. Sequence numbers are
/// checked per origin, so one publisher's numbers never block another's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Origin(pub u128);

impl Origin {
    /// The one source of an in-process input (the harness, tests).
    pub const LOCAL: Origin = Origin(0);
}

/// Where the loop reads its samples from.
pub trait Inputs {
    /// Hands every sample received since the last call to `f`, with its publisher,
    /// oldest first per stream. Must not block or allocate.
    fn drain(&mut self, f: &mut dyn FnMut(Origin, Sample));

    /// Receive calls that failed (a broken connection) since start; in-memory sources
    /// never fail.
    fn receive_errors(&self) -> u64 {
        0
    }
}

/// A HAL write failure: a static message so that it can travel without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SinkError(pub &'static str);

/// Where the loop writes its commands: the HAL ([`ports::HalSink`]), which limits
/// them, converts them to wheel speeds and sends them.
pub trait CommandSink {
    /// Writes one command; [`CommandMode::Stop`](basepush_ipc_types::CommandMode)
    /// asks the base to come to rest within its limits. Must not block or allocate.
    fn send(&mut self, cmd: &BaseCommand) -> Result<(), SinkError>;

    /// Whether the backend is healthy at `now_ns` (false → safe stop).
    fn healthy(&mut self, now_ns: u64) -> bool;

    /// Feedback receive calls that failed since start.
    fn feedback_errors(&self) -> u64 {
        0
    }

    /// Commands the base's limits changed since start.
    fn clamped_commands(&self) -> u64 {
        0
    }
}
