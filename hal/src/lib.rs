//! The hardware-abstraction layer of basepush and its simulator backend.
//!
//! * [`Hal`]: the trait the daemon writes wheel commands through (send, stop,
//!   feedback, health), with backends chosen by [`HalBackend`] and built by [`open`];
//!   every command passes the base's limits ([`limits`]) and the report says which
//!   limits bit;
//! * [`ipc`]: re-exported from [`basepush_ipc_types::ipc`], where the iceoryx2
//!   plumbing and the quality of service of every stream are defined;
//! * [`config`]: the `[base]` and `[validation]` tables every process that drives
//!   the base reads (the daemon, `basepush eval`, the Tiago bridge);
//! * [`sim`]: [`SimCore`](sim::SimCore), the deterministic simulator (the
//!   `dynamics::World`, the sensor model and the base's command rules) advanced tick
//!   by tick, which `basepush-sim` wraps in iceoryx2 and `basepush eval` runs
//!   in-process.

pub mod api;
mod command_port;
pub mod config;
mod feedback_port;
pub mod limits;
pub mod sim;
mod sim_backend;
pub mod tiago;

/// The iceoryx2 plumbing, defined in [`basepush_ipc_types::ipc`] (re-exported so that
/// the HAL's users find it here too).
pub use basepush_ipc_types::ipc;

pub use api::{
    BaseCommand, FeedbackError, Hal, HalBackend, HalConfig, HalHealth, HalStats, OpenError,
    SendError, SendReport, StopError, open,
};
pub use limits::{ClampCounters, ClampFlags, ClampReport, CommandLimiter};
pub use sim_backend::SimHal;
pub use tiago::TiagoHal;
