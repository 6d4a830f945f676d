//! Fault matrix row "hostile publisher on every input service" (issue 17.1). Invalid
//! samples (random bytes, NaN, ±inf, huge values, future / negative / other-clock
//! stamps, unknown codes, rewinding and wrapping sequence numbers;
//! `basepush_tests::hostile`) reach the daemon two ways:
//!
//! - **goals**, from a second process: the goal service admits several publishers
//!   (operators' tools), so `basepush-hostile-publisher` joins a lockstep run of
//!   `basepushd` with `basepush-sim` over iceoryx2. Robot and object services admit
//!   one publisher, so the same hostile process is refused there at connection
//!   (checked here too): a stray process cannot reach those streams at all;
//! - **robot and object states from the stream's own publisher** (a buggy perception
//!   process, the one the service admits): interleaved with the simulator's samples
//!   in the daemon's loop body in-process (`SimHarness`, the lockstep loop of
//!   `basepushd` without the transport, bit-identical to it by
//!   `tests/tests/lockstep_equals_eval.rs`).
//!
//! Either way the daemon must not panic, must reject and count every hostile sample,
//! and its command stream must be bit-identical to the clean run's.
//!
//! CI: 9 000 hostile states and 9 000 hostile goals; `BASEPUSH_SOAK=1`: 10⁵ each. Run:
//! `cargo test -p basepush-tests --test faults_hostile -- --test-threads=1 --nocapture`.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, ensure};
use basepush_daemon::config::Config;
use basepush_daemon::runtime::harness::SimHarness;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::{Pose2, PushGoal, WheelCommand};
use basepush_tests::faults::{Observer, daemon_binary, seed, soak};
use basepush_tests::hostile::Hostile;
use basepush_tests::{Process, binary, scratch_dir, spawn_sim, unique_prefix, workspace_root};
use nix::sys::signal::Signal;

/// Hostile samples per lockstep tick (the daemon's buffer per service is 64).
const PER_TICK: u64 = 30;

struct Run {
    commands: Vec<u8>,
    rejected: u64,
    sent: u64,
    /// The hostile process was refused the robot and the object service.
    refused_states: bool,
}

/// Simulated seconds of both runs: enough ticks (0.1 s each) for `count` hostile
/// samples, plus a margin.
fn seconds_for(count: u64) -> String {
    // the hostile process sends PER_TICK per tick it sees, and sees about one tick
    // in four of a lockstep run (the pair runs faster than it polls)
    ((count / PER_TICK) as f64 * 0.4 + 10.0)
        .max(40.0)
        .to_string()
}

fn lockstep_run(
    dir: &Path,
    name: &str,
    seconds: &str,
    hostile: Option<u64>,
) -> anyhow::Result<Run> {
    let prefix = unique_prefix(&format!("hostile{name}"));
    let mut obs = Observer::open(&prefix)?;
    let cmds = dir.join(format!("{name}.cmd"));
    let mut daemon = Process::spawn(
        &daemon_binary()?,
        &["--lockstep", "--prefix", &prefix],
        &dir.join(format!("{name}-basepushd.err")),
    )?;
    let cmds_s = cmds.to_string_lossy().into_owned();
    let mut sim = spawn_sim(
        "lockstep",
        &prefix,
        &[
            "--goal",
            "1.5",
            "0.3",
            "0",
            "--duration",
            seconds,
            "--commands-out",
            &cmds_s,
            "--lockstep-timeout",
            "60",
        ],
        &dir.join(format!("{name}-sim.err")),
    )?;
    // after the simulator holds its publishers: the hostile process must find the
    // robot and object services taken
    std::thread::sleep(Duration::from_millis(300));
    let mut publisher = match hostile {
        Some(n) => Some(Process::spawn(
            &binary("basepush-tests", "basepush-hostile-publisher")?,
            &[
                "--prefix",
                &prefix,
                "--count",
                &n.to_string(),
                "--per-tick",
                &PER_TICK.to_string(),
                "--seed",
                &seed().to_string(),
            ],
            &dir.join(format!("{name}-hostile.err")),
        )?),
        None => None,
    };
    while sim.exited()?.is_none() {
        obs.watch(Duration::from_millis(20))?;
    }
    let st = sim.wait(Duration::from_secs(1))?;
    ensure!(
        st.success(),
        "basepush-sim exited {st}:\n{}\nbasepushd:\n{}",
        sim.stderr_text(),
        daemon.stderr_text()
    );
    let (sent, refused_states) = match publisher.as_mut() {
        Some(p) => {
            let st = p.wait(Duration::from_secs(30))?;
            let err = p.stderr_text();
            ensure!(st.success(), "the hostile publisher exited {st}:\n{err}");
            let sent = err
                .lines()
                .find_map(|l| l.strip_prefix("sent "))
                .and_then(|n| n.trim().parse().ok())
                .with_context(|| format!("no count from the hostile publisher:\n{err}"))?;
            let refused = err.contains("refused robot") && err.contains("refused object");
            (sent, refused)
        }
        None => (0, false),
    };
    // The final status (published at shutdown) carries the last count.
    daemon.signal(Signal::SIGTERM)?;
    while daemon.exited()?.is_none() {
        obs.watch(Duration::from_millis(20))?;
    }
    obs.drain()?;
    let st = daemon.wait(Duration::from_secs(1))?;
    let err = daemon.stderr_text();
    ensure!(st.success(), "basepushd exited {st}:\n{err}");
    ensure!(!err.contains("panicked"), "basepushd panicked:\n{err}");
    let rejected = obs
        .seen
        .status
        .iter()
        .map(|(_, s)| s.rejected_inputs)
        .max()
        .context("no status")?;
    let commands = std::fs::read(&cmds).with_context(|| format!("reading {}", cmds.display()))?;
    Ok(Run {
        commands,
        rejected,
        sent,
        refused_states,
    })
}

