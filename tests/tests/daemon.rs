//! `basepushd` as a process over real iceoryx2 (issue 5's checks). Run one at a
//! time: `cargo test -p basepush-tests --test daemon -- --test-threads=1 --nocapture`.
//!
//! * the box's publisher stops → the daemon commands a stop within 4 periods and its
//!   status says why;
//! * `kill -9` of the daemon mid-push, then a restart: it comes up without anyone
//!   cleaning shared memory and the simulator sees commands again within 1 s;
//! * realtime runs of 30 s at 100 ms and 10 ms with `basepush-sim`: the figures are
//!   printed, and at 100 ms no deadline is missed.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{
    CommandMode, ControllerStatus, ObjectSource, ObjectState, Pose2, PushGoal, RobotSource,
    RobotState, SafeStopReason, ServiceNames, WheelCommand,
};
use basepush_tests::{Process, binary, scratch_dir, spawn_sim, unique_prefix};
use nix::sys::signal::Signal;

fn daemon_binary() -> anyhow::Result<PathBuf> {
    binary("basepush-daemon", "basepushd")
}

use basepush_ipc_types::clock::monotonic_ns as now_ns;

fn start_daemon(prefix: &str, period: &str, dir: &Path, name: &str) -> anyhow::Result<Process> {
    Process::spawn(
        &daemon_binary()?,
        &["--prefix", prefix, "--period", period, "--realtime"],
        &dir.join(format!("{name}.err")),
    )
}

/// The test's side of the daemon's services: it watches commands and status and
/// can stand in for perception and the goal-giving operator.
struct Peer {
    commands: IpcSubscriber<WheelCommand>,
    status: IpcSubscriber<ControllerStatus>,
    robot: IpcPublisher<RobotState>,
    odometry: IpcPublisher<RobotState>,
    object: IpcPublisher<ObjectState>,
    goal: IpcPublisher<PushGoal>,
    _services: PeerServices,
    _node: IpcNode,
}

/// The services the peer keeps open (commands, status, robot, odometry, object, goal).
type PeerServices = (
    IpcPubSub<WheelCommand>,
    IpcPubSub<ControllerStatus>,
    IpcPubSub<RobotState>,
    IpcPubSub<RobotState>,
    IpcPubSub<ObjectState>,
    IpcPubSub<PushGoal>,
);

impl Peer {
    fn open(prefix: &str) -> anyhow::Result<Self> {
        let n = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("test-peer-{prefix}"), false)?;
        let cmd_s =
            ipc::open_service::<WheelCommand>(&node, &n.sim_wheel_command(), Qos::Commands)?;
        let st_s =
            ipc::open_service::<ControllerStatus>(&node, &n.controller_status(), Qos::Samples)?;
        let rob_s = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
        let odo_s = ipc::open_service::<RobotState>(&node, &n.robot_odometry(), Qos::Samples)?;
        let obj_s = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
        let goal_s = ipc::open_service::<PushGoal>(&node, &n.push_goal(), Qos::Goals)?;
        Ok(Self {
            commands: ipc::subscriber(&cmd_s, "commands")?,
            status: ipc::subscriber(&st_s, "status")?,
            robot: ipc::publisher(&rob_s, "robot")?,
            odometry: ipc::publisher(&odo_s, "odometry")?,
            object: ipc::publisher(&obj_s, "object")?,
            goal: ipc::publisher(&goal_s, "goal")?,
            _services: (cmd_s, st_s, rob_s, odo_s, obj_s, goal_s),
            _node: node,
        })
    }

    fn send_goal(&self, seq: u64, x: f64, y: f64) -> anyhow::Result<()> {
        ipc::send(
            &self.goal,
            PushGoal {
                stamp_ns: now_ns(),
                seq,
                id: 7,
                pose: Pose2::new(x, y, 0.0),
                pos_tolerance: 0.05,
                yaw_tolerance: 0.1,
            },
        )
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok(())
    }

    fn drain<T: Copy + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
        sub: &IpcSubscriber<T>,
        into: &mut Vec<T>,
    ) -> anyhow::Result<()> {
        while let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            into.push(*s.payload());
        }
        Ok(())
    }
}

