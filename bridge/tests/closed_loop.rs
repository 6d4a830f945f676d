//! The whole path: `basepushd` (tiago HAL backend, robot pose from the bridge's
//! odometry) → bridge → ROS → the stand-in base → Odometry → bridge → `basepushd`,
//! over ROS 1 (a real master, the rospy base) and over ROS 2 (the Cyclone DDS base,
//! DDS on 127.0.0.1 only). The test plays perception: it
//! publishes a box ahead of the robot and a goal beyond it, and checks that the
//! daemon drives the base towards the box (the approach phase) and stops it on
//! SIGTERM.
//!
//! Run: `cargo test -p basepush-tiago-bridge --test closed_loop -- --nocapture`

mod common;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{ObjectSource, ObjectState, Pose2, PushGoal, ServiceNames};
use common::dds::DdsEnv;
use common::*;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CMD: &str = "/nav_vel";
const LONG: Duration = Duration::from_secs(30);

#[test]
fn basepushd_drives_the_rospy_base_through_the_bridge() {
    let _g = serial();
    ensure_ros();
    let env = RosEnv {
        port: free_port(7),
        home: scratch("closed_loop"),
    };
    let prefix = format!("bridgetest{}_closed", std::process::id());
    let _core = Roscore::start(&env);
    let base = FakeBase::start(&env, CMD);
    // Only watches the bridge (heartbeat, odometry); it sends no command.
    let mut watch = Daemon::watch(&prefix);
    let _bridge = Bridge::start(&env, &prefix, 1.0, &[]);
    watch.wait_heartbeat("the bridge's ROS link", LONG, |h| h.ros_link_up == 1);
    drive_toward_the_box(&env.home, &prefix, &base, &mut watch);
    let _ = std::fs::remove_dir_all(&env.home);
}

#[test]
fn basepushd_drives_the_cyclone_dds_base_through_the_bridge_over_ros2() {
    let _g = serial();
    let env = DdsEnv::new("closed_loop_ros2", 7);
    let prefix = format!("bridgetest{}_closed2", std::process::id());
    let base = env.start_base(CMD, &[]);
    let mut watch = Daemon::watch(&prefix);
    let _bridge = env.start_bridge(&prefix, 1.0, &[]);
    watch.wait_heartbeat("the bridge's ROS 2 link", LONG, |h| h.ros_link_up == 1);
    drive_toward_the_box(&env.home, &prefix, &base, &mut watch);
    let _ = std::fs::remove_dir_all(&env.home);
}

/// basepushd (tiago backend) with the test as perception: the base must move 0.3 m
/// towards the box, and stand still after the daemon's SIGTERM.
fn drive_toward_the_box(home: &Path, prefix: &str, base: &FakeBase, watch: &mut Daemon) {
    let conf = home.join("basepushd.toml");
    std::fs::write(
        &conf,
        format!(
            "[runtime]\nservice_prefix = \"{prefix}\"\nhal = \"tiago\"\n\
             robot_pose_source = \"odometry\"\nmlockall = false\n"
        ),
    )
    .expect("write the daemon's configuration");
    let exe = basepush_tests::binary("basepush-daemon", "basepushd").expect("build basepushd");
    let log = home.join("basepushd.log");
    let mut daemon = Command::new(exe)
        .arg("--config")
        .arg(&conf)
        .arg("--realtime")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).expect("daemon log"))
        .spawn()
        .expect("start basepushd");

    // Perception: a box 1.8 m ahead of the base (which starts at the origin facing +x),
    // and a goal 1 m beyond it.
    let names = ServiceNames::new(prefix);
    let node = ipc::create_node("bridge-test-perception", false).expect("node");
    let os = ipc::open_service::<ObjectState>(&node, &names.object_state(), Qos::Samples)
        .expect("object service");
    let gs =
        ipc::open_service::<PushGoal>(&node, &names.push_goal(), Qos::Goals).expect("goal service");
    let objects = ipc::publisher(&os, &names.object_state()).expect("object publisher");
    let goals = ipc::publisher(&gs, &names.push_goal()).expect("goal publisher");

    let start = Instant::now();
    let mut seq = 0u64;
    let mut first: Option<Pose2> = None;
    let mut moved = 0.0_f64;
    while start.elapsed() < Duration::from_secs(25) && moved < 0.3 {
        seq += 1;
        let now = monotonic_ns();
        let object = ObjectState {
            stamp_ns: now,
            seq,
            pose: Pose2::new(1.8, 0.0, 0.0),
            valid: 1,
            source: ObjectSource::MotionCapture.code(),
            ..Default::default()
        };
        ipc::send(&objects, object).expect("publish the box");
        if seq % 20 == 1 {
            let goal = PushGoal {
                stamp_ns: now,
                seq,
                id: 7,
                pose: Pose2::new(2.8, 0.0, 0.0),
                pos_tolerance: 0.05,
                yaw_tolerance: 0.087,
            };
            ipc::send(&goals, goal).expect("publish the goal");
        }
        for (_, s) in watch.odometry() {
            let p0 = *first.get_or_insert(s.pose);
            moved = moved.max((s.pose.x - p0.x).hypot(s.pose.y - p0.y));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let forward = base.twists().iter().filter(|(_, v, _)| *v > 0.01).count();
    let daemon_log = std::fs::read_to_string(&log).unwrap_or_default();
    println!(
        "basepushd moved the stand-in base {moved:.3} m in {:.1} s ({forward} forward Twists)",
        start.elapsed().as_secs_f64()
    );
    assert!(
        moved >= 0.3,
        "the base moved only {moved:.3} m; odometry seen: {}; daemon log:\n{daemon_log}",
        first.is_some()
    );
    assert!(forward > 0, "no forward Twist reached the base");

    // SIGTERM: the daemon ramps the base to rest and exits 0.
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe {
        libc::kill(daemon.id() as libc::pid_t, libc::SIGTERM);
    }
    let status = wait_exit(&mut daemon, Duration::from_secs(10)).unwrap_or_else(|| {
        let _ = daemon.kill();
        panic!("basepushd did not exit within 10 s of SIGTERM");
    });
    assert!(status.success(), "basepushd exited with {status}");
    std::thread::sleep(Duration::from_millis(1500));
    let (_, v, w) = *base.twists().last().expect("twists");
    assert!(
        v.abs() < 1e-9 && w.abs() < 1e-9,
        "last twist ({v}, {w}) is not zero"
    );
}
