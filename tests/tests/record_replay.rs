//! `basepushd --record` and `basepush replay --check` with the real processes
//! (issue 7's checks). Run one at a time:
//! `cargo test -p basepush-tests --test record_replay -- --test-threads=1 --nocapture`.
//!
//! * a lockstep closed-loop run (`basepush-sim` + `basepushd` + `basepush goal`) is
//!   recorded with `--record` and replays identical; a copy with one object pose x
//!   changed in cycle K is caught at cycle K; a replay with another `--config` says
//!   so before anything else;
//! * a realtime run recorded through `runtime.record` in the configuration file
//!   replays identical too: the replay runs on the recorded clock.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{ControllerStatus, Plan, Pose2, PushGoal, ServiceNames, TaskState};
use basepush_recording::{CycleRecord, CycleRecorder, Recording, RunInfo, Stamped, cycle_topic};
use basepush_tests::{Process, binary, scratch_dir, spawn_sim, unique_prefix, workspace_root};
use nix::sys::signal::Signal;

/// What `basepush replay` printed and how it exited.
struct Replay {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn replay(file: &Path, extra: &[&str]) -> anyhow::Result<Replay> {
    let out = Command::new(binary("basepush-tools", "basepush")?)
        .arg("replay")
        .arg(file)
        .arg("--check")
        .args(extra)
        .current_dir(workspace_root())
        .output()
        .context("running basepush replay")?;
    let r = Replay {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    println!(
        "basepush replay {} {extra:?} → exit {:?}\n{}{}",
        file.display(),
        r.code,
        r.stdout,
        r.stderr
    );
    Ok(r)
}

/// Sends a goal straight ahead of the box with `basepush goal` (it stamps it on the daemon's clock and
/// re-publishes until the daemon's status carries it).
fn send_goal(prefix: &str, dir: &Path) -> anyhow::Result<Process> {
    Process::spawn(
        &binary("basepush-tools", "basepush")?,
        &[
            "goal",
            "1.5",
            "0.0",
            "0.0",
            "--id",
            "11",
            "--prefix",
            prefix,
            "--timeout",
            "30",
        ],
        &dir.join("goal.err"),
    )
}

/// A goal publisher of the test's own (kept open while the test runs).
struct Goal {
    _publisher: IpcPublisher<PushGoal>,
    _service: IpcPubSub<PushGoal>,
    _node: IpcNode,
}

impl Goal {
    fn publish(prefix: &str) -> anyhow::Result<Self> {
        let names = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("test-goal-{prefix}"), false)?;
        let service = ipc::open_service::<PushGoal>(&node, &names.push_goal(), Qos::Goals)?;
        let publisher = ipc::publisher(&service, "goal")?;
        ipc::send(
            &publisher,
            PushGoal {
                stamp_ns: 1,
                seq: 1,
                id: 11,
                pose: Pose2::new(1.5, 0.3, 0.0),
                pos_tolerance: 0.05,
                yaw_tolerance: 0.1,
            },
        )
        .map_err(|e| anyhow::anyhow!("sending the goal: {e:?}"))?;
        Ok(Self {
            _publisher: publisher,
            _service: service,
            _node: node,
        })
    }
}

/// The daemon's ControllerStatus, watched by the test.
struct StatusWatch {
    sub: IpcSubscriber<ControllerStatus>,
    _service: IpcPubSub<ControllerStatus>,
    _node: IpcNode,
}

impl StatusWatch {
    fn open(prefix: &str) -> anyhow::Result<Self> {
        let names = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("test-status-{prefix}"), false)?;
        let service =
            ipc::open_service::<ControllerStatus>(&node, &names.controller_status(), Qos::Samples)?;
        Ok(Self {
            sub: ipc::subscriber(&service, "status")?,
            _service: service,
            _node: node,
        })
    }
}