#[test]
fn box_publishing_stops_and_the_daemon_commands_a_stop_within_four_periods() -> anyhow::Result<()> {
    let prefix = unique_prefix("stale");
    let dir = scratch_dir("daemon-stale")?;
    let peer = Peer::open(&prefix)?;
    let mut daemon = start_daemon(&prefix, "0.1", &dir, "basepushd")?;
    let period_ns = 100_000_000u64;

    let (mut cmds, mut statuses) = (Vec::new(), Vec::new());
    let start = Instant::now();
    let mut seq = 0u64;
    let mut last_object_ns = 0u64;
    while start.elapsed() < Duration::from_millis(4000) {
        seq += 1;
        let t = now_ns();
        let robot = RobotState {
            stamp_ns: t,
            seq,
            pose: Pose2::new(-1.5, 0.0, 0.0),
            source: RobotSource::MotionCapture.code(),
            ..Default::default()
        };
        ipc::send(&peer.robot, robot).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let odo = RobotState {
            source: RobotSource::Odometry.code(),
            ..robot
        };
        ipc::send(&peer.odometry, odo).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        // The box's tracker publishes for 2.5 s, then falls silent.
        if start.elapsed() < Duration::from_millis(2500) {
            let object = ObjectState {
                stamp_ns: t,
                seq,
                pose: Pose2::new(0.0, 0.0, 0.0),
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
                ..Default::default()
            };
            ipc::send(&peer.object, object).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            last_object_ns = t;
        }
        if seq == 50 {
            peer.send_goal(1, 1.5, 0.3)?;
        }
        Peer::drain(&peer.commands, &mut cmds)?;
        Peer::drain(&peer.status, &mut statuses)?;
        std::thread::sleep(Duration::from_millis(10));
    }
    daemon.signal(Signal::SIGTERM)?;
    let status = daemon.wait(Duration::from_secs(10))?;
    let err = daemon.stderr_text();
    ensure!(status.success(), "basepushd exited {status}:\n{err}");

    let drove = cmds
        .iter()
        .filter(|c| c.stamp_ns < last_object_ns && c.mode == CommandMode::Drive.code())
        .count();
    let first_stop = cmds
        .iter()
        .find(|c| c.stamp_ns > last_object_ns && c.mode == CommandMode::Stop.code())
        .context("no stop command after the box went silent")?;
    let delay = first_stop.stamp_ns - last_object_ns;
    let reason = statuses
        .iter()
        .find(|s| s.stamp_ns > last_object_ns && s.safe_stop_reason != 0)
        .map(|s| SafeStopReason::from_code(s.safe_stop_reason));
    println!(
        "stale box: {} commands ({drove} drive before the silence), first stop {:.1} ms = \
         {:.2} periods after the last box sample; status reason {reason:?}",
        cmds.len(),
        delay as f64 / 1e6,
        delay as f64 / period_ns as f64
    );
    ensure!(
        drove > 0,
        "the daemon never drove while the box was seen:\n{err}"
    );
    // Stale once older than 3 periods, seen at the next cycle: at most 4 periods
    // after the sample, plus that cycle's wake-up lateness (µs; 10 ms of slack).
    ensure!(
        delay <= 4 * period_ns + 10_000_000,
        "stop came {delay} ns after the last box sample"
    );
    ensure!(
        cmds.iter()
            .filter(|c| c.stamp_ns > last_object_ns + 4 * period_ns)
            .all(|c| c.mode == CommandMode::Stop.code()),
        "a drive command after the stop"
    );
    ensure!(
        reason == Some(Some(SafeStopReason::StaleObjectState)),
        "status must report a stale object state, got {reason:?}"
    );
    Ok(())
}

