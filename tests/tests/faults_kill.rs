//! Fault matrix rows "SIGKILL at random moments" and "perception dropouts" (issue
//! 17.1, `docs/faults.md`), in real time at a 0.1 s period over real shared memory:
//!
//! * `basepushd`, `basepush-sim` and a perception publisher are each killed with
//!   SIGKILL at seeded random moments and restarted at once, with nobody cleaning
//!   `/dev/shm`: the recovery time (restart → the base driven again) is printed as
//!   p50/max, and no command ever drives the base on a stale input;
//! * the perception publisher is frozen (SIGSTOP) for 0.1–5 s: the daemon stops the
//!   base within 4 periods of the last sample and drives again after it resumes.
//!
//! CI runs 5 kills per process; `BASEPUSH_SOAK=1` runs 50 (seed: `BASEPUSH_FAULT_SEED`,
//! default 17). Run one at a time:
//! `cargo test -p basepush-tests --test faults_kill -- --test-threads=1 --nocapture`.

use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::CommandMode;
use basepush_tests::faults::{
    Observer, Rng, drives, ensure_no_stale_drive, ms, p50_max, seed, soak, spawn_daemon,
    spawn_publisher,
};
use basepush_tests::{Process, scratch_dir, spawn_sim, unique_prefix};
use nix::sys::signal::Signal;

const PERIOD: Duration = Duration::from_millis(100);
/// Stale after 3 periods (`stale_*_periods`), noticed by the next cycle.
const STALE_NS: u64 = 4 * 100_000_000;
/// Longer than any recovery may take before the test calls it lost.
const RECOVERY_TIMEOUT: Duration = Duration::from_secs(10);

fn kills() -> usize {
    if soak() { 50 } else { 5 }
}

fn kill(p: &mut Process) -> anyhow::Result<()> {
    p.signal(Signal::SIGKILL)?;
    p.wait(Duration::from_secs(5))?;
    Ok(())
}

fn stop(mut p: Process) -> anyhow::Result<()> {
    p.signal(Signal::SIGTERM)?;
    let st = p.wait(Duration::from_secs(10))?;
    ensure!(st.success(), "exited {st}:\n{}", p.stderr_text());
    Ok(())
}

fn report(what: &str, recoveries: &[Duration], seed: u64) {
    let (p50, max) = p50_max(recoveries);
    println!(
        "SIGKILL {what}: {} kills (seed {seed}), recovery p50 {:.0} ms, max {:.0} ms",
        recoveries.len(),
        ms(p50),
        ms(max)
    );
}

/// SIGKILLs `source` (a source of input: `what`) and waits for the daemon's Stop
/// command; returns the time from the kill to it.
fn kill_until_stopped(
    obs: &mut Observer,
    source: &mut Process,
    i: usize,
    what: &str,
) -> anyhow::Result<Duration> {
    kill(source)?;
    let killed = Instant::now();
    obs.until_command(killed, RECOVERY_TIMEOUT, |c| {
        c.mode == CommandMode::Stop.code()
    })?
    .with_context(|| format!("kill {i}: no stop after {what} died"))
}

/// Waits for the first drive command after a restart at `restarted`; returns the time
/// from the restart to it.
fn driving_again(
    obs: &mut Observer,
    restarted: Instant,
    i: usize,
    daemon: &Process,
) -> anyhow::Result<Duration> {
    obs.until_command(restarted, RECOVERY_TIMEOUT, drives)?
        .with_context(|| {
            format!(
                "kill {i}: no drive after the restart:\n{}",
                daemon.stderr_text()
            )
        })
}

/// Prints the stop times after the kills of a source of input and checks them: each
/// within 4 periods (the 3-period staleness and one cycle), never a drive on stale
/// input.
fn check_stops(stops: &[Duration], obs: &Observer) -> anyhow::Result<()> {
    let (p50, max) = p50_max(stops);
    println!(
        "  stop after the kill: p50 {:.0} ms, max {:.0} ms",
        ms(p50),
        ms(max)
    );
    ensure!(
        max <= 4 * PERIOD + Duration::from_millis(50),
        "a stop came {max:?} after the kill"
    );
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}

