//! The Python perception package (`python/`, issue 16) against the real processes.
//! Run one at a time: `cargo test -p basepush-tests --test perception_python --
//! --test-threads=1 --nocapture`. `scripts/install-python-sdk.sh` makes the venv
//! (iceoryx2 0.10.0 from the Python package index and `pip install ./python`).
//!
//! * the Python payloads, codes and service settings equal the Rust ones (sizes,
//!   offsets, type names, codes, QoS, protocol attribute), compared against a
//!   description generated from the Rust definitions; a changed description fails;
//! * services created by Python are opened by the Rust processes and the other way
//!   round; a second publisher on a state service and a service of other settings are
//!   refused;
//! * closed loop in real time: `basepush-sim --no-object-state` + `basepushd` + the
//!   Python example perception (truth + noise, 30 Hz) → the box reaches the goal;
//!   the same in lockstep;
//! * NaN, infinite, out-of-range, stale and future-stamped samples from Python are
//!   rejected by the daemon, counted in ControllerStatus, and never used;
//! * the perception process killed mid-run → the daemon stops the base within four
//!   periods and reports a stale object state; it drives again once the process is
//!   back;
//! * publish → receipt latency from Python into a Rust process, p50/p99 (printed).

mod perception_common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{ObjectState, PushGoal, SafeStopReason, ServiceNames, layout};
use basepush_tests::faults::{ensure_no_stale_drive, monotonic_ns};
use basepush_tests::{Process, scratch_dir, unique_prefix, workspace_root};
use iceoryx2::prelude::*;
use nix::sys::signal::Signal;
use perception_common::{
    GOAL, GOAL_TOL_DEG, GOAL_TOL_M, Mode, Run, STOP_WITHIN_NS, build_binaries, describe,
    ensure_goal_reached, ensure_rejected, goal_command, kill_figures,
    nothing_bad_reached_the_controller, time_to_done, wait_for_line,
};

/// The venv's python, made (once, idempotently) by `scripts/install-python-sdk.sh`.
fn python() -> anyhow::Result<PathBuf> {
    let out = Command::new("bash")
        .arg(workspace_root().join("scripts/install-python-sdk.sh"))
        .current_dir(workspace_root())
        .output()
        .context("running scripts/install-python-sdk.sh")?;
    ensure!(
        out.status.success(),
        "scripts/install-python-sdk.sh failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let path = String::from_utf8(out.stdout).context("the script's output is not UTF-8")?;
    Ok(workspace_root().join(path.trim()))
}

/// The example perception process in `mode` (`lockstep` or `realtime`), with `extra`
/// flags, once it has subscribed to the truth.
fn spawn_perception(
    prefix: &str,
    mode: &str,
    extra: &[&str],
    stderr: &Path,
) -> anyhow::Result<Process> {
    build_binaries()?;
    let mut args = vec![
        "python/examples/sim_perception.py",
        "--prefix",
        prefix,
        "--mode",
        mode,
        "--idle-exit",
        "3",
    ];
    args.extend_from_slice(extra);
    let mut p = Process::spawn(&python()?, &args, stderr)?;
    wait_for_line(&mut p, "ready", Duration::from_secs(30))?;
    Ok(p)
}

/// Runs `python/tests/test_layout.py` on `json`; (passed, output).
fn check_layout(dir: &Path, name: &str, json: &str) -> anyhow::Result<(bool, String)> {
    let file = dir.join(name);
    std::fs::write(&file, json)?;
    let out = Command::new(python()?)
        .arg("python/tests/test_layout.py")
        .arg(&file)
        .current_dir(workspace_root())
        .output()?;
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    Ok((out.status.success(), text))
}

#[test]
fn python_payloads_and_services_match_the_rust_definitions() -> anyhow::Result<()> {
    let dir = scratch_dir("py-layout")?;
    let json = layout::layouts_json();
    let (ok, text) = check_layout(&dir, "layout.json", &json)?;
    println!("{text}");
    ensure!(
        ok,
        "the Python package differs from the Rust definitions:\n{text}"
    );
    // The check can fail: a Rust payload that grew, a field moved, a code or a
    // setting that changed each make it report a mismatch.
    for (what, from, to) in [
        (
            "a payload size",
            "\"size\": 80, \"align\": 8",
            "\"size\": 88, \"align\": 8",
        ),
        (
            "a field offset",
            "\"name\": \"pose.theta\", \"offset\": 32",
            "\"name\": \"pose.theta\", \"offset\": 40",
        ),
        ("a code", "\"Push\": 3", "\"Push\": 9"),
        (
            "the history",
            "\"history\": 1, \"max_publishers\": 4",
            "\"history\": 2, \"max_publishers\": 4",
        ),
        ("the protocol", "\"version\": \"1\"", "\"version\": \"2\""),
    ] {
        ensure!(json.contains(from), "the description has no {from:?}");
        let (ok, text) = check_layout(&dir, "changed.json", &json.replacen(from, to, 1))?;
        ensure!(
            !ok,
            "{what} changed on the Rust side and the check passed:\n{text}"
        );
    }
    Ok(())
}

/// A service of `T` named `name` created the way a foreign process would: iceoryx2's
/// defaults and no protocol attribute.
fn foreign_service<T: core::fmt::Debug + ZeroCopySend + 'static>(
    node: &ipc::IpcNode,
    name: &str,
) -> anyhow::Result<ipc::IpcPubSub<T>> {
    let name = ServiceName::new(name).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .create()
        .map_err(|e| anyhow::anyhow!("creating a foreign service: {e:?}"))
}

