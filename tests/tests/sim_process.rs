//! `basepush-sim` as a process over real iceoryx2 (issue 3's checks). Run one at a
//! time: `cargo test -p basepush-tests -- --test-threads=1`.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail, ensure};
use basepush_dynamics::scenario::{
    CommandSchedule, Scenario, write_trajectory_header, write_trajectory_row,
};
use basepush_dynamics::world::World;
use basepush_ipc_types::{CommandMode, LockstepTick, WheelCommand};
use basepush_tests::{
    Controller, Process, SCENARIO, binary, nodes_named, scratch_dir, spawn_sim, unique_prefix,
    workspace_root,
};
use nix::sys::signal::Signal;

const COMMANDS: &str = "config/scenarios/tiago-box-commands.csv";
const TICK_TIMEOUT: Duration = Duration::from_secs(60);

fn path_str(p: &Path) -> anyhow::Result<&str> {
    p.to_str().context("non-UTF-8 path")
}

/// Starts a lockstep simulator with `extra` flags, its stderr in `dir/<name>.err`.
fn start_sim(prefix: &str, dir: &Path, name: &str, extra: &[&str]) -> anyhow::Result<Process> {
    spawn_sim("lockstep", prefix, extra, &dir.join(format!("{name}.err")))
}

/// Answers every tick with `policy`'s commands until the last tick; returns the ticks seen.
fn drive(
    ctl: &Controller,
    sim: &mut Process,
    mut policy: impl FnMut(&LockstepTick, &Controller) -> anyhow::Result<Vec<WheelCommand>>,
) -> anyhow::Result<u64> {
    let mut n = 0;
    loop {
        let tick = ctl
            .next_tick(TICK_TIMEOUT)
            .with_context(|| sim.stderr_text())?;
        ensure!(tick.seq == n, "tick {} after {} ticks", tick.seq, n);
        n += 1;
        if tick.last == 1 {
            return Ok(n);
        }
        for cmd in policy(&tick, ctl)? {
            ctl.send(cmd)?;
        }
    }
}

fn drive_cmd(seq: u64, stamp_ns: u64, v: f64, omega: f64) -> WheelCommand {
    let (left, right) = basepush_dynamics::RobotParams::pmb2().wheels_from_body(v, omega);
    WheelCommand {
        stamp_ns,
        seq,
        left,
        right,
        mode: CommandMode::Drive.code(),
        reserved: 0,
    }
}

/// The rollout of `scenario` under `commands` for `duration` s, as `basepush rollout`
/// writes it (set-points through `World::set_body_command`, one row per step).
fn in_process_rollout(
    scenario: &Scenario,
    commands: &CommandSchedule,
    duration: f64,
) -> anyhow::Result<Vec<u8>> {
    let mut w = World::new(
        scenario.world_config(),
        scenario.robot_pose,
        scenario.box_pose,
    )?;
    let mut out = Vec::new();
    write_trajectory_header(&mut out)?;
    write_trajectory_row(&mut out, &w.state())?;
    let steps = CommandSchedule::start_step(duration, scenario.dt);
    for k in 0..steps {
        let (v, omega) = commands.command_at(k, scenario.dt);
        w.set_body_command(v, omega);
        w.step();
        write_trajectory_row(&mut out, &w.state())?;
    }
    Ok(out)
}

