//! Shared harness of the perception-SDK tests (`perception_python.rs`,
//! `perception_c.rs`): a closed loop of `basepush-sim --no-object-state`, `basepushd`
//! and an external perception process (Python or C) that reads the simulator's truth,
//! watched by the fault suite's [`Observer`] (with the truth).

#![allow(dead_code)]

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, bail, ensure};
use basepush_ipc_types::{CommandMode, TaskState};
use basepush_tests::faults::{Observer, Seen, daemon_binary, spawn_daemon};
use basepush_tests::{Process, binary, sim_binary, spawn_sim, workspace_root};
use nix::sys::signal::Signal;

/// The goal of the closed loops: the demo's, with its tolerances.
pub const GOAL: [f64; 3] = [2.0, 0.5, 0.3];
/// Position tolerance of [`GOAL`], m.
pub const GOAL_TOL_M: f64 = 0.05;
/// Heading tolerance of [`GOAL`], degrees.
pub const GOAL_TOL_DEG: f64 = 5.0;
/// The control period of every run, ns.
pub const PERIOD_NS: u64 = 100_000_000;
/// The daemon calls an input stale once it is older than 3 periods
/// (`stale_object_periods`), noticed by the next cycle: a stop comes within 4.
pub const STOP_WITHIN_NS: u64 = 4 * PERIOD_NS;

/// Waits up to `timeout` for `process` to write a line starting with `what` on its
/// stderr (the examples write `ready` once subscribed to the truth).
pub fn wait_for_line(process: &mut Process, what: &str, timeout: Duration) -> anyhow::Result<()> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if process.stderr_text().lines().any(|l| l.starts_with(what)) {
            return Ok(());
        }
        if let Some(status) = process.exited()? {
            bail!(
                "the perception process exited {status} before `{what}`:\n{}",
                process.stderr_text()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    bail!(
        "the perception process wrote no `{what}` within {timeout:?}:\n{}",
        process.stderr_text()
    )
}

/// Builds every binary a [`Run`] starts (a build takes minutes; done before the
/// perception process starts, so that it does not wait for a simulator that is
/// still being built).
pub fn build_binaries() -> anyhow::Result<()> {
    sim_binary()?;
    daemon_binary()?;
    binary("basepush-tools", "basepush")?;
    Ok(())
}

/// How the simulator and the daemon run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Tick by tick; each tick waits up to this many wall-clock seconds for the
    /// perception process (`--perception-wait`).
    Lockstep(f64),
    /// Wall-clock paced, 0.1 s period, as on the robot.
    Realtime,
}

/// One closed loop's processes.
pub struct Run {
    /// The simulator.
    pub sim: Process,
    /// The daemon.
    pub daemon: Process,
    /// The observer (commands, status, robot and box samples, truth).
    pub observer: Observer,
    /// When the processes were started.
    pub started: Instant,
}

impl Run {
    /// Starts the simulator (box state unpublished, at most `seconds` of simulated
    /// time) and the daemon, after the observer subscribed. In lockstep the simulator
    /// issues the goal at tick 0; in real time the test sends it once both run
    /// ([`goal_command`] or the Python package). The perception process should
    /// already be running (and subscribed: [`wait_for_line`]).
    pub fn start(prefix: &str, dir: &Path, mode: Mode, seconds: u32) -> anyhow::Result<Self> {
        Self::start_with(prefix, dir, mode, seconds, &[])
    }

    /// As [`Run::start`], with `extra` flags for the simulator (`--no-robot-state`).
    pub fn start_with(
        prefix: &str,
        dir: &Path,
        mode: Mode,
        seconds: u32,
        extra: &[&str],
    ) -> anyhow::Result<Self> {
        build_binaries()?;
        let observer = Observer::open_with_truth(prefix)?;
        let goal: Vec<String> = GOAL.iter().map(|v| v.to_string()).collect();
        let dur = seconds.to_string();
        let tol = (GOAL_TOL_M.to_string(), GOAL_TOL_DEG.to_string());
        let mut args = vec!["--no-object-state", "--duration", &dur];
        args.extend_from_slice(extra);
        let wait;
        let (sim_mode, daemon) = match mode {
            Mode::Lockstep(wait_s) => {
                wait = wait_s.to_string();
                args.extend_from_slice(&[
                    "--perception-wait",
                    &wait,
                    "--goal",
                    &goal[0],
                    &goal[1],
                    &goal[2],
                    "--goal-tolerance",
                    &tol.0,
                    &tol.1,
                ]);
                let d = Process::spawn(
                    &daemon_binary()?,
                    &["--prefix", prefix, "--lockstep"],
                    &dir.join("basepushd.err"),
                )?;
                ("lockstep", d)
            }
            Mode::Realtime => (
                "realtime",
                spawn_daemon(prefix, &[], &dir.join("basepushd.err"))?,
            ),
        };
        let sim = spawn_sim(sim_mode, prefix, &args, &dir.join("sim.err"))?;
        Ok(Self {
            sim,
            daemon,
            observer,
            started: Instant::now(),
        })
    }