#[test]
fn sigkill_of_the_daemon_at_random_moments_recovers_and_never_drives_on_stale_input()
-> anyhow::Result<()> {
    let seed = seed();
    let mut rng = Rng::new(seed ^ 1);
    let prefix = unique_prefix("kd");
    let dir = scratch_dir("faults-kill-daemon")?;
    let mut obs = Observer::open(&prefix)?;
    let publisher = spawn_publisher(&prefix, 3600.0, 5, &[], &dir.join("pub.err"))?;
    let mut daemon = spawn_daemon(&prefix, &[], &dir.join("d0.err"))?;
    obs.until_command(Instant::now(), RECOVERY_TIMEOUT, drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let mut recoveries = Vec::new();
    for i in 0..kills() {
        obs.watch(rng.duration(Duration::from_millis(200), Duration::from_millis(1500)))?;
        kill(&mut daemon)?;
        let restarted = Instant::now();
        daemon = spawn_daemon(&prefix, &[], &dir.join(format!("d{}.err", i + 1)))?;
        recoveries.push(driving_again(&mut obs, restarted, i, &daemon)?);
    }
    stop(daemon)?;
    drop(publisher);
    report("basepushd", &recoveries, seed);
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}

#[test]
fn sigkill_of_the_simulator_at_random_moments_stops_the_base_and_recovers() -> anyhow::Result<()> {
    let seed = seed();
    let mut rng = Rng::new(seed ^ 2);
    let prefix = unique_prefix("ks");
    let dir = scratch_dir("faults-kill-sim")?;
    let mut obs = Observer::open(&prefix)?;
    let sim_args = ["--period", "0.1"];
    let mut sim = spawn_sim("realtime", &prefix, &sim_args, &dir.join("s0.err"))?;
    let daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let goal = spawn_publisher(&prefix, 3600.0, 5, &["--only-goal"], &dir.join("goal.err"))?;
    obs.until_command(Instant::now(), RECOVERY_TIMEOUT, drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let (mut recoveries, mut stops) = (Vec::new(), Vec::new());
    for i in 0..kills() {
        obs.watch(rng.duration(Duration::from_millis(300), Duration::from_millis(2000)))?;
        stops.push(kill_until_stopped(&mut obs, &mut sim, i, "the simulator")?);
        let restarted = Instant::now();
        sim = spawn_sim(
            "realtime",
            &prefix,
            &sim_args,
            &dir.join(format!("s{}.err", i + 1)),
        )?;
        recoveries.push(driving_again(&mut obs, restarted, i, &daemon)?);
    }
    stop(daemon)?;
    drop((goal, sim));
    report("basepush-sim", &recoveries, seed);
    check_stops(&stops, &obs)
}

#[test]
fn sigkill_of_a_perception_publisher_stops_the_base_and_its_restart_drives_again()
-> anyhow::Result<()> {
    let seed = seed();
    let mut rng = Rng::new(seed ^ 3);
    let prefix = unique_prefix("kp");
    let dir = scratch_dir("faults-kill-perception")?;
    let mut obs = Observer::open(&prefix)?;
    let daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let mut perception = spawn_publisher(&prefix, 3600.0, 5, &[], &dir.join("p0.err"))?;
    obs.until_command(Instant::now(), RECOVERY_TIMEOUT, drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let (mut recoveries, mut stops) = (Vec::new(), Vec::new());
    for i in 0..kills() {
        obs.watch(rng.duration(Duration::from_millis(300), Duration::from_millis(1500)))?;
        stops.push(kill_until_stopped(
            &mut obs,
            &mut perception,
            i,
            "perception",
        )?);
        obs.watch(rng.duration(Duration::ZERO, Duration::from_millis(500)))?;
        let restarted = Instant::now();
        // The restarted tracker numbers its samples from 1 again; the goal stays latched.
        perception = spawn_publisher(
            &prefix,
            3600.0,
            0,
            &[],
            &dir.join(format!("p{}.err", i + 1)),
        )?;
        recoveries.push(driving_again(&mut obs, restarted, i, &daemon)?);
    }
    stop(daemon)?;
    drop(perception);
    report("perception publisher", &recoveries, seed);
    check_stops(&stops, &obs)
}

#[test]
fn perception_dropouts_of_0_1_to_5_s_stop_the_base_in_time_and_it_resumes() -> anyhow::Result<()> {
    let seed = seed();
    let mut rng = Rng::new(seed ^ 4);
    let prefix = unique_prefix("drop");
    let dir = scratch_dir("faults-dropout")?;
    let mut obs = Observer::open(&prefix)?;
    let daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let perception = spawn_publisher(&prefix, 3600.0, 5, &[], &dir.join("p.err"))?;
    obs.until_command(Instant::now(), RECOVERY_TIMEOUT, drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let mut gaps: Vec<Duration> = [100, 200, 500, 1000, 2000, 5000]
        .into_iter()
        .map(Duration::from_millis)
        .collect();
    if soak() {
        for _ in 0..30 {
            gaps.push(rng.duration(Duration::from_millis(100), Duration::from_millis(5000)));
        }
    }
    println!("dropout  stop after the last sample  resumed after");
    for gap in gaps {
        obs.watch(rng.duration(Duration::from_millis(500), Duration::from_millis(1500)))?;
        perception.signal(Signal::SIGSTOP)?;
        let frozen = Instant::now();
        obs.watch(gap)?;
        let last_sample = obs.seen.object_stamps.iter().copied().max().unwrap_or(0);
        perception.signal(Signal::SIGCONT)?;
        let resumed_at = Instant::now();
        // The first stop commanded after the freeze, measured from the last sample.
        let stop = obs
            .seen
            .commands
            .iter()
            .find(|(at, c)| *at >= frozen && c.mode == CommandMode::Stop.code())
            .map(|(_, c)| c.stamp_ns.saturating_sub(last_sample));
        let resumed = obs
            .until_command(resumed_at, RECOVERY_TIMEOUT, drives)?
            .with_context(|| {
                format!(
                    "no drive after a {gap:?} dropout:\n{}",
                    daemon.stderr_text()
                )
            })?;
        println!(
            "{:>6.1} s  {:>26}  {:>10.0} ms",
            gap.as_secs_f64(),
            stop.map_or("none (not stale)".to_owned(), |s| format!(
                "{:.0} ms",
                s as f64 / 1e6
            )),
            ms(resumed)
        );
        // Longer than the staleness bound (3 periods): the base must have been stopped,
        // within 4 periods of the last sample (plus the cycle's wake-up lateness).
        if gap >= 4 * PERIOD {
            let stop = stop.with_context(|| format!("no stop during a {gap:?} dropout"))?;
            ensure!(
                stop <= STALE_NS + 10_000_000,
                "the stop came {stop} ns after the last sample of a {gap:?} dropout"
            );
        }
    }
    stop(daemon)?;
    drop(perception);
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}
