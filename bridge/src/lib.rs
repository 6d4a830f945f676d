//! `basepush-tiago-bridge`: the only basepush process that speaks ROS (1 or 2).
//!
//! It subscribes the daemon's [`WheelCommand`](basepush_ipc_types::WheelCommand)s on the
//! iceoryx2 service `<prefix>/tiago/wheel_command`, turns them into
//! `geometry_msgs/Twist` within the PMB2 base's limits and publishes them on a ROS
//! topic (default `/nav_vel`, twist_mux's navigation input) over ROS 1 or ROS 2
//! (`ros.version`); it turns the base
//! controller's `nav_msgs/Odometry` into [`RobotState`](basepush_ipc_types::RobotState)
//! (source: odometry) on `<prefix>/robot_odometry`, and publishes a
//! [`BridgeHeartbeat`](basepush_ipc_types::BridgeHeartbeat) on `<prefix>/tiago/heartbeat`.
//!
//! Modules: [`config`] (TOML), [`kinematics`] (wheel ⇄ body velocities, limits),
//! [`clock_map`] (ROS stamps → `CLOCK_MONOTONIC`), [`odometry`] (Odometry →
//! RobotState), [`pose_relay`] (pose topics of the box or the robot → ObjectState /
//! RobotState, transport-independent), [`link`] (the ROS 1 connection, kept alive
//! across master restarts), [`ros2_link`], [`ros2_msgs`], [`ros2_config`] (the ROS 2
//! connection over DDS, its messages and settings), [`base_link`] (either of them),
//! [`bridge`] (the main loop).

pub mod base_link;
pub mod bridge;
pub mod clock_map;
pub mod config;
pub mod kinematics;
pub mod link;
pub mod msgs;
pub mod odometry;
pub mod pose_relay;
pub mod ros2_config;
pub mod ros2_link;
pub mod ros2_msgs;

/// `CLOCK_REALTIME` now, ns since the Unix epoch (the clock ROS 1 and ROS 2 stamps
/// are on, without simulated time; ours are on
/// [`basepush_ipc_types::clock::monotonic_ns`]).
pub fn realtime_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_REALTIME exists on Linux, so
    // the call cannot fail and leaves `ts` filled in.
    unsafe { libc::clock_gettime(libc::CLOCK_REALTIME, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}