    /// Observes until the daemon reports the task done (true) or `timeout` passes
    /// (false).
    pub fn until_done(&mut self, timeout: Duration) -> anyhow::Result<bool> {
        self.observer.watch_until(timeout, done)
    }

    /// Observes until the simulator ends by itself (lockstep: its `--duration`),
    /// then stops the daemon; returns what was seen.
    pub fn finish(mut self, timeout: Duration) -> anyhow::Result<Seen> {
        let start = Instant::now();
        let mut sim_status = None;
        while start.elapsed() < timeout {
            self.observer.drain()?;
            if let Some(s) = self.sim.exited()? {
                sim_status = Some(s);
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let sim_status = sim_status.with_context(|| {
            format!(
                "the simulator did not end within {timeout:?}; sim:\n{}\ndaemon:\n{}",
                self.sim.stderr_text(),
                self.daemon.stderr_text()
            )
        })?;
        ensure!(
            sim_status.success(),
            "basepush-sim exited {sim_status}:\n{}\ndaemon:\n{}",
            self.sim.stderr_text(),
            self.daemon.stderr_text()
        );
        self.stop()
    }

    /// Stops the daemon (SIGTERM: it ramps the base down) and the simulator; returns
    /// what was seen.
    pub fn stop(mut self) -> anyhow::Result<Seen> {
        self.daemon.signal(Signal::SIGTERM)?;
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(10) && self.daemon.exited()?.is_none() {
            self.observer.drain()?;
            std::thread::sleep(Duration::from_millis(2));
        }
        let daemon = self.daemon.wait(Duration::from_secs(1))?;
        if self.sim.exited()?.is_none() {
            self.sim.signal(Signal::SIGTERM)?;
            self.sim.wait(Duration::from_secs(10))?;
        }
        self.observer.drain()?;
        ensure!(
            daemon.success(),
            "basepushd exited {daemon}:\n{}",
            self.daemon.stderr_text()
        );
        Ok(self.observer.seen)
    }
}

/// `basepush goal --prefix P X Y THETA` for [`GOAL`]: the operator's command, which
/// sends the goal until the daemon's status names it.
pub fn goal_command(prefix: &str) -> anyhow::Result<()> {
    let mut args = vec!["goal".to_owned(), "--prefix".into(), prefix.into()];
    args.extend(GOAL.iter().map(|v| v.to_string()));
    args.extend([
        "--pos-tol".into(),
        GOAL_TOL_M.to_string(),
        "--yaw-tol-deg".into(),
        GOAL_TOL_DEG.to_string(),
        "--timeout".into(),
        "30".into(),
    ]);
    let out = std::process::Command::new(binary("basepush-tools", "basepush")?)
        .args(&args)
        .current_dir(workspace_root())
        .output()
        .context("running basepush goal")?;
    ensure!(
        out.status.success(),
        "basepush goal failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(())
}

/// Whether any status reported the task done.
pub fn done(seen: &Seen) -> bool {
    seen.status
        .iter()
        .any(|(_, s)| s.task_state == TaskState::Done.code())
}

/// The last truth's box distance (m) and heading error (degrees) to [`GOAL`].
pub fn final_error(seen: &Seen) -> Option<(f64, f64)> {
    let t = seen.truths.last()?;
    let d = (t.object.x - GOAL[0]).hypot(t.object.y - GOAL[1]);
    let e = t.object.theta - GOAL[2];
    Some((d, e.sin().atan2(e.cos()).to_degrees().abs()))
}

/// Checks that the box reached the goal: a status said done and the truth agrees.
pub fn ensure_goal_reached(seen: &Seen, perception: &Process) -> anyhow::Result<()> {
    let (d, e) = final_error(seen).context("no truth seen")?;
    ensure!(
        done(seen) && d <= GOAL_TOL_M && e <= GOAL_TOL_DEG,
        "the box did not reach the goal: {d:.3} m, {e:.2}° (done: {})\nperception:\n{}",
        done(seen),
        perception.stderr_text()
    );
    Ok(())
}

/// Checks that the daemon never commanded a non-finite wheel speed and that no bad
/// box position (the `range` sample is 10⁶ m away) reached the controller, whose
/// distance to the goal would then show it.
pub fn nothing_bad_reached_the_controller(seen: &Seen) -> anyhow::Result<()> {
    ensure!(
        seen.commands
            .iter()
            .all(|(_, c)| c.left.is_finite() && c.right.is_finite()),
        "a non-finite wheel command"
    );
    let worst = seen
        .status
        .iter()
        .map(|(_, s)| s.distance_to_goal)
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max);
    ensure!(
        worst < 10.0,
        "a status saw the box {worst} m from the goal: a bad sample was used"
    );
    Ok(())
}

/// Checks the bad-sample run: exactly `content` content and `stamp` stamp rejections,
/// all of the object stream, and nothing bad used.
pub fn ensure_rejected(seen: &Seen, content: u64, stamp: u64) -> anyhow::Result<()> {
    let s = seen
        .status
        .last()
        .map(|(_, s)| *s)
        .context("no status seen")?;
    println!(
        "rejected: inputs {}, object {}, content {}, stamp {}, seq {}, marked invalid {}",
        s.rejected_inputs,
        s.rejected_object,
        s.rejected_content,
        s.rejected_stamp,
        s.rejected_seq,
        s.rejected_marked_invalid
    );
    ensure!(
        (s.rejected_inputs, s.rejected_object) == (content + stamp, content + stamp)
            && (s.rejected_content, s.rejected_stamp) == (content, stamp),
        "expected {content} content and {stamp} stamp rejections of the box stream, the \
         daemon counted {s:?}"
    );
    nothing_bad_reached_the_controller(seen)
}

/// The wall-clock time from the start of `run`'s processes to the first status that
/// reported the task done.
pub fn time_to_done(seen: &Seen, started: Instant) -> Option<Duration> {
    seen.status
        .iter()
        .find(|(_, s)| s.task_state == TaskState::Done.code())
        .map(|(at, _)| at.duration_since(started))
}

/// One line of figures about a closed loop.
pub fn describe(label: &str, seen: &Seen) -> String {
    let (d, e) = final_error(seen).unwrap_or((f64::NAN, f64::NAN));
    let s = seen.status.last().map(|(_, s)| *s).unwrap_or_default();
    format!(
        "{label}: {} truths, {} box samples from the perception process, final box {d:.3} m \
         / {e:.2}° from the goal, done={}, rejected_inputs={}, deadline_misses={}, \
         task_state={}",
        seen.truths.len(),
        seen.object_stamps.len(),
        done(seen),
        s.rejected_inputs,
        s.deadline_misses,
        TaskState::from_code(s.task_state).map_or("?", |t| t.as_str())
    )
}

/// What a kill of the perception process did: the first Stop command after the last
/// box sample before the gap (ns after it), and the first drive command after the
/// first sample once the process was back (ns after it).
#[derive(Debug, Clone, Copy)]
pub struct KillFigures {
    /// Last box sample before the gap → first Stop command, ns.
    pub stop_after_ns: u64,
    /// First box sample after the gap → first drive command, ns.
    pub drive_after_ns: u64,
}

/// Finds the gap of at least `gap_ns` in the box samples and measures the stop and
/// the recovery around it.
pub fn kill_figures(seen: &Seen, gap_ns: u64) -> anyhow::Result<KillFigures> {
    let gap = seen
        .object_stamps
        .windows(2)
        .find(|w| w[1] > w[0] + gap_ns)
        .context("no gap in the box samples")?;
    let (last_ns, back_ns) = (gap[0], gap[1]);
    let stop = seen
        .commands
        .iter()
        .map(|(_, c)| c)
        .find(|c| c.stamp_ns > last_ns && c.mode == CommandMode::Stop.code())
        .context("no Stop command after the perception process died")?;
    let drive = seen
        .commands
        .iter()
        .map(|(_, c)| c)
        .find(|c| c.stamp_ns > back_ns && basepush_tests::faults::drives(c))
        .context("no drive command after the perception process came back")?;
    Ok(KillFigures {
        stop_after_ns: stop.stamp_ns - last_ns,
        drive_after_ns: drive.stamp_ns - back_ns,
    })
}
