//! What the controller writes each cycle: [`CycleOutput`], and the code wrappers that
//! give its enum fields a default so that it can be pre-allocated.

use basepush_ipc_types::{CommandMode, ContactState, Plan, SafeStopReason, TaskState};

use crate::mpc::SolveStops;

/// What the controller returns each cycle. Pre-allocated by the runtime and
/// overwritten in place.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutput {
    /// Commanded forward velocity, m/s.
    pub v: f64,
    /// Commanded yaw rate, rad/s.
    pub omega: f64,
    /// Drive or stop.
    pub mode: CommandModeCode,
    /// Task state after this cycle.
    pub task: TaskStateCode,
    /// Contact as the controller sees it.
    pub contact: ContactStateCode,
    /// Why the task is in safe stop ([`SafeStopReason::None`] otherwise).
    pub safe_stop_reason: SafeStopReasonCode,
    /// Wall-clock time of this cycle's MPC solve, ns (0 when the MPC did not run).
    pub solve_ns: u64,
    /// QP iterations this cycle, summed over SQP iterations.
    pub qp_iterations: u32,
    /// MPC cost of the accepted solution.
    pub cost: f64,
    /// Whether the MPC's result was used (false: the fallback command was sent).
    pub mpc_ok: bool,
    /// Where the MPC stopped (QPs started, a QP cut by the deadline); default when the
    /// MPC did not run.
    pub solve_stops: SolveStops,
    /// Box distance to the goal, m (NaN without goal or object).
    pub distance_to_goal: f64,
    /// Box heading error to the goal, rad (NaN without goal or object).
    pub yaw_error: f64,
    /// Contact losses during push, since start.
    pub contact_losses: u64,
    /// Times the robot touched the box outside engage/push, since start.
    pub approach_touches: u64,
    /// The predicted plan (len 0 when the MPC did not run).
    pub plan: Plan,
}

macro_rules! code_wrapper {
    ($(#[$m:meta])* $name:ident, $inner:ty, $default:expr) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $name(pub $inner);
        impl Default for $name {
            fn default() -> Self {
                Self($default)
            }
        }
    };
}

code_wrapper!(
    /// A [`CommandMode`] with a default (Stop).
    CommandModeCode, CommandMode, CommandMode::Stop
);
code_wrapper!(
    /// A [`TaskState`] with a default (Idle).
    TaskStateCode, TaskState, TaskState::Idle
);
code_wrapper!(
    /// A [`ContactState`] with a default (Unknown).
    ContactStateCode, ContactState, ContactState::Unknown
);
code_wrapper!(
    /// A [`SafeStopReason`] with a default (None).
    SafeStopReasonCode, SafeStopReason, SafeStopReason::None
);
