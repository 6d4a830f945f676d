//! End-to-end tests of the bridge over ROS 2 against an independent DDS
//! implementation: Eclipse Cyclone DDS for Python playing the Tiago base
//! (`fake_tiago_base_ros2.py`: ROS 2 wire names and types, integrates the Twists,
//! publishes Odometry at 50 Hz). Each test uses a domain id of its own, all DDS
//! traffic stays on 127.0.0.1 (unicast discovery on both sides, see
//! `common/dds.rs`); the Cyclone venv is installed when missing
//! (`scripts/install-cyclonedds.sh`).
//!
//! Run: `cargo test -p basepush-tiago-bridge --test ros2_e2e -- --nocapture`
//! (the latency figures are printed).

mod common;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::{CommandMode, RobotSource, WheelCommand};
use basepush_tiago_bridge::config::BaseConfig;
use basepush_tiago_bridge::kinematics::wheels_to_body;
use common::checks::*;
use common::dds::{DdsEnv, rtps_multicast_members, udp_local_addrs};
use common::*;
use std::time::Duration;

const CMD: &str = "/nav_vel";
const LONG: Duration = Duration::from_secs(30);

struct Rig {
    env: DdsEnv,
    base: FakeBase,
    bridge: Bridge,
    daemon: Daemon,
}

impl Drop for Rig {
    fn drop(&mut self) {
        // Keep the logs (base, bridge) of a failed test for its post-mortem.
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.env.home);
        }
    }
}

/// The rig: base, bridge, daemon stand-in, the link up and the base hearing the
/// bridge. As over ROS 1, tests not about the stale rule use a 1 s command timeout.
fn rig(name: &str, slot: u16, command_timeout_s: f64, base_args: &[&str]) -> Rig {
    let env = DdsEnv::new(&format!("ros2_{name}"), slot);
    let prefix = format!("bridgetest{}_r2{name}", std::process::id());
    let base = env.start_base(CMD, base_args);
    let daemon = Daemon::new(&prefix);
    let bridge = env.start_bridge(&prefix, command_timeout_s, &[]);
    let mut r = Rig {
        env,
        base,
        bridge,
        daemon,
    };
    let log = r.bridge.log.clone();
    r.daemon.wait_heartbeat(
        &format!("the ROS 2 link (odometry heard; log {})", log.display()),
        LONG,
        |h| h.ros_link_up == 1,
    );
    // Discovery matches the Twist writer with the base's reader a moment later:
    // drive zero until the base hears it.
    wait_for(
        &format!("the base to hear the bridge (log {})", log.display()),
        LONG,
        || {
            r.daemon.drive(0.0, 0.0);
            std::thread::sleep(Duration::from_millis(20));
            !r.base.twists().is_empty()
        },
    );
    // Let the stale stop of that probe pass, so each test starts quiet.
    std::thread::sleep(Duration::from_secs_f64(command_timeout_s + 0.3));
    r
}