/// Waits until the status has shown Push for `hold`, at most `timeout`; whether it did.
fn wait_for_push(w: &StatusWatch, hold: Duration, timeout: Duration) -> anyhow::Result<bool> {
    let start = Instant::now();
    let mut since: Option<Instant> = None;
    while start.elapsed() < timeout {
        while let Some(s) = w.sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            if s.payload().task_state == TaskState::Push.code() {
                since.get_or_insert_with(Instant::now);
            }
        }
        if since.is_some_and(|t| t.elapsed() >= hold) {
            return Ok(true);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(false)
}

/// Stops the daemon with SIGTERM and checks that it exited cleanly.
fn stop(daemon: &mut Process, name: &str) -> anyhow::Result<()> {
    daemon.signal(Signal::SIGTERM)?;
    let status = daemon.wait(Duration::from_secs(20))?;
    ensure!(
        status.success(),
        "{name} exited {status}:\n{}",
        daemon.stderr_text()
    );
    Ok(())
}

fn cycles_of(file: &Path, prefix: &str) -> anyhow::Result<Vec<Stamped<CycleRecord>>> {
    let rec = Recording::open(file)?;
    ensure!(rec.damage().is_none(), "{} is damaged", file.display());
    Ok(rec.decode(&cycle_topic(prefix))?)
}

/// The recorded run did real work: a goal was taken, the controller left idle and
/// its commands changed from cycle to cycle.
fn check_worked(cycles: &[Stamped<CycleRecord>]) -> anyhow::Result<()> {
    let busy = cycles
        .iter()
        .filter(|c| c.msg.input.goal.is_some() && c.msg.output.task != TaskState::Idle.code())
        .count();
    let commands: BTreeSet<(u64, u64)> = cycles
        .iter()
        .map(|c| (c.msg.output.v.to_bits(), c.msg.output.omega.to_bits()))
        .collect();
    let mut tasks = BTreeMap::new();
    for c in cycles {
        let name = TaskState::from_code(c.msg.output.task).map_or("?", TaskState::as_str);
        *tasks.entry(name).or_insert(0u32) += 1;
    }
    println!(
        "{} cycles recorded, {busy} working on the goal, {} distinct commands; tasks {tasks:?}",
        cycles.len(),
        commands.len()
    );
    ensure!(
        busy >= 10 && commands.len() >= 10,
        "the run did too little to test a replay"
    );
    Ok(())
}

/// Rewrites `from` into `to` with the object's x in the record at `index` moved
/// by 1 cm (everything else as recorded). Returns that record's cycle number.
fn tamper(from: &Path, to: &Path, prefix: &str, index: usize) -> anyhow::Result<u64> {
    let rec = Recording::open(from)?;
    let infos: Vec<Stamped<RunInfo>> = rec.decode_all()?;
    let info = infos.first().context("no run info")?;
    let mut cycles = cycles_of(from, prefix)?;
    let statuses: Vec<Stamped<ControllerStatus>> = rec.decode_all()?;
    let plans: Vec<Stamped<Plan>> = rec.decode_all()?;
    let c = &mut cycles[index].msg;
    let object = c
        .input
        .object
        .as_mut()
        .context("no object state in the tampered cycle")?;
    object.pose.x += 0.01;
    let k = c.cycle;
    let mut w = CycleRecorder::create(to, prefix, &info.msg)?;
    for c in &cycles {
        w.cycle(&c.msg)?;
    }
    for s in &statuses {
        w.status(s.log_time_ns, &s.msg)?;
    }
    for p in &plans {
        w.plan(p.log_time_ns, &p.msg)?;
    }
    w.finish()?;
    Ok(k)
}

#[test]
fn a_recorded_lockstep_run_replays_identical_and_a_changed_input_is_caught_at_its_cycle()
-> anyhow::Result<()> {
    let prefix = unique_prefix("reclock");
    let dir = scratch_dir("record-lockstep")?;
    let file = dir.join("run.mcap");
    let file_arg = file.display().to_string();
    let mut daemon = Process::spawn(
        &binary("basepush-daemon", "basepushd")?,
        &[
            "--prefix",
            &prefix,
            "--period",
            "0.1",
            "--lockstep",
            "--record",
            &file_arg,
        ],
        &dir.join("basepushd.err"),
    )?;
    // In lockstep the simulator's first tick must find the daemon listening.
    std::thread::sleep(Duration::from_millis(500));
    // The goal goes out before the first tick, so that the whole run works on it: a
    // goal is latched, and stamp 1 ns is never in the future of a tick.
    let _goal = Goal::publish(&prefix)?;
    let mut sim = spawn_sim(
        "lockstep",
        &prefix,
        &["--period", "0.1", "--seed", "3", "--duration", "20"],
        &dir.join("sim.err"),
    )?;
    let sim_status = sim.wait(Duration::from_secs(120))?;
    ensure!(
        sim_status.success(),
        "basepush-sim exited {sim_status}:\n{}",
        sim.stderr_text()
    );
    stop(&mut daemon, "basepushd")?;

    let cycles = cycles_of(&file, &prefix)?;
    check_worked(&cycles)?;

    let same = replay(&file, &[])?;
    ensure!(same.code == Some(0), "the replay differs");
    ensure!(same.stdout.contains("identical"), "no verdict printed");
    ensure!(
        same.stdout.contains("lockstep run"),
        "the replay does not say what it replays"
    );

    // One input value changed in a cycle where the MPC pushes the box.
    let index = cycles
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            c.msg.input.object.is_some() && c.msg.output.task == TaskState::Push.code()
        })
        .map(|(i, _)| i)
        .nth(5)
        .context("the run did not push for 6 cycles")?;
    let tampered = dir.join("tampered.mcap");
    let k = tamper(&file, &tampered, &prefix, index)?;
    let caught = replay(&tampered, &[])?;
    ensure!(caught.code == Some(1), "the changed input was not caught");
    ensure!(
        caught.stdout.contains(&format!("DIVERGED at cycle {k} ")),
        "not caught at cycle {k}"
    );
    let line = caught
        .stdout
        .lines()
        .find(|l| l.starts_with("DIVERGED"))
        .unwrap_or_default();
    ensure!(
        line.contains(": recorded ") && line.contains(", replayed "),
        "the divergence does not name its field and both values: {line}"
    );

    // Another configuration: said first, then the replay runs with it.
    let other = dir.join("other.toml");
    std::fs::write(&other, "[mpc]\nhorizon = 20\n")?;
    let other_arg = other.display().to_string();
    let with_other = replay(&file, &["--config", &other_arg])?;
    let first = with_other.stdout.lines().next().unwrap_or_default();
    ensure!(
        first.contains("differs from the recorded configuration") && first.contains("mpc.horizon"),
        "the first line does not say the configuration differs: {first}"
    );
    ensure!(
        with_other.code == Some(1),
        "a horizon of 20 instead of 30 should change the outputs"
    );
    Ok(())
}

