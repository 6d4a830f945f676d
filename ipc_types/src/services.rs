//! Every service name, in one place. Names carry a prefix so that several simulators,
//! daemons and tests can share one host without seeing each other.

/// The prefix used when none is configured.
pub const DEFAULT_PREFIX: &str = "basepush";

/// The service names under one prefix.
///
/// ```
/// let names = basepush_ipc_types::ServiceNames::new("test42");
/// assert_eq!(names.robot_state(), "test42/robot_state");
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

impl ServiceNames {
    /// Names under `prefix` (no trailing slash).
    pub fn new(prefix: impl Into<String>) -> Self {
        Self {
            prefix: prefix.into(),
        }
    }

    /// The prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    fn name(&self, leaf: &str) -> String {
        format!("{}/{}", self.prefix, leaf)
    }

    /// [`RobotState`](crate::RobotState) from motion capture (or the simulator's imitation).
    pub fn robot_state(&self) -> String {
        self.name("robot_state")
    }
    /// [`RobotState`](crate::RobotState) from wheel odometry.
    pub fn robot_odometry(&self) -> String {
        self.name("robot_odometry")
    }
    /// [`ObjectState`](crate::ObjectState) of the pushed box.
    pub fn object_state(&self) -> String {
        self.name("object_state")
    }
    /// [`PushGoal`](crate::PushGoal) for the controller.
    pub fn push_goal(&self) -> String {
        self.name("push_goal")
    }
    /// [`ControllerStatus`](crate::ControllerStatus) from the daemon.
    pub fn controller_status(&self) -> String {
        self.name("controller_status")
    }
    /// [`Plan`](crate::Plan) from the daemon.
    pub fn plan(&self) -> String {
        self.name("plan")
    }
    /// [`WheelCommand`](crate::WheelCommand) to the simulator backend.
    pub fn sim_wheel_command(&self) -> String {
        self.name("sim/wheel_command")
    }
    /// [`SimTruth`](crate::SimTruth) from the simulator.
    pub fn sim_truth(&self) -> String {
        self.name("sim/truth")
    }
    /// [`LockstepTick`](crate::LockstepTick) from the simulator in lockstep mode.
    pub fn sim_tick(&self) -> String {
        self.name("sim/tick")
    }
    /// [`WheelCommand`](crate::WheelCommand) to the Tiago bridge backend.
    pub fn tiago_wheel_command(&self) -> String {
        self.name("tiago/wheel_command")
    }
    /// The Tiago bridge's heartbeat.
    pub fn tiago_heartbeat(&self) -> String {
        self.name("tiago/heartbeat")
    }
}

impl Default for ServiceNames {
    fn default() -> Self {
        Self::new(DEFAULT_PREFIX)
    }
}
