//! The controller's cycle input from a [`World`] state (the closed-loop tests against
//! the dynamics' World).

use basepush_daemon::controller::CycleInput;
use basepush_dynamics::world::{WorldConfig, WorldState};
use basepush_dynamics::{FrictionModel, FrictionParams};
use basepush_ipc_types::{ObjectState, Pose2, PushGoal, RobotState, Twist2};

/// What the daemon would see at `now_ns` of cycle `cycle` with perfect state
/// estimates of `s`; `heading_offset` is added to the robot's heading (whole turns
/// stand for an unwrapped odometry heading).
pub fn cycle_input(
    s: &WorldState,
    now_ns: u64,
    cycle: u64,
    goal: PushGoal,
    heading_offset: f64,
) -> CycleInput {
    CycleInput {
        now_ns,
        robot: Some(RobotState {
            stamp_ns: now_ns,
            seq: cycle + 1,
            pose: Pose2::new(s.robot[0], s.robot[1], s.robot[2] + heading_offset),
            v: s.v,
            omega: s.omega,
            wheel_left: s.wheel_left,
            wheel_right: s.wheel_right,
            source: 0,
            reserved: 0,
        }),
        object: Some(ObjectState {
            stamp_ns: now_ns,
            seq: cycle + 1,
            pose: Pose2::new(s.object[0], s.object[1], s.object[2]),
            twist: Twist2 {
                vx: s.object_twist[0],
                vy: s.object_twist[1],
                omega: s.object_twist[2],
            },
            valid: 1,
            source: 0,
        }),
        goal: Some(goal),
        ..CycleInput::default()
    }
}

/// The paper's world with corner friction (four points instead of the 16 × 16
/// patch): the closed-loop tests' world, fast enough for debug builds.
pub fn corner_world_config() -> WorldConfig {
    let wc = WorldConfig::paper_default();
    WorldConfig {
        friction: FrictionParams {
            model: FrictionModel::Corners,
            ..wc.friction
        },
        ..wc
    }
}