#[test]
fn python_opens_and_creates_services_as_the_rust_processes_do() -> anyhow::Result<()> {
    let prefix = unique_prefix("pysvc");
    let foreign = unique_prefix("pyforeign");
    let dir = scratch_dir("py-services")?;
    let node = ipc::create_node(&format!("test-services-{prefix}"), false)?;
    // A service of other settings and no attribute, which Python must refuse.
    let _foreign =
        foreign_service::<ObjectState>(&node, &ServiceNames::new(&foreign).object_state())?;
    // Python creates the services, streams the box at 100 Hz and sends one goal,
    // refreshing its connections (a late subscriber then gets the goal's history).
    let script = format!(
        "import sys, time, basepush\n\
         p = basepush.Perception({prefix:?})\n\
         p.publish_object(1.0, 2.0, 0.5, stamp_ns=42)\n\
         p.send_goal(2.0, 0.5, 0.3, goal_id=7, stamp_ns=43)\n\
         p.subscribe_status()\n\
         try:\n\
         \x20   basepush.Perception({foreign:?}).publish_object(0.0, 0.0, 0.0)\n\
         \x20   print('foreign service accepted', file=sys.stderr)\n\
         except basepush.BasepushError as e:\n\
         \x20   print('foreign refused:', e, file=sys.stderr)\n\
         print('ready', file=sys.stderr, flush=True)\n\
         for i in range(300):\n\
         \x20   p.publish_object(1.0, 2.0, 0.5, stamp_ns=44 + i)\n\
         \x20   p.refresh()\n\
         \x20   time.sleep(0.01)\n"
    );
    let mut py = Process::spawn(&python()?, &["-c", &script], &dir.join("python.err"))?;
    wait_for_line(&mut py, "ready", Duration::from_secs(30))?;
    let log = py.stderr_text();
    ensure!(
        log.contains("foreign refused:"),
        "Python used a foreign service:\n{log}"
    );
    // Rust opens what Python created, with basepush's settings and attribute.
    let names = ServiceNames::new(&prefix);
    let obj = ipc::open_service::<ObjectState>(&node, &names.object_state(), Qos::Samples)?;
    let goal = ipc::open_service::<PushGoal>(&node, &names.push_goal(), Qos::Goals)?;
    let _status = ipc::open_service::<basepush_ipc_types::ControllerStatus>(
        &node,
        &names.controller_status(),
        Qos::Samples,
    )?;
    // The state service admits one publisher: Python's.
    ensure!(
        ipc::publisher(&obj, "second").is_err(),
        "a second publisher was admitted on the object state"
    );
    // The goal service admits several.
    let _operator = ipc::publisher(&goal, "operator")?;
    let obj_sub = ipc::subscriber(&obj, "object")?;
    let goal_sub = ipc::subscriber(&goal, "goal")?;
    let start = Instant::now();
    let (mut o, mut g) = (None, None);
    while start.elapsed() < Duration::from_secs(2) && (o.is_none() || g.is_none()) {
        let e = |e| anyhow::anyhow!("{e:?}");
        o = ipc::receive_latest(&obj_sub).map_err(e)?.or(o);
        g = ipc::receive_latest(&goal_sub).map_err(e)?.or(g);
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = py.wait(Duration::from_secs(10))?;
    ensure!(
        status.success(),
        "the Python side failed:\n{}",
        py.stderr_text()
    );
    let o = o.context("no box sample from Python")?;
    let g = g.context("the goal sent before the subscriber existed never arrived")?;
    println!("received from Python: {o:?}\n{g:?}");
    ensure!(o.stamp_ns >= 44 && o.pose.y == 2.0 && o.seq >= 2, "{o:?}");
    ensure!(
        g.id == 7 && g.stamp_ns == 43 && g.pose.theta == 0.3,
        "{g:?}"
    );
    Ok(())
}

#[test]
fn python_perception_at_30_hz_closes_the_loop_in_real_time() -> anyhow::Result<()> {
    let prefix = unique_prefix("pyrt");
    let dir = scratch_dir("py-rt")?;
    let mut perception = spawn_perception(
        &prefix,
        "realtime",
        &["--rate", "30"],
        &dir.join("perception.err"),
    )?;
    let mut run = Run::start(&prefix, &dir, Mode::Realtime, 120)?;
    // The goal from Python too: `push` sends it until the daemon's status names it.
    let (x, y, th) = (GOAL[0], GOAL[1], GOAL[2]);
    let script = format!(
        "import math, basepush\n\
         s = basepush.Perception({prefix:?}).push({x}, {y}, {th}, goal_id=11, \
         pos_tolerance={GOAL_TOL_M}, yaw_tolerance=math.radians({GOAL_TOL_DEG}), timeout_s=30)\n\
         print('taken', s.goal_id, s.task_state)\n"
    );
    let out = Command::new(python()?)
        .args(["-c", &script])
        .current_dir(workspace_root())
        .output()?;
    ensure!(
        out.status.success(),
        "the Python goal was not taken: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("goal: {}", String::from_utf8_lossy(&out.stdout).trim());
    let reached = run.until_done(Duration::from_secs(90))?;
    let started = run.started;
    let seen = run.stop()?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!(
        "{}",
        describe("python closed loop, real time, 30 Hz", &seen)
    );
    println!(
        "goal reached after {:?} (wall clock from the start); perception: {}",
        time_to_done(&seen, started),
        perception.stderr_text().trim()
    );
    ensure!(reached, "no status reported the task done within 90 s");
    ensure_goal_reached(&seen, &perception)?;
    nothing_bad_reached_the_controller(&seen)
}

#[test]
fn python_perception_closes_the_loop_in_lockstep() -> anyhow::Result<()> {
    let prefix = unique_prefix("pyls");
    let dir = scratch_dir("py-ls")?;
    let mut perception = spawn_perception(&prefix, "lockstep", &[], &dir.join("perception.err"))?;
    let started = Instant::now();
    let seen =
        Run::start(&prefix, &dir, Mode::Lockstep(1.0), 60)?.finish(Duration::from_secs(240))?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!("{}", describe("python closed loop, lockstep", &seen));
    println!(
        "60 s simulated in {:.1} s of wall clock; perception: {}",
        started.elapsed().as_secs_f64(),
        perception.stderr_text().trim()
    );
    ensure_goal_reached(&seen, &perception)?;
    nothing_bad_reached_the_controller(&seen)
}

#[test]
fn python_perception_of_box_and_robot_closes_the_loop_in_lockstep() -> anyhow::Result<()> {
    // The simulator leaves both states to the perception process.
    let prefix = unique_prefix("pyboth");
    let dir = scratch_dir("py-both")?;
    let mut perception = spawn_perception(
        &prefix,
        "lockstep",
        &["--robot"],
        &dir.join("perception.err"),
    )?;
    let run = Run::start_with(
        &prefix,
        &dir,
        Mode::Lockstep(1.0),
        60,
        &["--no-robot-state"],
    )?;
    let seen = run.finish(Duration::from_secs(240))?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!("{}", describe("python box and robot, lockstep", &seen));
    ensure!(
        seen.robot_stamps.len() == seen.object_stamps.len() && !seen.robot_stamps.is_empty(),
        "{} robot and {} box samples: the robot state is not the perception process's",
        seen.robot_stamps.len(),
        seen.object_stamps.len()
    );
    ensure_goal_reached(&seen, &perception)?;
    nothing_bad_reached_the_controller(&seen)
}

#[test]
fn bad_python_samples_are_rejected_counted_and_never_used() -> anyhow::Result<()> {
    let prefix = unique_prefix("pybad");
    let dir = scratch_dir("py-bad")?;
    let bad = ["nan@20", "inf@40", "range@60", "stale@80", "future@100"];
    let mut extra = Vec::new();
    for b in &bad {
        extra.extend_from_slice(&["--bad", b]);
    }
    let mut perception =
        spawn_perception(&prefix, "lockstep", &extra, &dir.join("perception.err"))?;
    let seen =
        Run::start(&prefix, &dir, Mode::Lockstep(1.0), 15)?.finish(Duration::from_secs(120))?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!("{}", describe("python bad input", &seen));
    println!("perception: {}", perception.stderr_text().trim());
    // nan, inf, range: content; stale, future: stamp.
    ensure_rejected(&seen, 3, 2)
}

#[test]
fn a_killed_python_perception_stops_the_base_and_its_return_recovers() -> anyhow::Result<()> {
    let prefix = unique_prefix("pykill");
    let dir = scratch_dir("py-kill")?;
    let mut perception = spawn_perception(&prefix, "realtime", &[], &dir.join("perception-1.err"))?;
    let mut run = Run::start(&prefix, &dir, Mode::Realtime, 120)?;
    goal_command(&prefix)?;
    // Kill it while the robot drives, 5 s into the run.
    let driving = run.observer.watch_until(Duration::from_secs(60), |s| {
        s.truths.last().is_some_and(|t| t.stamp_ns > 5_000_000_000)
            && s.commands
                .iter()
                .any(|(_, c)| basepush_tests::faults::drives(c))
    })?;
    ensure!(
        driving,
        "the run did not drive within 60 s:\n{}",
        run.daemon.stderr_text()
    );
    perception.signal(Signal::SIGKILL)?;
    perception.wait(Duration::from_secs(5))?;
    run.observer.watch(Duration::from_secs(2))?;
    let mut again = spawn_perception(&prefix, "realtime", &[], &dir.join("perception-2.err"))?;
    let back = monotonic_ns();
    let drove = run.observer.watch_until(Duration::from_secs(10), |s| {
        s.commands
            .iter()
            .any(|(_, c)| c.stamp_ns > back && basepush_tests::faults::drives(c))
    })?;
    let seen = run.stop()?;
    let _ = again.signal(Signal::SIGTERM);
    let _ = again.wait(Duration::from_secs(10));
    println!("{}", describe("python killed and restarted", &seen));
    ensure!(
        drove,
        "the daemon did not drive again after the perception process came back"
    );

    let k = kill_figures(&seen, 10 * 33_333_333)?;
    let last_ns = seen
        .object_stamps
        .windows(2)
        .find(|w| w[1] > w[0] + 10 * 33_333_333)
        .map_or(0, |w| w[0]);
    let stale = seen.status.iter().any(|(_, s)| {
        s.stamp_ns > last_ns && s.safe_stop_reason == SafeStopReason::StaleObjectState.code()
    });
    println!(
        "killed: first Stop {:.2} periods after the last box sample; status stale={stale}; \
         first drive {:.2} periods after the first box sample of the restarted process",
        k.stop_after_ns as f64 / 1e8,
        k.drive_after_ns as f64 / 1e8
    );
    ensure!(
        k.stop_after_ns <= STOP_WITHIN_NS + 50_000_000,
        "the stop came {} ns after the last sample",
        k.stop_after_ns
    );
    ensure!(stale, "no status reported a stale object state");
    ensure!(
        k.drive_after_ns <= 1_000_000_000,
        "the daemon drove again only {} ns after the box samples returned",
        k.drive_after_ns
    );
    ensure_no_stale_drive(&seen, STOP_WITHIN_NS)
}

#[test]
fn python_publish_to_rust_receipt_latency_prints_its_figures() -> anyhow::Result<()> {
    let prefix = unique_prefix("pylat");
    let dir = scratch_dir("py-lat")?;
    let node = ipc::create_node(&format!("test-latency-{prefix}"), false)?;
    let name = ServiceNames::new(prefix.clone()).object_state();
    let service = ipc::open_service::<ObjectState>(&node, &name, Qos::Samples)?;
    let sub = ipc::subscriber(&service, "object")?;
    let n: usize = 2000;
    // Stamped in Python right before the call: the figure includes building the
    // ctypes sample, the loan, the copy and the send.
    let script = format!(
        "import sys, time, basepush\n\
         p = basepush.Perception({prefix:?})\n\
         print('ready', file=sys.stderr, flush=True)\n\
         time.sleep(0.5)\n\
         for i in range({n}):\n\
         \x20   p.publish_object(1.0, 0.0, 0.0, stamp_ns=basepush.monotonic_ns())\n\
         \x20   time.sleep(0.002)\n"
    );
    let mut publisher = Process::spawn(&python()?, &["-c", &script], &dir.join("publisher.err"))?;
    let mut lat = Vec::with_capacity(n);
    let start = Instant::now();
    while lat.len() < n && start.elapsed() < Duration::from_secs(60) {
        // Busy-poll: the receipt time is the arrival, not a sleep's end.
        while let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            lat.push(monotonic_ns().saturating_sub(s.payload().stamp_ns));
        }
        std::hint::spin_loop();
    }
    let _ = publisher.wait(Duration::from_secs(10));
    ensure!(
        lat.len() == n,
        "received {} of {n} samples:\n{}",
        lat.len(),
        publisher.stderr_text()
    );
    lat.sort_unstable();
    let q = |p: f64| lat[((lat.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "python publish → rust receipt over iceoryx2 ({n} samples at 500 Hz, receiver \
         busy-polling; stamped in Python before publish_object): p50 {:.1} µs, p99 {:.1} µs, \
         max {:.1} µs; load {}",
        q(0.5),
        q(0.99),
        q(1.0),
        load.trim()
    );
    Ok(())
}