fn summary_field(stderr: &str, key: &str) -> anyhow::Result<u64> {
    let line = stderr
        .lines()
        .find(|l| l.contains("basepush-sim: summary"))
        .context("no summary line")?;
    let pat = format!(" {key}=");
    let start = line
        .find(&pat)
        .with_context(|| format!("no {key} in {line}"))?
        + pat.len();
    let digits: String = line[start..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().with_context(|| format!("{key} in {line}"))
}

#[test]
fn lockstep_reproduces_the_rollout_bit_for_bit() -> anyhow::Result<()> {
    let root = workspace_root();
    let dir = scratch_dir("rollout")?;
    let prefix = unique_prefix("rollout");
    let truth = dir.join("sim.csv");
    let ctl = Controller::open(&prefix)?;
    let mut sim = start_sim(
        &prefix,
        &dir,
        "sim",
        &[
            "--no-noise",
            "--duration",
            "20",
            "--truth-out",
            path_str(&truth)?,
        ],
    )?;
    let scenario = Scenario::load(root.join(SCENARIO))?;
    let commands = CommandSchedule::load(root.join(COMMANDS))?;
    let steps_per_tick = 100;
    let ticks = drive(&ctl, &mut sim, |tick, _| {
        // The set-points change on tick boundaries, so one command per tick carries them.
        let (v, omega) = commands.command_at(tick.seq * steps_per_tick, scenario.dt);
        Ok(vec![drive_cmd(tick.seq, tick.stamp_ns, v, omega)])
    })?;
    ensure!(ticks == 201, "{ticks} ticks");
    let status = sim.wait(Duration::from_secs(30))?;
    ensure!(status.success(), "{status}: {}", sim.stderr_text());
    let got = std::fs::read(&truth)?;
    let want = in_process_rollout(&scenario, &commands, 20.0)?;
    ensure!(got.len() > 1_000_000, "truth file too short");
    ensure!(
        got == want,
        "the simulator's truth differs from the in-process rollout"
    );

    // And against the `basepush rollout` command itself.
    let basepush = binary("basepush-tools", "basepush")?;
    let out = dir.join("rollout.csv");
    let status = std::process::Command::new(basepush)
        .current_dir(&root)
        .args([
            "rollout",
            "--scenario",
            SCENARIO,
            "--commands",
            COMMANDS,
            "--duration",
            "20",
            "--out",
        ])
        .arg(&out)
        .status()?;
    ensure!(status.success(), "basepush rollout: {status}");
    ensure!(
        std::fs::read(&out)? == got,
        "basepush rollout's output differs from the simulator's truth"
    );
    Ok(())
}

/// A closed loop on the noisy motion capture: steer back to y = 0 at a gentle speed.
/// Returns the commands sent and the bits of every sample received.
fn closed_loop_run(prefix: &str, dir: &Path, name: &str) -> anyhow::Result<(Vec<u8>, Vec<u64>)> {
    let truth = dir.join(format!("{name}.csv"));
    let ctl = Controller::open(prefix)?;
    let mut sim = start_sim(
        prefix,
        dir,
        name,
        &[
            "--seed",
            "42",
            "--duration",
            "8",
            "--truth-out",
            path_str(&truth)?,
        ],
    )?;
    let mut trace = Vec::new();
    let (mut y, mut theta) = (0.0, 0.0);
    drive(&ctl, &mut sim, |tick, ctl| {
        for s in Controller::drain(&ctl.mocap)? {
            trace.extend([
                s.seq,
                s.stamp_ns,
                s.pose.x.to_bits(),
                s.pose.y.to_bits(),
                s.v.to_bits(),
            ]);
            (y, theta) = (s.pose.y, s.pose.theta);
        }
        for s in Controller::drain(&ctl.object)? {
            trace.extend([s.seq, s.pose.x.to_bits(), s.twist.vx.to_bits()]);
        }
        let v = (0.04 * (tick.seq + 1) as f64).min(0.25);
        let omega = (-1.5 * y - 1.0 * theta).clamp(-0.5, 0.5);
        trace.extend([v.to_bits(), omega.to_bits()]);
        Ok(vec![drive_cmd(tick.seq, tick.stamp_ns, v, omega)])
    })?;
    let status = sim.wait(Duration::from_secs(30))?;
    ensure!(status.success(), "{status}: {}", sim.stderr_text());
    Ok((std::fs::read(&truth)?, trace))
}

#[test]
fn lockstep_is_bit_identical_with_a_cpu_hog() -> anyhow::Result<()> {
    let dir = scratch_dir("determinism")?;
    let (a, trace_a) = closed_loop_run(&unique_prefix("det"), &dir, "quiet")?;
    let stop = Arc::new(AtomicBool::new(false));
    let hogs: Vec<_> = (0..2)
        .map(|_| {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    std::hint::black_box(x);
                }
            })
        })
        .collect();
    let loaded = closed_loop_run(&unique_prefix("det"), &dir, "loaded");
    stop.store(true, Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    let (b, trace_b) = loaded?;
    ensure!(a.len() > 100_000, "truth file too short");
    ensure!(trace_a.len() > 1_000, "too few samples seen");
    ensure!(
        trace_a == trace_b,
        "the samples or commands differ between the runs"
    );
    ensure!(a == b, "the truth files differ");
    Ok(())
}

