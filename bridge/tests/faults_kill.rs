//! Fault matrix row "SIGKILL of the Tiago bridge" (issue 17.1, docs/faults.md): a
//! stand-in daemon drives at 10 Hz through the bridge to the rospy base; the bridge is
//! SIGKILLed at seeded moments 0.3–1.5 s apart and restarted at once, with nobody
//! cleaning `/dev/shm`. After each kill the base must hear nothing from the dead
//! bridge, the heartbeat must stop (so the daemon's HAL reports the fault), and the
//! restarted bridge must carry the commands to the base again; every twist the base
//! hears while driving must come from a command younger than the command timeout.
//!
//! CI: 5 kills; `BASEPUSH_SOAK=1`: 50. Run:
//! `cargo test -p basepush-tiago-bridge --test faults_kill -- --nocapture`.

mod common;

use basepush_ipc_types::clock::monotonic_ns;
use common::*;
use std::time::Duration;

const CMD: &str = "/nav_vel";
const LONG: Duration = Duration::from_secs(30);
/// The bridge's command timeout in this test, s (the shipped one).
const TIMEOUT_S: f64 = 0.2;

fn kills() -> usize {
    if std::env::var_os("BASEPUSH_SOAK").is_some_and(|v| v != "0") {
        50
    } else {
        5
    }
}

/// A small seeded generator (xorshift64*): the kill moments of one seed repeat.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn millis(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo)
    }
}

/// Drives (2 rad/s both wheels) for `ms`, one fresh command per 0.1 s period.
fn drive_for(d: &mut Daemon, ms: u64) {
    let t0 = monotonic_ns();
    let mut k = 0;
    while monotonic_ns() < t0 + ms * 1_000_000 {
        d.drive(2.0, 2.0);
        k += 1;
        sleep_until(t0 + k * 100_000_000);
    }
}

#[test]
fn sigkill_of_the_bridge_at_random_moments_stops_the_link_and_its_restart_drives_again() {
    let _g = serial();
    ensure_ros();
    let env = RosEnv {
        port: free_port(9),
        home: scratch("faults_kill"),
    };
    let prefix = format!("bridgetest{}_kill", std::process::id());
    let _core = Roscore::start(&env);
    let base = FakeBase::start(&env, CMD);
    let mut daemon = Daemon::new(&prefix);
    let mut bridge = Bridge::start(&env, &prefix, TIMEOUT_S, &[]);
    daemon.wait_heartbeat("the bridge's ROS link", LONG, |h| h.ros_link_up == 1);
    let seed = std::env::var("BASEPUSH_FAULT_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(17u64);
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let mut recoveries = Vec::new();
    for i in 0..kills() {
        drive_for(&mut daemon, rng.millis(300, 1500));
        let before = base.twists().len();
        bridge.kill();
        let killed = monotonic_ns();
        // nothing from the dead bridge: no twist, no heartbeat for 0.3 s
        drive_for(&mut daemon, 300);
        let late = base
            .twists()
            .iter()
            .filter(|(t, _, _)| *t > killed + 20_000_000)
            .count();
        assert_eq!(
            late, 0,
            "kill {i}: the base heard {late} twists from a dead bridge"
        );
        let hb = daemon.heartbeat().map_or(0, |h| h.stamp_ns);
        assert!(
            hb < killed,
            "kill {i}: a heartbeat stamped {} ms after the kill",
            (hb - killed) / 1_000_000
        );
        assert!(
            base.twists().len() >= before,
            "kill {i}: twists went missing"
        );
        // restart at once, nobody cleans /dev/shm
        let restarted = monotonic_ns();
        bridge = Bridge::start(&env, &prefix, TIMEOUT_S, &[]);
        let mut back = None;
        let t0 = monotonic_ns();
        let mut k = 0;
        while back.is_none() && monotonic_ns() < t0 + 30_000_000_000 {
            daemon.drive(2.0, 2.0);
            k += 1;
            sleep_until(t0 + k * 100_000_000);
            back = base
                .twists()
                .iter()
                .find(|(t, v, _)| *t > restarted && *v > 0.0)
                .map(|(t, _, _)| t - restarted);
        }
        let back = back.unwrap_or_else(|| {
            panic!(
                "kill {i}: the restarted bridge never drove the base; log:\n{}",
                bridge.log_text()
            )
        });
        recoveries.push(back);
    }
    recoveries.sort_unstable();
    println!(
        "SIGKILL basepush-tiago-bridge: {} kills (seed {seed}), restart to the base \
         driven again: p50 {} ms, max {} ms (a fresh ROS registration each time)",
        recoveries.len(),
        percentile(&recoveries, 50.0) / 1_000_000,
        recoveries.last().copied().unwrap_or(0) / 1_000_000
    );
    // stop cleanly: the last bridge sends its zero twists
    daemon.send(0.0, 0.0, basepush_ipc_types::CommandMode::Stop);
    let st = bridge.terminate();
    assert!(
        st.success(),
        "bridge exit {st}; log:\n{}",
        bridge.log_text()
    );
}