#[test]
fn ros2_wheel_commands_become_twists_and_odometry_becomes_robot_state() {
    let _g = serial();
    let mut r = rig("values", 0, 1.0, &[]);
    let b = BaseConfig::default();

    // 0. The bridge's DDS stays on loopback: its UDP sockets are bound to the
    //    wildcard or 127.0.0.1 (a multicast sender would be bound to an interface's
    //    address), and no interface but lo joined the RTPS multicast group.
    let addrs = udp_local_addrs(r.bridge.child.id());
    assert!(addrs.len() >= 2, "the bridge's DDS sockets: {addrs:?}");
    assert!(
        addrs
            .iter()
            .all(|a| a.ip().is_unspecified() || a.ip().is_loopback()),
        "a DDS socket off loopback: {addrs:?}"
    );
    assert_eq!(rtps_multicast_members(), Vec::<String>::new());

    // 1. WheelCommands → Twists of the right value, ramped within the limits.
    let (left, right) = (2.0, 3.0);
    let want = wheels_to_body(&b, left, right);
    let t_start = monotonic_ns();
    drive_for(&mut r.daemon, left, right, 1.5);
    std::thread::sleep(Duration::from_millis(50));
    let tw = twists_after(&r.base, t_start);
    assert!(tw.len() > 100, "too few Twists: {}", tw.len());
    let (_, v, w) = *tw.last().unwrap();
    assert!((v - want.v).abs() < 1e-12, "v = {v}, want {}", want.v);
    assert!(
        (w - want.omega).abs() < 1e-12,
        "ω = {w}, want {}",
        want.omega
    );
    assert!((want.v - 0.0985 * 2.5).abs() < 1e-15);
    for pair in tw.windows(2) {
        let dv = (pair[1].1 - pair[0].1).abs();
        let dw = (pair[1].2 - pair[0].2).abs();
        assert!(dv <= 0.5 * 0.02 + 1e-12, "Δv {dv} exceeds a_max·dt");
        assert!(dw <= 1.05 * 0.02 + 1e-12, "Δω {dw} exceeds α_max·dt");
    }

    // 2. Outside the limits: |ω| held at 1.05, v at 0.
    let t_spin = monotonic_ns();
    drive_for(&mut r.daemon, -20.0, 20.0, 1.5);
    std::thread::sleep(Duration::from_millis(50));
    let tw = twists_after(&r.base, t_spin);
    let (_, v, w) = *tw.last().unwrap();
    assert!(
        v.abs() < 1e-12 && (w - 1.05).abs() < 1e-12,
        "clamped twist ({v}, {w})"
    );

    // 3. Odometry → RobotState: source odometry, the base's velocity, ROS 2 stamps
    //    (system time) mapped to our monotonic clock, never after receipt.
    let _ = r.daemon.odometry();
    let t_odo = monotonic_ns();
    let odom_before = r.base.odom_count();
    let mut got = Vec::new();
    for k in 0..100u64 {
        sleep_until(t_odo + k * 10_000_000);
        r.daemon.drive(4.0, 4.0);
        got.extend(r.daemon.odometry());
    }
    let sent = r.base.odom_count() - odom_before;
    assert!(
        got.len() >= 40 && got.len() + 3 >= sent,
        "RobotStates {} of {sent}",
        got.len()
    );
    for pair in got.windows(2) {
        assert!(pair[1].1.seq > pair[0].1.seq);
        assert!(pair[1].1.stamp_ns > pair[0].1.stamp_ns);
    }
    for (rx, s) in &got {
        assert_eq!(s.source, RobotSource::Odometry.code());
        assert!(
            s.stamp_ns >= t_odo - 50_000_000 && s.stamp_ns <= *rx,
            "stamp {} rx {rx}",
            s.stamp_ns
        );
        assert!(
            *rx - s.stamp_ns < 50_000_000,
            "stamp {} ms old",
            (*rx - s.stamp_ns) / 1_000_000
        );
        let back = wheels_to_body(&b, s.wheel_left, s.wheel_right);
        assert!((back.v - s.v).abs() < 1e-9 && (back.omega - s.omega).abs() < 1e-9);
    }
    let (_, last) = got.last().unwrap();
    assert!(
        (last.v - 4.0 * 0.0985).abs() < 1e-9,
        "odometry v {}",
        last.v
    );
    let mut delays: Vec<u64> = got.iter().map(|(rx, s)| rx - s.stamp_ns).collect();
    delays.sort_unstable();
    println!(
        "ROS 2: odometry stamp -> RobotState read by the test (polling every 10 ms): p50 {:.3} ms, p99 {:.3} ms over {} samples",
        percentile(&delays, 50.0) as f64 * 1e-6,
        percentile(&delays, 99.0) as f64 * 1e-6,
        delays.len()
    );

    // 4. Bad commands are rejected and counted.
    let before = r.daemon.heartbeat().unwrap().commands_rejected;
    r.daemon.send_raw(WheelCommand {
        stamp_ns: monotonic_ns(),
        seq: u64::MAX,
        left: f64::NAN,
        right: 1.0,
        mode: CommandMode::Drive.code(),
        reserved: 0,
    });
    r.daemon
        .wait_heartbeat("a rejection", LONG, |h| h.commands_rejected > before);
    assert!(r.bridge.terminate().success());
}

#[test]
fn ros2_best_effort_odometry_needs_a_best_effort_reader() {
    let _g = serial();
    // A base publishing odometry best effort (a sensor-data profile): the shipped
    // reliable reader does not match it (DDS's request/offer rule), so the link stays
    // down; `ros2.odom_qos.reliability = "best-effort"` matches it.
    let env = DdsEnv::new("ros2_qos", 1);
    let prefix = format!("bridgetest{}_r2qos", std::process::id());
    let _base = env.start_base(CMD, &["--best-effort-odom"]);
    let mut daemon = Daemon::new(&prefix);
    let mut bridge = env.start_bridge(&prefix, 1.0, &[]);
    daemon.wait_heartbeat("the bridge's heartbeat", LONG, |_| true);
    std::thread::sleep(Duration::from_secs(3));
    let h = daemon.heartbeat().unwrap();
    assert!(
        h.ros_link_up == 0 && h.odometry_received == 0,
        "a reliable reader matched a best-effort writer: {h:?}"
    );
    assert!(bridge.terminate().success());
    drop(bridge);

    let prefix = format!("{prefix}b");
    let mut daemon = Daemon::new(&prefix);
    let mut cmd_bridge = env.start_bridge_edited(
        &prefix,
        1.0,
        &[(
            "[ros2.odom_qos]\nreliability = \"reliable\"",
            "[ros2.odom_qos]\nreliability = \"best-effort\"",
        )],
        &[],
    );
    daemon.wait_heartbeat("the link with a best-effort reader", LONG, |h| {
        h.ros_link_up == 1 && h.odometry_received > 0
    });
    assert!(cmd_bridge.terminate().success());
    let _ = std::fs::remove_dir_all(&env.home);
}