#[test]
fn realtime_reports_its_pacing_lateness() -> anyhow::Result<()> {
    let dir = scratch_dir("realtime")?;
    let prefix = unique_prefix("rt");
    let ctl = Controller::open(&prefix)?;
    let mut sim = spawn_sim(
        "realtime",
        &prefix,
        &["--speed", "1", "--duration", "10"],
        &dir.join("rt.err"),
    )?;
    // A controller at 10 Hz for the first 2 s, then silence: the base holds, then brakes.
    let start = std::time::Instant::now();
    let mut seq = 0;
    while start.elapsed() < Duration::from_secs(2) {
        ctl.drive(seq, 0, 0.1, 0.0)?;
        seq += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = sim.wait(Duration::from_secs(40))?;
    let err = sim.stderr_text();
    ensure!(status.success(), "{status}: {err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("basepush-sim: pacing lateness "))
        .with_context(|| format!("no final lateness line in:\n{err}"))?;
    println!("{line}");
    let mut fields = 0;
    for key in ["p50=", "p99=", "max="] {
        let at = line
            .find(key)
            .with_context(|| format!("no {key} in {line}"))?
            + key.len();
        let rest = &line[at..];
        let end = rest
            .find("us")
            .with_context(|| format!("{key} without unit in {line}"))?;
        let value: f64 = rest[..end]
            .parse()
            .with_context(|| format!("{key} in {line}"))?;
        ensure!(value.is_finite() && value >= 0.0);
        fields += 1;
    }
    ensure!(fields == 3);
    ensure!(summary_field(&err, "commands_accepted")? >= 10, "{err}");
    ensure!(summary_field(&err, "command_timeouts")? == 1, "{err}");
    ensure!(summary_field(&err, "ticks")? == 10_000, "{err}");
    Ok(())
}

#[test]
fn bad_commands_are_rejected_and_the_base_holds_then_brakes() -> anyhow::Result<()> {
    let dir = scratch_dir("bad")?;
    let prefix = unique_prefix("bad");
    let truth = dir.join("bad.csv");
    let ctl = Controller::open(&prefix)?;
    let mut sim = start_sim(
        &prefix,
        &dir,
        "bad",
        &[
            "--no-noise",
            "--duration",
            "3",
            "--truth-out",
            path_str(&truth)?,
        ],
    )?;
    drive(&ctl, &mut sim, |tick, _| {
        let k = tick.seq;
        let good = |v| drive_cmd(k, tick.stamp_ns, v, 0.0);
        Ok(match k {
            0..=9 => vec![good((0.04 * (k + 1) as f64).min(0.3))],
            10 => {
                let mut c = good(0.3);
                c.left = f64::NAN;
                vec![c]
            }
            11 => {
                let mut c = good(0.3);
                c.right = 1e6;
                vec![c]
            }
            12 => {
                let backwards = drive_cmd(4, tick.stamp_ns, 0.3, 0.0);
                let mut mode = good(0.3);
                mode.mode = 42;
                vec![backwards, mode]
            }
            13..=19 => {
                let mut c = good(0.3);
                c.right = f64::INFINITY;
                vec![c]
            }
            _ => vec![good(0.1)],
        })
    })?;
    let status = sim.wait(Duration::from_secs(30))?;
    let err = sim.stderr_text();
    ensure!(status.success(), "{status}: {err}");
    for (key, want) in [
        ("commands_rejected", 11),
        ("rejected_non_finite", 8),
        ("rejected_out_of_range", 1),
        ("rejected_seq", 1),
        ("rejected_unknown_mode", 1),
        ("commands_accepted", 20),
        ("command_timeouts", 1),
        ("ticks", 30),
    ] {
        let got = summary_field(&err, key)?;
        ensure!(got == want, "{key} = {got}, expected {want}:\n{err}");
    }
    ensure!(
        err.contains("rejected command seq=10") && err.contains("is not finite"),
        "{err}"
    );

    // The truth: (t, v) per step.
    let text = std::fs::read_to_string(&truth)?;
    let rows: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Ok((f[0].parse()?, f[4].parse()?))
        })
        .collect::<anyhow::Result<_>>()?;
    ensure!(rows.len() == 3_001);
    let a_max = 0.5;
    // Held: the last good command (0.3 m/s, accepted at t = 0.9 s) stays in force
    // until 0.25 s later.
    for &(t, v) in rows.iter().filter(|(t, _)| (1.0..=1.15).contains(t)) {
        ensure!((v - 0.3).abs() < 0.01, "not held at t = {t}: v = {v}");
    }
    // Then braked: never faster than a_max, down to rest, before good commands return.
    // (From 1.152 s: until the first braking step the wheel lag still creeps up to 0.3.)
    for w in rows.windows(2).filter(|w| (1.152..2.0).contains(&w[0].0)) {
        let (dv, dt) = (w[1].1 - w[0].1, w[1].0 - w[0].0);
        ensure!(dv <= 1e-12, "speeding up while braking at t = {}", w[0].0);
        ensure!(
            -dv <= a_max * dt * (1.0 + 1e-9),
            "braking harder than a_max at t = {}",
            w[0].0
        );
    }
    let at = |t: f64| {
        rows.iter()
            .find(|r| r.0 >= t)
            .map(|r| r.1)
            .unwrap_or(f64::NAN)
    };
    ensure!(
        at(1.99).abs() < 0.005,
        "not at rest before t = 2 s: v = {}",
        at(1.99)
    );
    // The simulator ran on: the good commands from tick 20 drive the base again.
    ensure!((at(3.0) - 0.1).abs() < 0.01, "v at 3 s = {}", at(3.0));
    Ok(())
}