#[test]
fn a_recorded_realtime_run_replays_identical_on_its_recorded_clock() -> anyhow::Result<()> {
    let cycles = realtime_run("0.1", "recrt")?;
    let pushed = cycles
        .iter()
        .filter(|c| c.msg.output.task == TaskState::Push.code() && c.msg.output.mpc_ok)
        .count();
    ensure!(pushed >= 5, "too few MPC cycles in the recording");
    Ok(())
}

/// At 10 ms the MPC's wall-clock budget limits solves (in a debug build nearly every
/// one): it skips SQP iterations or cuts a QP short, and the replay must stop each
/// solve where the daemon's stopped, from the recorded stop points, and still be
/// identical. How many solves the budget limited depends on the machine, so it is
/// printed, not asserted (`daemon/tests/mpc.rs` forces cuts with tiny budgets).
#[test]
fn a_realtime_run_whose_solves_the_budget_cut_replays_identical() -> anyhow::Result<()> {
    let cycles = realtime_run("0.01", "recrt10")?;
    let mpc = cycles.iter().filter(|c| c.msg.output.qps_started > 0);
    let limited = mpc
        .clone()
        .filter(|c| c.msg.output.qp_cut || c.msg.output.qps_started < 2)
        .count();
    let cut = cycles.iter().filter(|c| c.msg.output.qp_cut).count();
    println!(
        "{} MPC cycles, {limited} limited by the budget ({cut} with a QP cut short)",
        mpc.count()
    );
    Ok(())
}

/// A realtime run at `period` s recorded through `runtime.record`, replayed with
/// `--check` (must be identical); returns the recorded cycles.
fn realtime_run(period: &str, tag: &str) -> anyhow::Result<Vec<Stamped<CycleRecord>>> {
    let prefix = unique_prefix(tag);
    let dir = scratch_dir(&format!("record-realtime-{tag}"))?;
    let file = dir.join("run.mcap");
    // This time the recording is asked for in the configuration file.
    let config: PathBuf = dir.join("basepushd.toml");
    std::fs::write(
        &config,
        format!(
            "[runtime]\nrecord = {:?}\nperiod_s = {period}\nmlockall = false\n",
            file.display().to_string()
        ),
    )?;
    let config_arg = config.display().to_string();
    let mut sim = spawn_sim(
        "realtime",
        &prefix,
        &["--period", period, "--report-every", "0"],
        &dir.join("sim.err"),
    )?;
    let status = StatusWatch::open(&prefix)?;
    let mut daemon = Process::spawn(
        &binary("basepush-daemon", "basepushd")?,
        &["--config", &config_arg, "--prefix", &prefix, "--realtime"],
        &dir.join("basepushd.err"),
    )?;
    let mut goal = send_goal(&prefix, &dir)?;
    let goal_status = goal.wait(Duration::from_secs(30))?;
    ensure!(
        goal_status.success(),
        "basepush goal exited {goal_status}:\n{}",
        goal.stderr_text()
    );
    // Run until the MPC has pushed for 3 s (the approach takes about 9 s), so that
    // cycles with a wall-clock solve budget are in the recording.
    let pushing = wait_for_push(&status, Duration::from_secs(3), Duration::from_secs(40))?;
    stop(&mut daemon, "basepushd")?;
    sim.signal(Signal::SIGTERM)?;
    let _ = sim.wait(Duration::from_secs(10));

    let cycles = cycles_of(&file, &prefix)?;
    check_worked(&cycles)?;
    ensure!(
        cycles.iter().all(|c| c.msg.input.solve_budget_ns.is_some()),
        "a realtime cycle without a solve budget"
    );
    ensure!(
        cycles.last().is_some_and(|c| c.msg.input.shutdown),
        "the shutdown cycles were not recorded (file not closed cleanly?)"
    );
    let mpc = cycles
        .iter()
        .filter(|c| c.msg.output.qps_started > 0)
        .count();
    println!("{mpc} MPC cycles recorded at {period} s (push seen live: {pushing})");
    let same = replay(&file, &[])?;
    ensure!(
        same.code == Some(0),
        "the realtime replay differs:\n{}",
        same.stdout
    );
    ensure!(same.stdout.contains("realtime run"), "{}", same.stdout);
    Ok(cycles)
}
