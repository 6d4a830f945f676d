//! End-to-end tests of the bridge against a real ROS 1 master (Debian's roscore) and a
//! rospy stand-in for the Tiago base. They install the ROS packages when missing.
//!
//! Run: `cargo test -p basepush-tiago-bridge --test ros_e2e -- --nocapture`
//! (the latency figures are printed).

mod common;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::{CommandMode, RobotSource, WheelCommand};
use basepush_tiago_bridge::config::BaseConfig;
use basepush_tiago_bridge::kinematics::wheels_to_body;
use common::checks::*;
use common::*;
use std::time::Duration;

const CMD: &str = "/nav_vel";
const LONG: Duration = Duration::from_secs(30);

struct Rig {
    env: RosEnv,
    core: Roscore,
    base: FakeBase,
    bridge: Bridge,
    daemon: Daemon,
}

impl Drop for Rig {
    fn drop(&mut self) {
        // Keep the logs (roscore, base, bridge) of a failed test for its post-mortem.
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.env.home);
        }
    }
}

/// The test rig. Tests that are not about the stale-command rule run the bridge with
/// a 1 s command timeout: on a loaded 2-vCPU machine a host stall of a few hundred ms
/// would otherwise trigger a (correct) stale stop and restart the ramp mid-test.
fn rig(name: &str, slot: u16, command_timeout_s: f64, extra: &[&str]) -> Rig {
    ensure_ros();
    let env = RosEnv {
        port: free_port(slot),
        home: scratch(name),
    };
    let prefix = format!("bridgetest{}_{name}", std::process::id());
    let core = Roscore::start(&env);
    let base = FakeBase::start(&env, CMD);
    let daemon = Daemon::new(&prefix);
    let bridge = Bridge::start(&env, &prefix, command_timeout_s, extra);
    let mut r = Rig {
        env,
        core,
        base,
        bridge,
        daemon,
    };
    let log = r.bridge.log.clone();
    r.daemon
        .wait_heartbeat("the bridge's ROS link", LONG, |h| h.ros_link_up == 1);
    // The base's subscription connects to the bridge's publisher a moment after the
    // bridge registers: drive zero until the base hears it.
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
fn wheel_commands_become_twists_within_limits_and_odometry_becomes_robot_state() {
    let _g = serial();
    let mut r = rig("values", 0, 1.0, &[]);
    let b = BaseConfig::default();

    // 1. Inside the limits: the Twist converges to r(ωR+ωL)/2, r(ωR−ωL)/b, ramping
    //    no faster than the acceleration limits.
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
    assert!((want.omega - 0.0985 / 0.4044).abs() < 1e-15);
    // The bridge's dt per step is at most one publish period (20 ms).
    for pair in tw.windows(2) {
        let dv = (pair[1].1 - pair[0].1).abs();
        let dw = (pair[1].2 - pair[0].2).abs();
        assert!(dv <= 0.5 * 0.02 + 1e-12, "Δv {dv} exceeds a_max·dt");
        assert!(dw <= 1.05 * 0.02 + 1e-12, "Δω {dw} exceeds α_max·dt");
    }
    let first = tw.first().unwrap();
    assert!(
        first.1 > 0.0 && first.1 <= 0.5 * 0.02 + 1e-12,
        "ramp starts at {}",
        first.1
    );

    // 2. Outside the limits: spinning the wheels at ±20 rad/s asks ω = 9.7 rad/s; the
    //    bridge holds |ω| at 1.05 (per axis: v stays 0).
    let t_spin = monotonic_ns();
    drive_for(&mut r.daemon, -20.0, 20.0, 1.5);
    std::thread::sleep(Duration::from_millis(50));
    let tw = twists_after(&r.base, t_spin);
    let (_, v, w) = *tw.last().unwrap();
    assert!(
        v.abs() < 1e-12 && (w - 1.05).abs() < 1e-12,
        "clamped twist ({v}, {w})"
    );
    assert!(
        tw.iter()
            .all(|t| t.2 <= 1.05 + 1e-12 && t.1 <= 1.0 && t.1 >= -0.2)
    );
    let hb = r.daemon.heartbeat().unwrap();
    assert!(
        hb.commands_clamped >= 100,
        "clamps counted: {}",
        hb.commands_clamped
    );

    // 3. Odometry → RobotState: source odometry, 50 Hz, the base's velocity, stamps
    //    mapped to our monotonic clock (never after receipt, close to it on one host).
    let _ = r.daemon.odometry();
    let t_odo = monotonic_ns();
    let odom_before = r.base.odom_count();
    // The daemon's subscriber keeps only the newest samples (iceoryx2's default
    // buffer): read them every tick, as the daemon's loop does.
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
    // At the end the base runs straight at 4 rad/s·r after the ramp.
    let (_, last) = got.last().unwrap();
    assert!(
        (last.v - 4.0 * 0.0985).abs() < 1e-9,
        "odometry v {}",
        last.v
    );
    assert!(last.pose.x.is_finite() && last.pose.theta.is_finite());
    let mut delays: Vec<u64> = got.iter().map(|(rx, s)| rx - s.stamp_ns).collect();
    delays.sort_unstable();
    println!(
        "odometry ROS stamp -> RobotState read by the test (which polls every 10 ms): p50 {:.3} ms, p99 {:.3} ms over {} samples",
        percentile(&delays, 50.0) as f64 * 1e-6,
        percentile(&delays, 99.0) as f64 * 1e-6,
        delays.len()
    );

    // 4. Bad commands are rejected and counted, never forwarded.
    let before = r.daemon.heartbeat().unwrap().commands_rejected;
    let stamp = monotonic_ns();
    r.daemon.send_raw(WheelCommand {
        stamp_ns: stamp,
        seq: u64::MAX - 1,
        left: f64::NAN,
        right: 1.0,
        mode: CommandMode::Drive.code(),
        reserved: 0,
    });
    r.daemon.send_raw(WheelCommand {
        stamp_ns: stamp,
        seq: u64::MAX,
        left: 1.0,
        right: 1.0,
        mode: 99,
        reserved: 0,
    });
    r.daemon.wait_heartbeat("two rejections", LONG, |h| {
        h.commands_rejected >= before + 2
    });
    assert!(r.bridge.terminate().success());
}

#[test]
fn latency_from_wheel_command_to_rospy_receipt() {
    let _g = serial();
    let mut r = rig("latency", 1, 1.0, &[]);
    command_latency(
        "WheelCommand publish -> rospy Twist receipt",
        &mut r.daemon,
        &r.base,
    );
    assert!(r.bridge.terminate().success());
}

#[test]
fn stale_commands_stop_the_base_then_quiet_and_sigterm_sends_zero() {
    let _g = serial();
    let mut r = rig("stale", 2, 0.2, &[]);
    stale_stop_then_sigterm("ROS 1", &mut r.daemon, &r.base, &mut r.bridge);
}

#[test]
fn the_link_comes_back_after_a_roscore_restart() {
    let _g = serial();
    let mut r = rig("restart", 3, 1.0, &[]);
    let h = r.daemon.heartbeat().unwrap();
    assert_eq!(h.ros_connects, 1);

    // Master gone: the bridge reports the link down and keeps running.
    r.base.stop();
    r.core.stop();
    r.daemon
        .wait_heartbeat("link down", LONG, |h| h.ros_link_up == 0);
    drive_for(&mut r.daemon, 1.0, 1.0, 0.3);
    assert!(
        r.bridge.child.try_wait().unwrap().is_none(),
        "the bridge exited"
    );

    // Master back (with a fresh base, as after a robot restart): the link comes back
    // and both directions flow again.
    r.core = Roscore::start(&r.env);
    r.base = FakeBase::start(&r.env, CMD);
    let h = r
        .daemon
        .wait_heartbeat("link up again", LONG, |h| h.ros_link_up == 1);
    assert_eq!(h.ros_connects, 2);
    let _ = r.daemon.odometry();
    wait_for("Twists at the new base", LONG, || {
        r.daemon.drive(2.0, 2.0);
        std::thread::sleep(Duration::from_millis(10));
        !r.base.twists().is_empty()
    });
    wait_for("RobotState from the new base", LONG, || {
        r.daemon.drive(2.0, 2.0);
        std::thread::sleep(Duration::from_millis(10));
        !r.daemon.odometry().is_empty()
    });
    assert!(r.bridge.terminate().success());
}

/// The daemon's `tiago` HAL backend (hal/src/tiago.rs) against the real bridge: its
/// commands reach the rospy base, its feedback is the base's odometry, and its health
/// turns into a fault when the ROS link goes down and when the bridge dies.
#[test]
fn the_tiago_hal_backend_drives_the_base_through_the_bridge() {
    use basepush_hal::{BaseCommand, HalBackend, HalConfig, HalHealth};
    let _g = serial();
    let mut r = rig("hal", 4, 1.0, &[]);
    // the command service admits one publisher: the HAL's
    r.daemon.release_commands();
    let cfg = HalConfig {
        backend: HalBackend::Tiago,
        prefix: format!("bridgetest{}_hal", std::process::id()),
        node_name: "bridge-test-hal".into(),
        ..HalConfig::default()
    };
    let mut hal = basepush_hal::open(&cfg).expect("open the tiago HAL backend");
    assert_eq!(hal.backend(), HalBackend::Tiago);

    // 10 Hz commands, as the daemon sends them: the HAL ramps within a_max·0.1 s and
    // the bridge re-sends at 50 Hz; the base ends at the commanded twist.
    let t0 = monotonic_ns();
    let mut healthy = false;
    for k in 0..30u64 {
        sleep_until(t0 + k * 100_000_000);
        let cmd = BaseCommand {
            stamp_ns: monotonic_ns(),
            seq: k + 1,
            v: 0.2,
            omega: 0.1,
            mode: CommandMode::Drive,
        };
        let report = hal.send(&cmd).expect("send");
        assert_eq!(report.receivers, 1, "the bridge listens");
        let _ = hal.feedback().expect("feedback");
        healthy |= hal.health(monotonic_ns()) == HalHealth::Ok;
    }
    assert!(
        healthy,
        "the HAL never reported Ok: {:?}",
        hal.health(monotonic_ns())
    );
    std::thread::sleep(Duration::from_millis(50));
    let (_, v, w) = *r.base.twists().last().unwrap();
    assert!(
        (v - 0.2).abs() < 1e-9 && (w - 0.1).abs() < 1e-9,
        "base twist ({v}, {w})"
    );
    let fb = loop {
        if let Some(s) = hal.feedback().expect("feedback") {
            break s;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(fb.source, RobotSource::Odometry.code());

    // ROS master gone: the bridge lives on, the HAL reports a fault.
    r.core.stop();
    wait_for("a HAL fault after the master went", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()).is_fault()
    });
    // Master back: healthy again once odometry flows.
    r.core = Roscore::start(&r.env);
    r.base = FakeBase::start(&r.env, CMD);
    wait_for("the HAL healthy again", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()) == HalHealth::Ok
    });

    // Bridge killed: no heartbeat → fault within the heartbeat timeout.
    signal_kill(&mut r.bridge);
    let t_kill = monotonic_ns();
    wait_for("a HAL fault after the bridge died", LONG, || {
        let _ = hal.feedback();
        hal.health(monotonic_ns()).is_fault()
    });
    println!(
        "bridge SIGKILL -> HAL fault after {:.0} ms",
        (monotonic_ns() - t_kill) as f64 * 1e-6
    );
}

fn signal_kill(b: &mut Bridge) {
    let _ = b.child.kill();
    let _ = b.child.wait();
}