#[test]
fn sigterm_cleans_up_and_a_restart_after_sigkill_works() -> anyhow::Result<()> {
    let dir = scratch_dir("signals")?;
    let prefix = unique_prefix("sig");
    let node = format!("basepush-sim-{prefix}");
    let ctl = Controller::open(&prefix)?;

    // SIGTERM: exit 0, the node's resources gone.
    let mut sim = start_sim(&prefix, &dir, "term", &[])?;
    ctl.next_tick(TICK_TIMEOUT)
        .with_context(|| sim.stderr_text())?;
    ensure!(nodes_named(&node)? == (1, 0));
    sim.signal(Signal::SIGTERM)?;
    let status = sim.wait(Duration::from_secs(10))?;
    ensure!(status.success(), "SIGTERM: {status}: {}", sim.stderr_text());
    ensure!(
        sim.stderr_text().contains("end=signal"),
        "{}",
        sim.stderr_text()
    );
    ensure!(
        nodes_named(&node)? == (0, 0),
        "node left behind after SIGTERM"
    );

    // SIGKILL leaves a dead node behind …
    let mut sim = start_sim(&prefix, &dir, "kill", &[])?;
    ctl.next_tick(TICK_TIMEOUT)
        .with_context(|| sim.stderr_text())?;
    sim.signal(Signal::SIGKILL)?;
    let status = sim.wait(Duration::from_secs(10))?;
    ensure!(!status.success());
    let (alive, dead) = nodes_named(&node)?;
    ensure!(
        alive == 0 && dead == 1,
        "after SIGKILL: {alive} alive, {dead} dead"
    );
    Controller::drain(&ctl.ticks)?;

    // … which the next start removes by itself; it then runs normally.
    let mut sim = start_sim(&prefix, &dir, "restart", &[])?;
    let t0 = ctl
        .next_tick(TICK_TIMEOUT)
        .with_context(|| sim.stderr_text())?;
    ensure!(t0.seq == 0);
    ctl.drive(0, t0.stamp_ns, 0.05, 0.0)?;
    let t1 = ctl
        .next_tick(TICK_TIMEOUT)
        .with_context(|| sim.stderr_text())?;
    ensure!(t1.seq == 1, "tick {} after restart", t1.seq);
    ensure!(
        nodes_named(&node)? == (1, 0),
        "the dead node was not cleaned up"
    );
    ensure!(
        sim.stderr_text().contains("dead iceoryx2 node"),
        "{}",
        sim.stderr_text()
    );
    sim.signal(Signal::SIGINT)?;
    let status = sim.wait(Duration::from_secs(10))?;
    ensure!(status.success(), "SIGINT: {status}: {}", sim.stderr_text());
    ensure!(nodes_named(&node)? == (0, 0));
    if !sim.stderr_text().contains("commands_accepted=1") {
        bail!(
            "the restarted simulator did not take the command: {}",
            sim.stderr_text()
        );
    }
    Ok(())
}