#[test]
fn hostile_goals_from_another_process_are_rejected_counted_and_change_nothing() -> anyhow::Result<()>
{
    let count = if soak() { 100_000 } else { 9_000 };
    let dir = scratch_dir("faults-hostile")?;
    let seconds = seconds_for(count);
    let clean = lockstep_run(&dir, "clean", &seconds, None)?;
    let attacked = lockstep_run(&dir, "attacked", &seconds, Some(count))?;
    println!(
        "hostile goal publisher: {} goals sent (seed {}), {} rejected and counted; robot and \
         object services refused it: {}; clean run {} rejected; command streams {} bytes / \
         {} bytes, identical: {}",
        attacked.sent,
        seed(),
        attacked.rejected,
        attacked.refused_states,
        clean.rejected,
        clean.commands.len(),
        attacked.commands.len(),
        clean.commands == attacked.commands
    );
    ensure!(
        attacked.sent == count,
        "only {} of {count} sent",
        attacked.sent
    );
    ensure!(
        attacked.refused_states,
        "a second publisher got onto the robot or object service"
    );
    ensure!(
        clean.rejected == 0,
        "the clean run rejected {}",
        clean.rejected
    );
    ensure!(
        attacked.rejected == attacked.sent,
        "{} rejections counted for {} hostile samples",
        attacked.rejected,
        attacked.sent
    );
    ensure!(!clean.commands.is_empty(), "no commands recorded");
    ensure!(
        clean.commands == attacked.commands,
        "the hostile samples changed the daemon's commands"
    );
    Ok(())
}

/// One in-process lockstep episode of the default configuration on the shipped
/// scenario, long enough for `count` hostile samples at `PER_TICK` per tick; with
/// `attack`, they ride in the simulator's own robot and object streams, half before
/// and half after its samples. Returns the wheel commands, the rejections counted and
/// the samples sent.
fn in_process_run(count: u64, attack: bool) -> anyhow::Result<(Vec<WheelCommand>, u64, u64)> {
    let scenario = Scenario::load(workspace_root().join("config/scenarios/tiago-box.toml"))?;
    let config = Config::default();
    let mut harness = SimHarness::from_config(&config)?;
    let mut sim = SimCore::new(&scenario, SimOptions::lockstep(seed(), config.period_ns()))?;
    let [bx, by, bt] = scenario.box_pose;
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(bx + 1.0, by + 0.2, bt),
        pos_tolerance: 0.05,
        yaw_tolerance: 5f64.to_radians(),
    };
    let mut hostile_gen = Hostile::new(seed());
    let (mut left, mut sent) = (if attack { count } else { 0 }, 0u64);
    let ticks = (count / PER_TICK).max(300) + 20;
    let mut commands = Vec::new();
    let mut rejected = 0;
    for tick in 0..ticks {
        let mut out = sim.output().clone();
        let now = out.stamp_ns;
        for _ in 0..PER_TICK.min(left) {
            // alternate streams and sides of the simulator's own samples
            let before = sent % 4 < 2;
            if sent % 2 == 0 {
                let s = hostile_gen.robot(now);
                if before {
                    out.robot_mocap.insert(0, s)
                } else {
                    out.robot_mocap.push(s)
                }
            } else {
                let s = hostile_gen.object(now);
                if before {
                    out.object_mocap.insert(0, s)
                } else {
                    out.object_mocap.push(s)
                }
            }
            sent += 1;
            left -= 1;
        }
        let c = harness.cycle(&out, (tick == 0).then_some(&goal));
        rejected = c.telemetry.counters.rejected_inputs;
        commands.extend(c.command);
        sim.tick(c.command.as_ref());
    }
    Ok((commands, rejected, sent))
}

#[test]
fn hostile_states_from_the_streams_own_publisher_are_rejected_counted_and_change_nothing()
-> anyhow::Result<()> {
    let count = if soak() { 100_000 } else { 9_000 };
    let (clean, clean_rejected, _) = in_process_run(count, false)?;
    let (attacked, rejected, sent) = in_process_run(count, true)?;
    let moved = clean
        .iter()
        .filter(|c| c.left != 0.0 || c.right != 0.0)
        .count();
    println!(
        "hostile robot/object states in the streams' own publisher: {sent} sent (seed {}), \
         {rejected} rejected and counted; clean run {clean_rejected} rejected; {} commands \
         ({moved} moving), identical: {}",
        seed(),
        clean.len(),
        clean == attacked
    );
    ensure!(sent == count, "only {sent} of {count} sent");
    ensure!(
        clean_rejected == 0,
        "the clean run rejected {clean_rejected}"
    );
    ensure!(rejected == sent, "{rejected} rejections for {sent} samples");
    ensure!(
        moved > 100,
        "the clean run hardly drove ({moved} moving commands)"
    );
    ensure!(
        clean == attacked,
        "the hostile samples changed the commands"
    );
    Ok(())
}