#[test]
fn ros2_latency_from_wheel_command_to_cyclone_receipt() {
    let _g = serial();
    let mut r = rig("latency", 2, 1.0, &[]);
    command_latency(
        "ROS 2: WheelCommand publish -> Cyclone DDS (Python) Twist receipt",
        &mut r.daemon,
        &r.base,
    );
    assert!(r.bridge.terminate().success());
}

#[test]
fn ros2_stale_commands_stop_the_base_then_quiet_and_sigterm_sends_zero() {
    let _g = serial();
    let mut r = rig("stale", 3, 0.2, &[]);
    stale_stop_then_sigterm("ROS 2", &mut r.daemon, &r.base, &mut r.bridge);
}

/// The Cyclone base killed and restarted: the link is reported down, then up again
/// with both directions flowing; the daemon's `tiago` HAL backend follows (fault,
/// then healthy), and faults when the bridge dies.
#[test]
fn ros2_link_goes_down_with_the_peer_and_comes_back_and_the_hal_follows() {
    use basepush_hal::{BaseCommand, HalBackend, HalConfig, HalHealth};
    let _g = serial();
    let mut r = rig("restart", 4, 1.0, &[]);
    assert_eq!(r.daemon.heartbeat().unwrap().ros_connects, 1);
    // the command service admits one publisher: the HAL's
    r.daemon.release_commands();
    let cfg = HalConfig {
        backend: HalBackend::Tiago,
        prefix: format!("bridgetest{}_r2restart", std::process::id()),
        node_name: "bridge-test-hal".into(),
        ..HalConfig::default()
    };
    let mut hal = basepush_hal::open(&cfg).expect("open the tiago HAL backend");
    let t0 = monotonic_ns();
    let mut healthy = false;
    let mut seq = 0u64;
    let mut drive = |hal: &mut Box<dyn basepush_hal::Hal>| {
        seq += 1;
        let cmd = BaseCommand {
            stamp_ns: monotonic_ns(),
            seq,
            v: 0.2,
            omega: 0.1,
            mode: CommandMode::Drive,
        };
        hal.send(&cmd).expect("send").receivers
    };
    for k in 0..20u64 {
        sleep_until(t0 + k * 100_000_000);
        assert_eq!(drive(&mut hal), 1);
        let _ = hal.feedback().expect("feedback");
        healthy |= hal.health(monotonic_ns()) == HalHealth::Ok;
    }
    assert!(healthy, "the HAL never reported Ok");

    // Peer gone: link down within the link timeout (0.5 s), the bridge lives on, the
    // HAL faults.
    r.base.stop();
    let t_kill = monotonic_ns();
    r.daemon
        .wait_heartbeat("link down", LONG, |h| h.ros_link_up == 0);
    println!(
        "ROS 2: base killed -> link down reported after {:.0} ms",
        (monotonic_ns() - t_kill) as f64 * 1e-6
    );
    wait_for("a HAL fault after the base went", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()).is_fault()
    });
    assert!(
        r.bridge.child.try_wait().unwrap().is_none(),
        "the bridge exited"
    );

    // Peer back (a new participant): the link comes back and both directions flow.
    r.base = r.env.start_base(CMD, &[]);
    let h = r
        .daemon
        .wait_heartbeat("link up again", LONG, |h| h.ros_link_up == 1);
    assert_eq!(h.ros_connects, 2);
    wait_for("Twists at the new base", LONG, || {
        drive(&mut hal);
        std::thread::sleep(Duration::from_millis(10));
        !r.base.twists().is_empty()
    });
    let _ = r.daemon.odometry();
    wait_for("RobotState from the new base", LONG, || {
        std::thread::sleep(Duration::from_millis(10));
        !r.daemon.odometry().is_empty()
    });
    wait_for("the HAL healthy again", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()) == HalHealth::Ok
    });

    // Bridge killed: no heartbeat → HAL fault.
    let _ = r.bridge.child.kill();
    let _ = r.bridge.child.wait();
    wait_for("a HAL fault after the bridge died", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()).is_fault()
    });
}
