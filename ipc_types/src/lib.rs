//! Zero-copy payloads exchanged by every basepush process over iceoryx2, and the
//! names of the services that carry them.
//!
//! Every payload is `#[repr(C)]`, fixed size, free of heap and pointers, and derives
//! [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend). Each carries a monotonic
//! `stamp_ns` (nanoseconds on the producer's `CLOCK_MONOTONIC`, or on the simulator's
//! clock in lockstep) and a per-publisher sequence number `seq`.
//!
//! Enumerations travel as `u32` codes, never as Rust `enum`s: shared memory is written
//! by other processes, and an out-of-range discriminant in a Rust enum would be
//! undefined behaviour. Each code has a typed view (`TaskState::from_code`, …) that
//! rejects unknown values.
//!
//! Besides the payloads this crate holds what every process must do the same way:
//! their validation, the service names, the iceoryx2 plumbing that opens every
//! service with one quality of service ([`ipc`]), and the clock stamps are read on
//! ([`clock`]). iceoryx2 matches a service's payload by its type name, so every
//! process must use these very types.

pub mod clock;
mod codes;
pub mod ipc;
pub mod layout;
mod payloads;
mod services;
mod validate;

pub use codes::{CommandMode, ContactState, ObjectSource, RobotSource, SafeStopReason, TaskState};
pub use payloads::BridgeHeartbeat;
pub use payloads::{
    ControllerStatus, LatencyStats, LockstepTick, ObjectState, PLAN_MAX_LEN, Plan, Pose2, PushGoal,
    RobotState, SimTruth, Twist2, WheelCommand,
};
pub use services::{DEFAULT_PREFIX, ServiceNames};
pub use validate::{InputBounds, SeqGuard, SourceLatch, StampCheck, Validate, ValidationError};
