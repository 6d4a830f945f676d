//! basepushd's library: the controller (task state machine + SQP-MPC) and the
//! real-time runtime that runs it behind iceoryx2.
//!
//! The controller lives here, not in the binary, so that `basepush eval` and the
//! benchmarks run exactly the code the daemon runs.

pub mod config;
pub mod controller;
pub mod cycle_input;
pub mod mpc;
pub mod runtime;
pub mod safe_stop;
pub mod task;
