//! Fault matrix rows about the daemon's surroundings (issue 17.1, `docs/faults.md`):
//! the recording's disk full, a flood on the object service, CPU hogs on both cores,
//! and another process holding a daemon service with an incompatible payload or
//! configuration. Real time at 0.1 s over real shared memory. Run one at a time:
//! `cargo test -p basepush-tests --test faults_env -- --test-threads=1 --nocapture`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{ControllerStatus, ServiceNames, WheelCommand};
use basepush_tests::faults::{
    Observer, daemon_binary, drives, ensure_no_stale_drive, soak, spawn_daemon, spawn_publisher,
};
use basepush_tests::{Process, scratch_dir, unique_prefix};
use nix::sys::signal::Signal;

const STALE_NS: u64 = 4 * 100_000_000;

fn stop(mut p: Process) -> anyhow::Result<String> {
    p.signal(Signal::SIGTERM)?;
    let st = p.wait(Duration::from_secs(10))?;
    let err = p.stderr_text();
    ensure!(st.success(), "exited {st}:\n{err}");
    Ok(err)
}

/// The newest status seen.
fn last_status(obs: &Observer) -> Option<ControllerStatus> {
    obs.seen.status.last().map(|(_, s)| *s)
}

#[test]
fn recording_disk_full_logs_one_error_and_the_loop_runs_on() -> anyhow::Result<()> {
    if !nix::unistd::Uid::effective().is_root() {
        eprintln!("\n!!!!!!!! SKIPPED: needs root to mount a small tmpfs (unshare -m) !!!!!!!!\n");
        return Ok(());
    }
    let prefix = unique_prefix("full");
    let dir = scratch_dir("faults-disk-full")?;
    let disk = dir.join("disk");
    std::fs::create_dir_all(&disk)?;
    let mut obs = Observer::open(&prefix)?;
    let daemon_bin = daemon_binary()?;
    let record = disk.join("run.mcap");
    // A private mount namespace: the 64 KiB tmpfs exists for the daemon only and goes
    // with it; /dev/shm and /tmp stay the host's.
    let script = "mount -t tmpfs -o size=64k basepush-full \"$1\" && shift && exec \"$@\"";
    let (d, b, r) = (
        disk.to_string_lossy().into_owned(),
        daemon_bin.to_string_lossy().into_owned(),
        record.to_string_lossy().into_owned(),
    );
    let args: &[&str] = &[
        "--mount",
        "--propagation",
        "private",
        "--",
        "sh",
        "-c",
        script,
        "sh",
        &d,
        &b,
        "--prefix",
        &prefix,
        "--period",
        "0.1",
        "--realtime",
        "--record",
        &r,
    ];
    let daemon = Process::spawn(std::path::Path::new("unshare"), args, &dir.join("d.err"))?;
    let publisher = spawn_publisher(&prefix, 3600.0, 5, &[], &dir.join("p.err"))?;
    obs.until_command(Instant::now(), Duration::from_secs(10), drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    // Until the error, then 3 s more.
    let start = Instant::now();
    let failed_at = loop {
        obs.watch(Duration::from_millis(50))?;
        if daemon.stderr_text().contains("cannot write the recording") {
            break last_status(&obs).map_or(0, |s| s.cycle);
        }
        ensure!(
            start.elapsed() < Duration::from_secs(60),
            "the 64 KiB disk never filled:\n{}",
            daemon.stderr_text()
        );
    };
    obs.watch(Duration::from_secs(3))?;
    let after = last_status(&obs).context("no status")?;
    let err = stop(daemon)?;
    drop(publisher);
    let errors = err
        .lines()
        .filter(|l| l.contains("cannot write the recording"))
        .count();
    println!(
        "disk full at cycle {failed_at}: {errors} error line(s); {} cycles in the 3 s after, \
         deadline misses {}",
        after.cycle - failed_at,
        after.deadline_misses
    );
    ensure!(errors == 1, "{errors} error lines, wanted one:\n{err}");
    ensure!(
        after.cycle >= failed_at + 20,
        "the loop slowed or stopped after the disk filled"
    );
    ensure!(
        err.contains("No space left") || err.contains("os error 28"),
        "{err}"
    );
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}

#[test]
fn a_flood_on_the_object_service_leaves_the_control_period_alone() -> anyhow::Result<()> {
    let prefix = unique_prefix("flood");
    let dir = scratch_dir("faults-flood")?;
    let mut obs = Observer::open(&prefix)?;
    let daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let seconds = if soak() { 60.0 } else { 5.0 };
    let flood = spawn_publisher(
        &prefix,
        seconds + 1.0,
        5,
        &["--flood-object"],
        &dir.join("p.err"),
    )?;
    obs.until_command(Instant::now(), Duration::from_secs(10), drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let before = last_status(&obs).context("no status")?;
    let (objects_before, t0) = (obs.seen.object_stamps.len(), Instant::now());
    obs.watch(Duration::from_secs_f64(seconds))?;
    let after = last_status(&obs).context("no status")?;
    let elapsed = t0.elapsed();
    stop(daemon)?;
    drop(flood);
    let cycles = after.cycle - before.cycle;
    let expected = (elapsed.as_secs_f64() / 0.1) as u64;
    let samples = obs.seen.object_stamps.len() - objects_before;
    println!(
        "object flood: ≥ {samples} samples in {:.1} s ({:.0}/s seen by the observer); \
         {cycles} cycles of {expected} periods; deadline misses +{}; lateness p99 {:.0} µs, \
         compute p99 {:.0} µs",
        elapsed.as_secs_f64(),
        samples as f64 / elapsed.as_secs_f64(),
        after.deadline_misses - before.deadline_misses,
        after.lateness.p99_ns as f64 / 1e3,
        after.compute.p99_ns as f64 / 1e3,
    );
    // Every period is either a cycle or a counted miss; the loop never stalls.
    ensure!(
        cycles + (after.deadline_misses - before.deadline_misses) + 2 >= expected,
        "{cycles} cycles and {} misses in {expected} periods",
        after.deadline_misses - before.deadline_misses
    );
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}

#[test]
fn cpu_hogs_on_both_cores_are_counted_and_never_drive_on_a_stale_plan() -> anyhow::Result<()> {
    let prefix = unique_prefix("hog");
    let dir = scratch_dir("faults-hog")?;
    let mut obs = Observer::open(&prefix)?;
    let daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let perception = spawn_publisher(&prefix, 3600.0, 5, &[], &dir.join("p.err"))?;
    obs.until_command(Instant::now(), Duration::from_secs(10), drives)?
        .with_context(|| format!("the daemon never drove:\n{}", daemon.stderr_text()))?;
    let before = last_status(&obs).context("no status")?;
    let cores = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .max(2);
    let run = Arc::new(AtomicBool::new(true));
    let hogs: Vec<_> = (0..cores)
        .map(|_| {
            let run = Arc::clone(&run);
            std::thread::spawn(move || {
                let mut x = 0u64;
                while run.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let seconds = if soak() { 60 } else { 5 };
    obs.watch(Duration::from_secs(seconds))?;
    run.store(false, Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    obs.watch(Duration::from_millis(500))?;
    let after = last_status(&obs).context("no status")?;
    stop(daemon)?;
    drop(perception);
    println!(
        "{cores} CPU hogs for {seconds} s: {} cycles, deadline misses +{}, lateness p99/max \
         {:.0}/{:.0} µs",
        after.cycle - before.cycle,
        after.deadline_misses - before.deadline_misses,
        after.lateness.p99_ns as f64 / 1e3,
        after.lateness.max_ns as f64 / 1e3,
    );
    ensure!(after.cycle > before.cycle, "the loop stopped under load");
    ensure_no_stale_drive(&obs.seen, STALE_NS)
}

/// Starts the daemon while `hold` keeps one of its services open with settings of its
/// own; the daemon must exit 2 naming the service, having commanded nothing.
fn incompatible(
    tag: &str,
    hold: impl FnOnce(&ipc::IpcNode, &ServiceNames) -> anyhow::Result<Box<dyn std::any::Any>>,
) -> anyhow::Result<()> {
    let prefix = unique_prefix(tag);
    let dir = scratch_dir(&format!("faults-{tag}"))?;
    let n = ServiceNames::new(&prefix);
    let node = ipc::create_node(&format!("fault-holder-{prefix}"), false)?;
    let _held = hold(&node, &n)?;
    let mut obs = Observer::open_outputs(&prefix)?;
    let mut daemon = spawn_daemon(&prefix, &[], &dir.join("d.err"))?;
    let st = daemon.wait(Duration::from_secs(20))?;
    obs.drain()?;
    let err = daemon.stderr_text();
    println!(
        "{tag}: basepushd exited {st}; {}",
        err.lines().last().unwrap_or("")
    );
    ensure!(st.code() == Some(2), "exit {st}, wanted 2:\n{err}");
    ensure!(
        err.contains(&n.robot_state()),
        "the error does not name `{}`:\n{err}",
        n.robot_state()
    );
    ensure!(
        !obs.seen.commands.iter().any(|(_, c)| drives(c)),
        "it drove"
    );
    Ok(())
}

#[test]
fn a_service_held_with_another_payload_type_is_a_clear_exit_2() -> anyhow::Result<()> {
    incompatible("payload", |node, n| {
        // The robot-state service, created first with the command payload.
        let s = ipc::open_service::<WheelCommand>(node, &n.robot_state(), Qos::Samples)?;
        Ok(Box::new(s) as Box<dyn std::any::Any>)
    })
}

#[test]
fn a_service_held_with_an_incompatible_configuration_is_a_clear_exit_2() -> anyhow::Result<()> {
    incompatible("qos", |node, n| {
        // The right payload and basepush's protocol attribute, but room for eight
        // publishers: iceoryx2 alone would open it silently with those limits.
        let name = iceoryx2::prelude::ServiceName::new(&n.robot_state())
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let (key, value) = ipc::protocol_attribute()?;
        let attributes = iceoryx2::prelude::AttributeSpecifier::new()
            .define(&key, &value)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let s = node
            .service_builder(&name)
            .publish_subscribe::<basepush_ipc_types::RobotState>()
            .max_publishers(8)
            .max_subscribers(ipc::MAX_SUBSCRIBERS)
            .max_nodes(ipc::MAX_NODES)
            .subscriber_max_buffer_size(Qos::Samples.buffer_size())
            .history_size(Qos::Samples.history_size())
            .enable_safe_overflow(true)
            .create_with_attributes(&attributes)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok(Box::new(s) as Box<dyn std::any::Any>)
    })
}
