//! The interface between the real-time runtime and the control law.
//!
//! The runtime validates every input (DESIGN.md §8) before it gets here, decides
//! freshness, and converts the body command to wheel speeds through the HAL. The
//! controller owns the task state machine and the MPC. [`Controller::cycle`] must not
//! allocate, lock, log or block.

use basepush_ipc_types::{CommandMode, ContactState, ObjectState, Plan, PushGoal, RobotState};
use basepush_ipc_types::{SafeStopReason, TaskState};

/// What the runtime hands the controller each cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleInput {
    /// The cycle's time on the injected clock, ns (the tick's time in lockstep).
    pub now_ns: u64,
    /// The newest accepted robot state, if any was ever accepted.
    pub robot: Option<RobotState>,
    /// The newest accepted object state, if any was ever accepted.
    pub object: Option<ObjectState>,
    /// The newest accepted goal, if any. A goal with a new `id` restarts the task.
    pub goal: Option<PushGoal>,
    /// The robot state is older than the configured age (→ safe stop).
    pub robot_stale: bool,
    /// The object state is older than the configured age (→ safe stop).
    pub object_stale: bool,
    /// The HAL reports a fault (→ safe stop).
    pub hal_fault: bool,
    /// An input was rejected by validation this cycle.
    pub rejected_input: bool,
    /// Shutdown was requested: stop within the base's limits.
    pub shutdown: bool,
    /// Wall-clock budget for the MPC this cycle, ns; `None` in lockstep, where only
    /// iteration caps bound the solver so that runs are deterministic.
    pub solve_budget_ns: Option<u64>,
}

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
