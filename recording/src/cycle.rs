//! What `basepushd --record` writes: one [`CycleRecord`] per control cycle and one
//! [`RunInfo`] at start.
//!
//! The records mirror `daemon::controller::{CycleInput, CycleOutput}` field for field,
//! with enumerations as their `u32` wire codes, so that this crate does not depend on
//! the daemon (the daemon depends on it). The conversions live next to those types.

use basepush_ipc_types::{ObjectState, Plan, PushGoal, RobotState, WheelCommand};

use crate::json_struct;
use crate::messages::Payload;

/// The daemon's configuration and version, written once before the first cycle.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunInfo {
    /// Monotonic time the run started, ns.
    pub stamp_ns: u64,
    /// `basepushd`'s package version.
    pub version: String,
    /// The build's git revision when known, else empty.
    pub git_revision: String,
    /// The full effective configuration (after CLI overrides), as TOML.
    pub config_toml: String,
    /// `"realtime"` or `"lockstep"`.
    pub clock: String,
    /// Control period, ns.
    pub period_ns: u64,
}

json_struct!(RunInfo, "basepush::RunInfo", {
    stamp_ns, version, git_revision, config_toml, clock, period_ns
});

impl Payload for RunInfo {
    const SCHEMA_NAME: &'static str = "basepush::RunInfo";
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

/// What the controller was given in one cycle (`CycleInput`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InputRecord {
    /// The cycle's time on the injected clock, ns.
    pub now_ns: u64,
    /// Newest accepted robot state.
    pub robot: Option<RobotState>,
    /// Newest accepted object state.
    pub object: Option<ObjectState>,
    /// Newest accepted goal.
    pub goal: Option<PushGoal>,
    /// Robot state too old.
    pub robot_stale: bool,
    /// Object state too old.
    pub object_stale: bool,
    /// HAL fault.
    pub hal_fault: bool,
    /// An input was rejected this cycle.
    pub rejected_input: bool,
    /// Shutdown requested.
    pub shutdown: bool,
    /// The MPC's wall-clock budget, ns (`None` in lockstep).
    pub solve_budget_ns: Option<u64>,
}

json_struct!(InputRecord, "basepush::CycleInput", {
    now_ns, robot, object, goal, robot_stale, object_stale, hal_fault, rejected_input,
    shutdown, solve_budget_ns
});

/// What the controller returned in one cycle (`CycleOutput`), codes as `u32`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OutputRecord {
    /// Commanded forward velocity, m/s.
    pub v: f64,
    /// Commanded yaw rate, rad/s.
    pub omega: f64,
    /// `CommandMode` code.
    pub mode: u32,
    /// `TaskState` code.
    pub task: u32,
    /// `ContactState` code.
    pub contact: u32,
    /// `SafeStopReason` code.
    pub safe_stop_reason: u32,
    /// Wall-clock MPC solve time, ns (a measurement: replay does not compare it).
    pub solve_ns: u64,
    /// QP iterations.
    pub qp_iterations: u32,
    /// MPC cost.
    pub cost: f64,
    /// The MPC's result was used.
    pub mpc_ok: bool,
    /// QPs the MPC started (where its budget stopped it, for replay).
    pub qps_started: u32,
    /// The deadline cut the last started QP.
    pub qp_cut: bool,
    /// Interior-point iterations of that QP when it was cut.
    pub qp_cut_at: u32,
    /// Box distance to the goal, m.
    pub distance_to_goal: f64,
    /// Box heading error, rad.
    pub yaw_error: f64,
    /// Contact losses since start.
    pub contact_losses: u64,
    /// Touches outside engage/push since start.
    pub approach_touches: u64,
    /// The predicted plan.
    pub plan: Plan,
}

json_struct!(OutputRecord, "basepush::CycleOutput", {
    v, omega, mode, task, contact, safe_stop_reason, solve_ns, qp_iterations, cost,
    mpc_ok, qps_started, qp_cut, qp_cut_at, distance_to_goal, yaw_error, contact_losses,
    approach_touches, plan
});

/// One control cycle as the daemon saw it: when it woke and read, what it read, what
/// the controller answered, and the command that went out. `cycle` counts from 1
/// without holes; a hole in a recording means records were dropped there.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleRecord {
    /// Cycle number since start, from 0.
    pub cycle: u64,
    /// Monotonic time the cycle woke up, ns (wall clock even in lockstep: for latency).
    pub wake_ns: u64,
    /// Monotonic time the inputs were read, ns.
    pub read_ns: u64,
    /// Monotonic time the command was written, ns.
    pub command_ns: u64,
    /// The controller's input.
    pub input: InputRecord,
    /// The controller's output.
    pub output: OutputRecord,
    /// The command the cycle handed to the HAL (after the runtime's own safe-stop
    /// and deadline overrides), as wheel speeds of the configured kinematics; the
    /// HAL's velocity and acceleration limiter may still clamp what reaches the base.
    pub command: WheelCommand,
}

json_struct!(CycleRecord, "basepush::CycleRecord", {
    cycle, wake_ns, read_ns, command_ns, input, output, command
});

impl Payload for CycleRecord {
    const SCHEMA_NAME: &'static str = "basepush::CycleRecord";
    fn stamp_ns(&self) -> u64 {
        self.input.now_ns
    }
}

/// The topic of [`CycleRecord`]s under a service prefix.
pub fn cycle_topic(prefix: &str) -> String {
    format!("{prefix}/basepushd/cycle")
}

/// The topic of the [`RunInfo`] under a service prefix.
pub fn run_info_topic(prefix: &str) -> String {
    format!("{prefix}/basepushd/run_info")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::JsonField;

    #[test]
    fn cycle_record_round_trips() {
        let rec = CycleRecord {
            cycle: 3,
            wake_ns: 10,
            read_ns: 11,
            command_ns: 12,
            input: InputRecord {
                now_ns: 300_000_000,
                robot: Some(RobotState {
                    seq: 4,
                    ..RobotState::default()
                }),
                object: None,
                goal: Some(PushGoal {
                    id: 9,
                    pos_tolerance: 0.05,
                    ..PushGoal::default()
                }),
                solve_budget_ns: Some(80_000_000),
                shutdown: true,
                ..InputRecord::default()
            },
            output: OutputRecord {
                v: 0.3,
                distance_to_goal: f64::NAN,
                ..OutputRecord::default()
            },
            command: WheelCommand::default(),
        };
        let back = CycleRecord::from_json(&rec.to_json()).unwrap();
        assert_eq!(back.input, rec.input);
        assert!(back.output.distance_to_goal.is_nan());
        assert_eq!(back.output.v, 0.3);
        let info = RunInfo {
            version: "0.1.0".into(),
            config_toml: "period_ms = 100\n".into(),
            ..RunInfo::default()
        };
        assert_eq!(RunInfo::from_json(&info.to_json()).unwrap(), info);
    }
}
