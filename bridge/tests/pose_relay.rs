//! The pose relay over a real ROS 1 master: a rospy publisher of
//! `geometry_msgs/PoseStamped` on a constant-velocity track → the bridge →
//! `ObjectState` on iceoryx2, with the track's pose at each stamp and a velocity
//! (estimated by the relay's fit, the message has none) within 5 % of the true one;
//! the first messages, in another frame, are rejected and logged once.
//!
//! The same over ROS 2, with a Cyclone DDS publisher.
//!
//! Run: `cargo test -p basepush-tiago-bridge --test pose_relay -- --nocapture`.

mod common;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcSubscriber, Qos};
use basepush_ipc_types::{ObjectState, ServiceNames};
use basepush_tiago_bridge::realtime_ns;
use common::dds::DdsEnv;
use common::*;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TRACK_START: [f64; 3] = [1.0, -0.5, 0.4];
const TRACK_V: [f64; 3] = [0.3, 0.1, 0.2];

/// `text` without its terminal colour sequences (`ESC [ … m`).
fn without_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for c in chars.by_ref() {
                if c == 'm' {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

#[test]
fn a_pose_stamped_track_becomes_object_states_with_its_velocity() {
    let _serial = serial();
    ensure_ros();
    let env = RosEnv {
        port: free_port(5),
        home: scratch("pose-relay"),
    };
    let prefix = format!("bridgetest{}_relay", std::process::id());
    let _core = Roscore::start(&env);
    let mut daemon = Daemon::new(&prefix);
    let node = ipc::create_node(&format!("relay-test-{prefix}"), false).unwrap();
    let name = ServiceNames::new(prefix.clone()).object_state();
    let service = ipc::open_service::<ObjectState>(&node, &name, Qos::Samples).unwrap();
    let sub = ipc::subscriber(&service, "object").unwrap();
    let mut bridge = Bridge::spawn(
        &env.home,
        &prefix,
        0.2,
        &[("object_topic = \"\"\n", "object_topic = \"/box/pose\"\n")],
        &["--master-uri".to_string(), env.uri()],
        |cmd| env.apply(cmd),
    );
    daemon.wait_heartbeat("the bridge's ROS link", Duration::from_secs(30), |h| {
        h.ros_link_up == 1
    });

    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pose_publisher.py");
    let mut cmd = Command::new("/usr/bin/python3");
    cmd.arg(script)
        .args(["--count", "120", "--wrong-frame", "5"]);
    env.apply(&mut cmd);
    let (got, lines) = run_track(cmd, &env.home, &sub);
    let status = bridge.terminate();
    assert!(status.success(), "bridge exit {status}");
    check_track("ROS 1", &got, &lines, &without_ansi(&bridge.log_text()));
}

/// The same track over ROS 2: a Cyclone DDS publisher of `geometry_msgs/msg/PoseStamped`
/// (reliable, as rclcpp's default profile) → the bridge's best-effort relay
/// subscription → ObjectState, with the same checks. No base runs: the relay needs
/// only the DDS participant.
#[test]
fn a_ros2_pose_stamped_track_becomes_object_states_with_its_velocity() {
    let _serial = serial();
    let env = DdsEnv::new("pose_relay_ros2", 6);
    let prefix = format!("bridgetest{}_relay2", std::process::id());
    let mut daemon = Daemon::new(&prefix);
    let node = ipc::create_node(&format!("relay-test-{prefix}"), false).unwrap();
    let name = ServiceNames::new(prefix.clone()).object_state();
    let service = ipc::open_service::<ObjectState>(&node, &name, Qos::Samples).unwrap();
    let sub = ipc::subscriber(&service, "object").unwrap();
    let mut bridge = env.start_bridge_edited(
        &prefix,
        0.2,
        &[("object_topic = \"\"\n", "object_topic = \"/box/pose\"\n")],
        &[],
    );
    daemon.wait_heartbeat("the bridge's heartbeat", Duration::from_secs(30), |_| true);

    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pose_publisher_ros2.py");
    let mut cmd = Command::new(&env.python);
    cmd.arg(script)
        .args(["--count", "120", "--wrong-frame", "5", "--domain"])
        .arg(env.domain.to_string());
    env.apply(&mut cmd);
    let (got, lines) = run_track(cmd, &env.home, &sub);
    let status = bridge.terminate();
    assert!(status.success(), "bridge exit {status}");
    check_track("ROS 2", &got, &lines, &without_ansi(&bridge.log_text()));
    let _ = std::fs::remove_dir_all(&env.home);
}

/// Runs the track publisher `cmd` to its end (a minute at most) while collecting the
/// ObjectStates the bridge relays on `sub`; returns them with the publisher's output.
fn run_track(
    mut cmd: Command,
    home: &std::path::Path,
    sub: &IpcSubscriber<ObjectState>,
) -> (Vec<ObjectState>, Vec<String>) {
    let log = std::fs::File::create(home.join("pose_publisher.log")).unwrap();
    let mut child = cmd.stdout(Stdio::piped()).stderr(log).spawn().unwrap();
    let out = child.stdout.take().unwrap();
    let lines = std::thread::spawn(move || {
        BufReader::new(out)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<_>>()
    });
    let mut got: Vec<ObjectState> = Vec::new();
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end {
        while let Some(s) = sub.receive().unwrap() {
            got.push(*s.payload());
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // Still running after the minute: killed, and the checks below fail on its count.
    let _ = child.kill();
    let _ = child.wait();
    std::thread::sleep(Duration::from_millis(300));
    while let Some(s) = sub.receive().unwrap() {
        got.push(*s.payload());
    }
    let lines = lines.join().unwrap();
    (got, lines)
}

/// The relayed states against the track (`lines`: the publisher's output, `text`: the
/// bridge's log): 115 messages in the map frame, of which the first only warms the
/// fit up; poses exact at their stamps, velocities within 5 %, the five messages in
/// the odom frame rejected and logged once.
fn check_track(label: &str, got: &[ObjectState], lines: &[String], text: &str) {
    // This host's offset monotonic − realtime, read back to back (same-host mapping).
    let offset = i128::from(monotonic_ns()) - i128::from(realtime_ns());
    let t0: i128 = lines
        .iter()
        .find_map(|l| l.strip_prefix("start ").map(|t| t.parse().unwrap()))
        .expect("the publisher printed no start");
    let sent = lines.iter().filter(|l| l.starts_with("pose ")).count();
    let wrong = lines.iter().filter(|l| l.ends_with(" odom")).count();
    assert_eq!((sent, wrong), (120, 5), "publisher output: {lines:?}");
    // 115 messages in the right frame; the first only warms the fit up.
    assert!(
        got.len() >= 100 && got.len() <= 114,
        "{} ObjectStates relayed of 115 in the map frame; bridge log:\n{text}",
        got.len()
    );
    let mut worst = [0.0f64; 3];
    let mut worst_pos = 0.0f64;
    for s in got {
        // The track's pose at the sample's own stamp (mapped back to realtime).
        let t = (i128::from(s.stamp_ns) - offset - t0) as f64 * 1e-9;
        let x = TRACK_START[0] + TRACK_V[0] * t;
        let y = TRACK_START[1] + TRACK_V[1] * t;
        let th = TRACK_START[2] + TRACK_V[2] * t;
        worst_pos = worst_pos
            .max((s.pose.x - x).hypot(s.pose.y - y))
            .max((s.pose.theta - th).abs());
        for (w, (est, truth)) in worst.iter_mut().zip([
            (s.twist.vx, TRACK_V[0]),
            (s.twist.vy, TRACK_V[1]),
            (s.twist.omega, TRACK_V[2]),
        ]) {
            *w = w.max(((est - truth) / truth).abs());
        }
        assert_eq!(s.valid, 1);
    }
    println!(
        "{label} pose relay: {} of 115 relayed; worst pose error {worst_pos:.2e} (m/rad); worst velocity \
         error vx {:.1e} %, vy {:.1e} %, omega {:.1e} % (the poses are exact at their stamps)",
        got.len(),
        worst[0] * 100.0,
        worst[1] * 100.0,
        worst[2] * 100.0
    );
    // The pose is the message's; the clock mapping is exact to microseconds.
    assert!(worst_pos < 1e-3, "pose error {worst_pos}");
    assert!(worst.iter().all(|w| *w < 0.05), "velocity error {worst:?}");
    assert!(
        got.windows(2)
            .all(|w| w[1].seq == w[0].seq + 1 && w[1].stamp_ns > w[0].stamp_ns),
        "seq or stamps not increasing"
    );
    // The five messages in "odom" were rejected and logged once.
    assert_eq!(
        text.matches("pose message rejected").count(),
        1,
        "bridge log:\n{text}"
    );
    assert!(text.contains("wrong_frame=5"), "bridge log:\n{text}");
}
