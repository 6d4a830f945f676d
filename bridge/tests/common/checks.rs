//! The checks the ROS 1 and ROS 2 end-to-end tests share: the same bridge behaviour
//! over either link, observed through the test's daemon stand-in and the base
//! stand-in (rospy or Cyclone DDS).

use super::{Bridge, Daemon, FakeBase, percentile, sleep_until};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_tiago_bridge::config::BaseConfig;
use basepush_tiago_bridge::kinematics::{BodyTwist, body_to_wheels, wheels_to_body};
use std::time::Duration;

/// Drives constant wheel speeds at 100 Hz for `secs`; returns the last stamp.
pub fn drive_for(d: &mut Daemon, left: f64, right: f64, secs: f64) -> u64 {
    let t0 = monotonic_ns();
    let n = (secs * 100.0) as u64;
    let mut last = 0;
    for k in 0..n {
        sleep_until(t0 + k * 10_000_000);
        last = d.drive(left, right);
    }
    last
}

/// The Twists the base received after `t_ns`: (monotonic ns, v, ω).
pub fn twists_after(base: &FakeBase, t_ns: u64) -> Vec<(u64, f64, f64)> {
    base.twists().into_iter().filter(|t| t.0 > t_ns).collect()
}

/// WheelCommand publish → Twist receipt at the base, ns, sorted, over a 600-command
/// slow ramp at 100 Hz (0.1 m/s², inside a_max: every command's Twist is exactly its
/// own value, so each receipt is matched to its command by value); prints p50, p99
/// and max after `label`. At least 90 % of the commands must be matched.
pub fn command_latency(label: &str, d: &mut Daemon, base: &FakeBase) -> Vec<u64> {
    let b = BaseConfig::default();
    let n = 600u64;
    let t0 = monotonic_ns() + 10_000_000;
    let mut sent = Vec::with_capacity(n as usize);
    for k in 1..=n {
        sleep_until(t0 + k * 10_000_000);
        let v = 0.001 * k as f64;
        let (l, rr) = body_to_wheels(&b, BodyTwist { v, omega: 0.0 });
        let stamp = d.drive(l, rr);
        sent.push((stamp, wheels_to_body(&b, l, rr).v));
    }
    std::thread::sleep(Duration::from_millis(100));
    let tw = twists_after(base, t0);
    let mut lat = Vec::new();
    let mut j = 0;
    for (stamp, v) in &sent {
        while j < tw.len() && tw[j].0 < *stamp {
            j += 1;
        }
        if let Some(t) = tw[j..].iter().find(|t| t.1 == *v) {
            lat.push(t.0 - stamp);
        }
    }
    assert!(
        lat.len() as u64 >= n * 9 / 10,
        "matched {} of {n}",
        lat.len()
    );
    lat.sort_unstable();
    println!(
        "{label}: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms over {} commands (poll 0.5 ms)",
        percentile(&lat, 50.0) as f64 * 1e-6,
        percentile(&lat, 99.0) as f64 * 1e-6,
        *lat.last().unwrap() as f64 * 1e-6,
        lat.len()
    );
    lat
}

/// Commands, then silence: zero Twists within 0.25 s of the last command (the base
/// controller's own timeout) and not before 0.15 s, exactly `stop_repeats` (3) of
/// them, then nothing. Then commands again and SIGTERM while driving: the last Twists
/// the base hears are zero, and the bridge exits 0. The bridge must run with a 0.2 s
/// command timeout.
pub fn stale_stop_then_sigterm(label: &str, d: &mut Daemon, base: &FakeBase, bridge: &mut Bridge) {
    let last = drive_for(d, 3.0, 3.0, 0.6);
    std::thread::sleep(Duration::from_millis(800));
    let tw = twists_after(base, last);
    let zeros: Vec<_> = tw.iter().filter(|t| t.1 == 0.0 && t.2 == 0.0).collect();
    assert!(
        !zeros.is_empty(),
        "no zero Twist after the commands stopped: {tw:?}"
    );
    let first_zero = zeros[0].0 - last;
    println!(
        "{label}: last command -> first zero Twist: {:.1} ms",
        first_zero as f64 * 1e-6
    );
    assert!(
        first_zero <= 250_000_000,
        "zero Twist {} ms after the last command",
        first_zero / 1_000_000
    );
    assert!(
        first_zero >= 150_000_000,
        "stopped too early: {} ms",
        first_zero / 1_000_000
    );
    assert_eq!(zeros.len(), 3, "stop_repeats zero Twists: {tw:?}");
    let after_stop = twists_after(base, zeros[2].0);
    assert!(
        after_stop.is_empty(),
        "the bridge did not go quiet: {after_stop:?}"
    );
    let hb = d.heartbeat().unwrap();
    assert!(hb.stale_stops >= 1 && hb.commanding == 0);

    // Commands again (the sequence guard was reset), then SIGTERM while driving.
    drive_for(d, 3.0, 3.0, 0.5);
    let t_term = monotonic_ns();
    let status = bridge.terminate();
    assert!(
        status.success(),
        "exit {status}; log:\n{}",
        bridge.log_text()
    );
    std::thread::sleep(Duration::from_millis(100));
    let tw = twists_after(base, t_term);
    assert!(!tw.is_empty(), "no Twist after SIGTERM");
    let (_, v, w) = *tw.last().unwrap();
    assert!(v == 0.0 && w == 0.0, "last Twist after SIGTERM ({v}, {w})");
}