#[test]
fn kill_9_then_restart_reconnects_and_commands_flow_within_one_second() -> anyhow::Result<()> {
    let prefix = unique_prefix("kill9");
    let dir = scratch_dir("daemon-kill9")?;
    let peer = Peer::open(&prefix)?;
    let _sim = spawn_sim(
        "realtime",
        &prefix,
        &["--period", "0.1"],
        &dir.join("sim.err"),
    )?;
    let mut daemon = start_daemon(&prefix, "0.1", &dir, "basepushd-1")?;
    std::thread::sleep(Duration::from_millis(1000));
    peer.send_goal(1, 1.5, 0.3)?;
    let mut cmds = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(2000) {
        Peer::drain(&peer.commands, &mut cmds)?;
        std::thread::sleep(Duration::from_millis(5));
    }
    ensure!(
        !cmds.is_empty(),
        "no commands before the kill:\n{}",
        daemon.stderr_text()
    );

    daemon.signal(Signal::SIGKILL)?;
    daemon.wait(Duration::from_secs(5))?;
    std::thread::sleep(Duration::from_millis(300));
    Peer::drain(&peer.commands, &mut cmds)?;
    cmds.clear();

    let restarted_at = Instant::now();
    let mut again = start_daemon(&prefix, "0.1", &dir, "basepushd-2")?;
    let mut first = None;
    while restarted_at.elapsed() < Duration::from_secs(5) {
        Peer::drain(&peer.commands, &mut cmds)?;
        if !cmds.is_empty() {
            first = Some(restarted_at.elapsed());
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let err = again.stderr_text();
    let first = first.with_context(|| format!("no command after the restart:\n{err}"))?;
    println!(
        "kill -9 + restart: first command {:.0} ms after the new daemon was started",
        first.as_secs_f64() * 1e3
    );
    ensure!(
        first < Duration::from_secs(1),
        "commands came back after {first:?}:\n{err}"
    );
    again.signal(Signal::SIGTERM)?;
    let status = again.wait(Duration::from_secs(10))?;
    ensure!(
        status.success(),
        "the restarted daemon exited {status}:\n{}",
        again.stderr_text()
    );
    Ok(())
}

fn realtime_run(period: &str, seconds: u64) -> anyhow::Result<ControllerStatus> {
    let prefix = unique_prefix(&format!("rt{}", period.replace('.', "")));
    let dir = scratch_dir(&format!("daemon-rt-{period}"))?;
    let peer = Peer::open(&prefix)?;
    let mut sim = spawn_sim(
        "realtime",
        &prefix,
        &["--period", period],
        &dir.join("sim.err"),
    )?;
    let mut daemon = start_daemon(&prefix, period, &dir, "basepushd")?;
    std::thread::sleep(Duration::from_millis(500));
    peer.send_goal(1, 1.5, 0.3)?;
    let mut statuses = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(seconds) {
        Peer::drain(&peer.status, &mut statuses)?;
        std::thread::sleep(Duration::from_millis(20));
    }
    daemon.signal(Signal::SIGTERM)?;
    // The stop ramp takes at most 2 s; keep reading so that the final status,
    // published just before the exit, is caught.
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_secs(3) {
        Peer::drain(&peer.status, &mut statuses)?;
        std::thread::sleep(Duration::from_millis(5));
    }
    Peer::drain(&peer.status, &mut statuses)?;
    let status = daemon.wait(Duration::from_secs(5))?;
    ensure!(
        status.success(),
        "basepushd exited {status}:\n{}",
        daemon.stderr_text()
    );
    sim.signal(Signal::SIGTERM)?;
    let _ = sim.wait(Duration::from_secs(10));
    statuses
        .last()
        .copied()
        .with_context(|| format!("no status seen:\n{}", daemon.stderr_text()))
}

fn print_figures(period: &str, s: &ControllerStatus) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "realtime {period} s: {} cycles, deadline misses {}, rejected inputs {}, task {:?}, \
         distance to goal {:.3} m\n  wake-up lateness p50/p99/max {:.0}/{:.0}/{:.0} µs\n  \
         compute          p50/p99/max {:.0}/{:.0}/{:.0} µs\n  solve            p50/p99/max \
         {:.0}/{:.0}/{:.0} µs",
        s.cycle,
        s.deadline_misses,
        s.rejected_inputs,
        basepush_ipc_types::TaskState::from_code(s.task_state),
        s.distance_to_goal,
        us(s.lateness.p50_ns),
        us(s.lateness.p99_ns),
        us(s.lateness.max_ns),
        us(s.compute.p50_ns),
        us(s.compute.p99_ns),
        us(s.compute.max_ns),
        us(s.solve.p50_ns),
        us(s.solve.p99_ns),
        us(s.solve.max_ns),
    );
}

#[test]
fn realtime_30_s_at_100_ms_misses_no_deadline() -> anyhow::Result<()> {
    let s = realtime_run("0.1", 30)?;
    print_figures("0.1", &s);
    ensure!(s.cycle >= 290, "only {} cycles in 30 s", s.cycle);
    // Zero misses is the release build's figure (the MPC is ~5x slower unoptimised and
    // its p99 approaches the 100 ms period there): asserted in release
    // (`cargo test --release -p basepush-tests --test daemon`), printed in debug.
    if cfg!(debug_assertions) {
        eprintln!(
            "debug build: {} deadline misses at 100 ms (asserted only in release builds)",
            s.deadline_misses
        );
    } else {
        ensure!(
            s.deadline_misses == 0,
            "{} deadline misses at 100 ms",
            s.deadline_misses
        );
    }
    Ok(())
}

#[test]
fn realtime_30_s_at_10_ms_prints_its_figures() -> anyhow::Result<()> {
    let s = realtime_run("0.01", 30)?;
    print_figures("0.01", &s);
    ensure!(s.cycle >= 2900, "only {} cycles in 30 s", s.cycle);
    Ok(())
}
