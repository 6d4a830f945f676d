//! The payload structs. All fields are plain numbers so that any byte pattern another
//! process writes is a valid value; meaning is checked by [`Validate`](crate::Validate).

use iceoryx2::prelude::*;

/// A planar pose in the world frame: metres and radians (θ counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading θ, rad, counter-clockwise from the world x axis.
    pub theta: f64,
}

impl Pose2 {
    /// A pose from its three components.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }
}

/// A planar twist in the world frame: m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
pub struct Twist2 {
    /// ẋ, m/s.
    pub vx: f64,
    /// ẏ, m/s.
    pub vy: f64,
    /// θ̇, rad/s.
    pub omega: f64,
}

/// The robot base's state, as motion capture or wheel odometry deliver it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::RobotState")]
#[repr(C)]
pub struct RobotState {
    /// Time of measurement, monotonic ns.
    pub stamp_ns: u64,
    /// Per-publisher sequence number, strictly increasing.
    pub seq: u64,
    /// Base pose in the world frame.
    pub pose: Pose2,
    /// Forward body velocity v, m/s.
    pub v: f64,
    /// Yaw rate ω, rad/s.
    pub omega: f64,
    /// Left wheel angular velocity, rad/s.
    pub wheel_left: f64,
    /// Right wheel angular velocity, rad/s.
    pub wheel_right: f64,
    /// A [`RobotSource`](crate::RobotSource) code.
    pub source: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// The pushed object's state, as motion capture or vision deliver it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::ObjectState")]
#[repr(C)]
pub struct ObjectState {
    /// Time of measurement, monotonic ns.
    pub stamp_ns: u64,
    /// Per-publisher sequence number, strictly increasing.
    pub seq: u64,
    /// Pose of the footprint centroid in the world frame.
    pub pose: Pose2,
    /// Twist of the footprint centroid in the world frame.
    pub twist: Twist2,
    /// 1 when the tracker holds the object, 0 when it lost it (the sample is then unusable).
    pub valid: u32,
    /// An [`ObjectSource`](crate::ObjectSource) code.
    pub source: u32,
}

/// Where the box should go.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::PushGoal")]
#[repr(C)]
pub struct PushGoal {
    /// Time the goal was issued, monotonic ns.
    pub stamp_ns: u64,
    /// Per-publisher sequence number, strictly increasing.
    pub seq: u64,
    /// Caller-chosen goal identifier, echoed in [`ControllerStatus::goal_id`]. Id
    /// `u64::MAX` is a cancel ([`PushGoal::cancel`]): the controller drops its goal, brings the
    /// base to rest and reports the dropped id in
    /// [`ControllerStatus::cancelled_goal_id`]; pose and tolerances are ignored.
    pub id: u64,
    /// Target pose of the box centroid.
    pub pose: Pose2,
    /// Position tolerance, m (> 0).
    pub pos_tolerance: f64,
    /// Heading tolerance, rad (> 0).
    pub yaw_tolerance: f64,
}

impl PushGoal {
    /// The goal id that cancels the current goal: the largest, so that neither a
    /// zeroed sample nor a counting caller sends one by accident.
    pub const CANCEL_ID: u64 = u64::MAX;

    /// A cancel stamped `stamp_ns` with sequence number `seq`.
    pub const fn cancel(stamp_ns: u64, seq: u64) -> Self {
        Self {
            stamp_ns,
            seq,
            id: Self::CANCEL_ID,
            pose: Pose2::new(0.0, 0.0, 0.0),
            pos_tolerance: 0.0,
            yaw_tolerance: 0.0,
        }
    }