/// Whether a publisher on `prefix`'s robot and object state services can be created
/// now (each admits one: false while the simulator holds it).
fn state_publishers_free(prefix: &str) -> anyhow::Result<(bool, bool)> {
    use basepush_ipc_types::ipc::{self, Qos};
    use basepush_ipc_types::{ObjectState, RobotState, ServiceNames};
    let n = ServiceNames::new(prefix);
    let node = ipc::create_node(&format!("test-free-{prefix}"), false)?;
    let rob = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
    let obj = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
    let free = (
        ipc::publisher(&rob, "robot").is_ok(),
        ipc::publisher(&obj, "object").is_ok(),
    );
    Ok(free)
}

#[test]
fn no_object_state_and_no_robot_state_leave_those_services_free() -> anyhow::Result<()> {
    let dir = scratch_dir("no-state")?;
    let ctl_prefix = unique_prefix("nostate");
    for (flags, expected) in [
        (&[][..], (false, false)),
        (&["--no-object-state"][..], (false, true)),
        (&["--no-object-state", "--no-robot-state"][..], (true, true)),
    ] {
        let prefix = format!("{ctl_prefix}_{}", flags.len());
        let ctl = Controller::open(&prefix)?;
        let mut sim = start_sim(&prefix, &dir, "sim", flags)?;
        // The first tick: every port of the simulator exists.
        ctl.next_tick(TICK_TIMEOUT)
            .with_context(|| sim.stderr_text())?;
        let free = state_publishers_free(&prefix)?;
        // The truth is still published.
        let truth = Controller::drain(&ctl.truth)?;
        sim.signal(Signal::SIGTERM)?;
        sim.wait(Duration::from_secs(10))?;
        ensure!(
            free == expected,
            "{flags:?}: (robot, object) publishers free {free:?}, expected {expected:?}"
        );
        ensure!(!truth.is_empty(), "{flags:?}: no truth");
    }
    // A bad --perception-wait is a configuration error (exit 2) before anything moves.
    let mut sim = start_sim(&ctl_prefix, &dir, "bad", &["--perception-wait", "4000"])?;
    let status = sim.wait(Duration::from_secs(10))?;
    ensure!(
        status.code() == Some(2) && sim.stderr_text().contains("--perception-wait"),
        "{status}: {}",
        sim.stderr_text()
    );
    Ok(())
}
