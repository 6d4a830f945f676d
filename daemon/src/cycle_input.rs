//! What the runtime hands the control law each cycle: the validated inputs and their
//! health. Its own module so that the task state machine and the controller both use
//! it without the task logic depending on the controller.

use basepush_ipc_types::{ObjectState, PushGoal, RobotState};

use crate::mpc::SolveStops;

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
    /// An input was rejected by validation this cycle. Information only (recorded,
    /// replayed): a rejected sample never stops the task; the stream's last valid
    /// sample stays in `robot`/`object`/`goal` until it goes stale.
    pub rejected_input: bool,
    /// Shutdown was requested: stop within the base's limits.
    pub shutdown: bool,
    /// Wall-clock budget for the MPC this cycle, ns; `None` in lockstep, where only
    /// iteration caps bound the solver so that runs are deterministic.
    pub solve_budget_ns: Option<u64>,
    /// Replay only: stop the MPC where the recorded cycle's solve stopped
    /// ([`CycleOutput::solve_stops`](crate::controller::CycleOutput::solve_stops)) instead of at `solve_budget_ns`, so that a
    /// budget-limited realtime cycle repeats bit for bit without the wall clock.
    /// `None` in live runs.
    pub solve_stops: Option<SolveStops>,
}