    /// Whether this sample cancels the current goal instead of setting one.
    pub const fn is_cancel(&self) -> bool {
        self.id == Self::CANCEL_ID
    }
}

/// A wheel-velocity command to the base.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::WheelCommand")]
#[repr(C)]
pub struct WheelCommand {
    /// Time the command was computed, monotonic ns (the tick's time in lockstep).
    pub stamp_ns: u64,
    /// Sequence number; in lockstep it equals the tick it answers.
    pub seq: u64,
    /// Left wheel angular velocity, rad/s.
    pub left: f64,
    /// Right wheel angular velocity, rad/s.
    pub right: f64,
    /// A [`CommandMode`](crate::CommandMode) code.
    pub mode: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// Percentiles of a timing histogram, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct LatencyStats {
    /// Median, ns.
    pub p50_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// Maximum, ns.
    pub max_ns: u64,
}

/// What the controller is doing, published by its non-real-time thread.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::ControllerStatus")]
#[repr(C)]
pub struct ControllerStatus {
    /// Time of the cycle this status describes, monotonic ns.
    pub stamp_ns: u64,
    /// Sequence number, strictly increasing.
    pub seq: u64,
    /// Control cycles run since start.
    pub cycle: u64,
    /// The goal being worked on, 0 for none.
    pub goal_id: u64,
    /// The goal a cancel ([`PushGoal::cancel`]) dropped, 0 when the last goal
    /// request was not a cancel (or none was dropped).
    pub cancelled_goal_id: u64,
    /// A [`TaskState`](crate::TaskState) code.
    pub task_state: u32,
    /// A [`ContactState`](crate::ContactState) code.
    pub contact_state: u32,
    /// A [`SafeStopReason`](crate::SafeStopReason) code.
    pub safe_stop_reason: u32,
    /// QP iterations of the last solve, summed over its SQP iterations.
    pub qp_iterations: u32,
    /// Wall-clock time of the last MPC solve, ns.
    pub last_solve_ns: u64,
    /// Cycles that overran their deadline, since start.
    pub deadline_misses: u64,
    /// Input samples rejected by validation, since start (all streams, all
    /// causes). A rejected sample is dropped and counted; the last valid sample of
    /// its stream stays in use until it goes stale, so rejections alone never stop
    /// the base.
    pub rejected_inputs: u64,
    /// Rejected RobotState samples, since start.
    pub rejected_robot: u64,
    /// Rejected ObjectState samples, since start.
    pub rejected_object: u64,
    /// Rejected PushGoal samples, since start.
    pub rejected_goal: u64,
    /// Rejections because the tracker marked the object state invalid (`valid != 1`).
    pub rejected_marked_invalid: u64,
    /// Rejections because the stamp was too old or too far in the future.
    pub rejected_stamp: u64,
    /// Rejections because the sequence number did not increase.
    pub rejected_seq: u64,
    /// Rejections because a field was non-finite, out of range or an unknown code.
    pub rejected_content: u64,
    /// Times contact was lost while pushing, since start.
    pub contact_losses: u64,
    /// Receive calls that failed on the inputs or the HAL's feedback, since start.
    pub receive_errors: u64,
    /// Commands the HAL refused or could not publish, since start.
    pub hal_errors: u64,
    /// Commands the HAL's limiter changed (velocity or acceleration limits), since start.
    pub clamped_commands: u64,
    /// MPC cost of the last solve.
    pub cost: f64,
    /// Box distance to the goal position, m (NaN when unknown).
    pub distance_to_goal: f64,
    /// Box heading error to the goal, rad (NaN when unknown).
    pub yaw_error: f64,
    /// Wake-up lateness of the control thread.
    pub lateness: LatencyStats,
    /// Compute time per cycle.
    pub compute: LatencyStats,
    /// MPC solve time.
    pub solve: LatencyStats,
}

/// Maximum number of nodes a [`Plan`] carries.
pub const PLAN_MAX_LEN: usize = 64;

/// The MPC's predicted robot and box poses over its horizon.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("basepush::Plan")]
#[repr(C)]
pub struct Plan {
    /// Time of the cycle that computed the plan, monotonic ns.
    pub stamp_ns: u64,
    /// Sequence number, strictly increasing.
    pub seq: u64,
    /// Time between nodes, ns.
    pub node_dt_ns: u64,
    /// Number of valid nodes (≤ [`PLAN_MAX_LEN`]).
    pub len: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Predicted robot poses; entries past `len` are zero.
    pub robot: [Pose2; PLAN_MAX_LEN],
    /// Predicted box poses; entries past `len` are zero.
    pub object: [Pose2; PLAN_MAX_LEN],
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            stamp_ns: 0,
            seq: 0,
            node_dt_ns: 0,
            len: 0,
            reserved: 0,
            robot: [Pose2::default(); PLAN_MAX_LEN],
            object: [Pose2::default(); PLAN_MAX_LEN],
        }
    }
}

/// The simulator's ground truth, for tests and plots (never for the controller).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::SimTruth")]
#[repr(C)]
pub struct SimTruth {
    /// Simulated time, ns since the start of the run.
    pub stamp_ns: u64,
    /// Sequence number (the simulator step or tick).
    pub seq: u64,
    /// Robot pose.
    pub robot: Pose2,
    /// Robot forward velocity, m/s.
    pub v: f64,
    /// Robot yaw rate, rad/s.
    pub omega: f64,
    /// Box pose.
    pub object: Pose2,
    /// Box twist.
    pub object_twist: Twist2,
    /// Push force λ, N (0 while contact is open).
    pub push_force: f64,
    /// 1 while the robot touches the box.
    pub in_contact: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// One lockstep tick: the simulator has published this tick's samples and waits for
/// the [`WheelCommand`] whose `seq` equals `seq`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("basepush::LockstepTick")]
#[repr(C)]
pub struct LockstepTick {
    /// Simulated time of the tick, ns.
    pub stamp_ns: u64,
    /// Tick number, from 0.
    pub seq: u64,
    /// Control period the simulator advances per tick, ns.
    pub period_ns: u64,
    /// 1 when this is the last tick of the run.
    pub last: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// The Tiago bridge's status, published periodically (default 10 Hz) so that the
/// daemon's `tiago` HAL backend can tell "bridge gone" (no heartbeat) from "bridge up,
/// ROS link down" (`ros_link_up == 0`).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("basepush::BridgeHeartbeat")]
#[repr(C)]
pub struct BridgeHeartbeat {
    /// Time of publication, monotonic ns.
    pub stamp_ns: u64,
    /// Sequence number, strictly increasing.
    pub seq: u64,
    /// 1 while the bridge is registered with a live ROS master, else 0.
    pub ros_link_up: u32,
    /// 1 while fresh commands are being forwarded to the base, else 0.
    pub commanding: u32,
    /// Times the bridge (re)established its ROS link, since start.
    pub ros_connects: u64,
    /// Valid wheel commands received, since start.
    pub commands_received: u64,
    /// Wheel commands rejected by validation, since start.
    pub commands_rejected: u64,
    /// Commands whose velocity or acceleration was clamped to the base's limits.
    pub commands_clamped: u64,
    /// Twists published on the ROS command topic, since start.
    pub twists_published: u64,
    /// Times the command stream went stale and the bridge stopped the base.
    pub stale_stops: u64,
    /// Odometry messages turned into RobotState, since start.
    pub odometry_received: u64,
    /// Odometry messages rejected (non-finite or implausible), since start.
    pub odometry_rejected: u64,
    /// Monotonic stamp of the last odometry sample published, ns (0 before the first).
    pub last_odometry_ns: u64,
    /// Forward velocity of the last published Twist, m/s.
    pub last_v: f64,
    /// Yaw rate of the last published Twist, rad/s.
    pub last_omega: f64,
}
