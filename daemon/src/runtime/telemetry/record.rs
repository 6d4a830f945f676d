//! `basepushd --record FILE`: the telemetry thread's side of a recording.
//!
//! The real-time thread already hands every cycle's [`CycleInput`] and
//! [`CycleOutput`] to the telemetry thread inside the fixed-size [`Telemetry`]
//! record; [`RunRecorder`] turns those into [`CycleRecord`]s and writes them, with the
//! status and plan samples the daemon publishes, through the recording crate's
//! [`CycleRecorder`]. It never runs on the real-time thread.
//!
//! Two failures are kept apart so that a replay can tell them from a divergence:
//! * a record the ring dropped (full) leaves a hole in the cycle numbers, which
//!   `basepush replay` reports as a gap; [`RecorderStats::missing_cycles`] counts it;
//! * a write error stops the recording (logged once, counted) and never the loop.
//!
//! The conversions between the controller's types and their records live here too
//! (the daemon depends on the recording crate, not the other way round), so that
//! `basepush replay` feeds back exactly what was recorded.

use std::path::{Path, PathBuf};

use basepush_dynamics::params::RobotParams;
use basepush_ipc_types::{
    CommandMode, ContactState, ControllerStatus, Plan, SafeStopReason, TaskState, WheelCommand,
};
use basepush_recording::{
    CycleRecord, CycleRecorder, InputRecord, OutputRecord, RunInfo, WriteError,
};

use super::Telemetry;
use crate::config::Config;
use crate::controller::{
    CommandModeCode, ContactStateCode, CycleInput, CycleOutput, SafeStopReasonCode, TaskStateCode,
};
use crate::mpc::SolveStops;

/// The record of a controller input (what `basepushd --record` writes).
pub fn input_record(i: &CycleInput) -> InputRecord {
    InputRecord {
        now_ns: i.now_ns,
        robot: i.robot,
        object: i.object,
        goal: i.goal,
        robot_stale: i.robot_stale,
        object_stale: i.object_stale,
        hal_fault: i.hal_fault,
        rejected_input: i.rejected_input,
        shutdown: i.shutdown,
        solve_budget_ns: i.solve_budget_ns,
    }
}

/// The controller's input as recorded (the inverse of [`input_record`]).
pub fn input_of(r: &InputRecord) -> CycleInput {
    CycleInput {
        now_ns: r.now_ns,
        robot: r.robot,
        object: r.object,
        goal: r.goal,
        robot_stale: r.robot_stale,
        object_stale: r.object_stale,
        hal_fault: r.hal_fault,
        rejected_input: r.rejected_input,
        shutdown: r.shutdown,
        solve_budget_ns: r.solve_budget_ns,
        solve_stops: None,
    }
}

/// The record of a controller output, enumerations as their wire codes.
pub fn output_record(o: &CycleOutput) -> OutputRecord {
    OutputRecord {
        v: o.v,
        omega: o.omega,
        mode: o.mode.0.code(),
        task: o.task.0.code(),
        contact: o.contact.0.code(),
        safe_stop_reason: o.safe_stop_reason.0.code(),
        solve_ns: o.solve_ns,
        qp_iterations: o.qp_iterations,
        cost: o.cost,
        mpc_ok: o.mpc_ok,
        qps_started: o.solve_stops.qps,
        qp_cut: o.solve_stops.cut,
        qp_cut_at: o.solve_stops.cut_at,
        distance_to_goal: o.distance_to_goal,
        yaw_error: o.yaw_error,
        contact_losses: o.contact_losses,
        approach_touches: o.approach_touches,
        plan: o.plan,
    }
}

/// A controller output back from its record; `None` when a code is unknown.
pub fn output_of(r: &OutputRecord) -> Option<CycleOutput> {
    Some(CycleOutput {
        v: r.v,
        omega: r.omega,
        mode: CommandModeCode(CommandMode::from_code(r.mode)?),
        task: TaskStateCode(TaskState::from_code(r.task)?),
        contact: ContactStateCode(ContactState::from_code(r.contact)?),
        safe_stop_reason: SafeStopReasonCode(SafeStopReason::from_code(r.safe_stop_reason)?),
        solve_ns: r.solve_ns,
        qp_iterations: r.qp_iterations,
        cost: r.cost,
        mpc_ok: r.mpc_ok,
        solve_stops: SolveStops {
            qps: r.qps_started,
            cut: r.qp_cut,
            cut_at: r.qp_cut_at,
        },
        distance_to_goal: r.distance_to_goal,
        yaw_error: r.yaw_error,
        contact_losses: r.contact_losses,
        approach_touches: r.approach_touches,
        plan: r.plan,
    })
}

/// One telemetry record as a [`CycleRecord`]. The wheel command is the body command
/// handed to the HAL in wheel speeds of `robot`'s kinematics (before the HAL's own
/// velocity and acceleration limiter).
pub fn cycle_record(t: &Telemetry, robot: &RobotParams) -> CycleRecord {
    let (left, right) = robot.wheels_from_body(t.command.v, t.command.omega);
    CycleRecord {
        cycle: t.cycle,
        wake_ns: t.tick.wake_mono_ns,
        read_ns: t.read_mono_ns,
        command_ns: t.command_mono_ns,
        input: input_record(&t.input),
        output: output_record(&t.output),
        command: WheelCommand {
            stamp_ns: t.command.stamp_ns,
            seq: t.command.seq,
            left,
            right,
            mode: t.command.mode.code(),
            reserved: 0,
        },
    }
}

/// The [`RunInfo`] of a run with `config` (the effective one, after CLI overrides),
/// stamped `stamp_ns`.
pub fn run_info(config: &Config, stamp_ns: u64) -> Result<RunInfo, crate::config::ConfigError> {
    Ok(RunInfo {
        stamp_ns,
        version: env!("CARGO_PKG_VERSION").to_owned(),
        git_revision: option_env!("BASEPUSH_GIT_REVISION")
            .unwrap_or_default()
            .to_owned(),
        config_toml: config.to_toml()?,
        clock: if config.runtime.lockstep {
            "lockstep"
        } else {
            "realtime"
        }
        .to_owned(),
        period_ns: config.period_ns(),
    })
}

/// What a recording got and lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecorderStats {
    /// Cycle records written.
    pub cycles: u64,
    /// Cycles missing from the file because the telemetry ring dropped them.
    pub missing_cycles: u64,
    /// Write errors (the first one stops the recording).
    pub errors: u64,
    /// Cycle records lost to a write error: the one that failed and every later one.
    pub lost_after_error: u64,
}

/// Why a recording could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The configuration could not be written as TOML.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The file could not be created or its header written.
    #[error("cannot start the recording {}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why (the writer's message, which names the file and the OS error).
        message: String,
    },
}

/// The recording of one daemon run, fed by the telemetry thread.
#[derive(Debug)]
pub struct RunRecorder {
    inner: Option<CycleRecorder>,
    path: PathBuf,
    robot: RobotParams,
    last_cycle: Option<u64>,
    stats: RecorderStats,
}

impl RunRecorder {
    /// Creates `path` and writes the run's [`RunInfo`] (from `config`, at `stamp_ns`).
    pub fn create(path: &Path, config: &Config, stamp_ns: u64) -> Result<Self, StartError> {
        let info = run_info(config, stamp_ns)?;
        let inner =
            CycleRecorder::create(path, &config.runtime.service_prefix, &info).map_err(|e| {
                StartError::Write {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                }
            })?;
        Ok(Self {
            inner: Some(inner),
            path: path.to_path_buf(),
            robot: config.controller_config().robot,
            last_cycle: None,
            stats: RecorderStats::default(),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Counters so far.
    pub fn stats(&self) -> RecorderStats {
        self.stats
    }

    /// Whether records are still being written (no write error so far).
    pub fn is_recording(&self) -> bool {
        self.inner.is_some()
    }

    fn failed(&mut self, what: &str, e: &WriteError) {
        self.stats.errors += 1;
        // the whole chain: the MCAP writer's own message hides the OS error
        // ("No space left on device") in its source
        let mut chain = e.to_string();
        let mut source = std::error::Error::source(e);
        while let Some(s) = source {
            chain.push_str(": ");
            chain.push_str(&s.to_string());
            source = s.source();
        }
        // Logged once: the recording stops here, the control loop runs on.
        tracing::error!(
            file = %self.path.display(),
            error = %chain,
            "cannot write the recording ({what}): recording stopped, control continues"
        );
        self.inner = None;
    }

    /// Writes one cycle; a hole in the cycle numbers (records the ring dropped) is
    /// counted and warned about.
    pub fn cycle(&mut self, t: &Telemetry) {
        let expected = self.last_cycle.map_or(1, |c| c + 1);
        if t.cycle > expected {
            let missing = t.cycle - expected;
            self.stats.missing_cycles += missing;
            tracing::warn!(
                from = expected,
                missing,
                "telemetry records dropped: the recording has a gap (a replay stops there)"
            );
        }
        self.last_cycle = Some(t.cycle);
        let Some(w) = self.inner.as_mut() else {
            self.stats.lost_after_error += 1;
            return;
        };
        match w.cycle(&cycle_record(t, &self.robot)) {
            Ok(()) => self.stats.cycles += 1,
            Err(e) => {
                self.stats.lost_after_error += 1;
                self.failed("cycle", &e);
            }
        }
    }

    /// Writes a published status sample, received at `log_time_ns`.
    pub fn status(&mut self, log_time_ns: u64, s: &ControllerStatus) {
        if let Some(w) = self.inner.as_mut()
            && let Err(e) = w.status(log_time_ns, s)
        {
            self.failed("status", &e);
        }
    }

    /// Writes a published plan sample, received at `log_time_ns`.
    pub fn plan(&mut self, log_time_ns: u64, p: &Plan) {
        if let Some(w) = self.inner.as_mut()
            && let Err(e) = w.plan(log_time_ns, p)
        {
            self.failed("plan", &e);
        }
    }

    /// Writes what is buffered to the file now (a write error stops the recording
    /// as in [`RunRecorder::cycle`]).
    pub fn flush(&mut self) {
        if let Some(w) = self.inner.as_mut()
            && let Err(e) = w.flush()
        {
            self.failed("flush", &e);
        }
    }

    /// Closes the file (summary, sync) and returns what was recorded and lost.
    pub fn finish(mut self) -> RecorderStats {
        if let Some(w) = self.inner.take() {
            match w.finish() {
                Ok(messages) => tracing::info!(
                    file = %self.path.display(),
                    messages,
                    cycles = self.stats.cycles,
                    missing_cycles = self.stats.missing_cycles,
                    "recording closed"
                ),
                Err(e) => {
                    self.stats.errors += 1;
                    tracing::error!(
                        file = %self.path.display(),
                        error = %e,
                        "cannot finish the recording: it is readable up to its last chunk"
                    );
                }
            }
        }
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_ipc_types::{ObjectState, Pose2};
    use basepush_recording::{Recording, Stamped, cycle_topic};

    fn telemetry(cycle: u64) -> Telemetry {
        let mut t = Telemetry {
            cycle,
            read_mono_ns: 1000 + cycle,
            ..Telemetry::default()
        };
        t.input.now_ns = cycle * 100_000_000;
        t.input.object = Some(ObjectState {
            pose: Pose2::new(0.1 * cycle as f64, 0.0, 0.0),
            ..ObjectState::default()
        });
        t.output.v = 0.01 * cycle as f64;
        t.output.task = TaskStateCode(TaskState::Push);
        t.command.v = 0.2;
        t
    }

    #[test]
    fn records_convert_both_ways() {
        let t = telemetry(3);
        assert_eq!(input_of(&input_record(&t.input)), t.input);
        assert_eq!(output_of(&output_record(&t.output)), Some(t.output));
        let mut r = output_record(&t.output);
        r.task = 99;
        assert_eq!(output_of(&r), None);
    }

    #[test]
    fn a_run_is_recorded_with_its_configuration_and_gaps_are_counted() {
        let dir = std::env::temp_dir().join(format!("basepushd-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let mut config = Config::default();
        config.runtime.service_prefix = "rectest".into();
        config.mpc.horizon = 17;
        let mut rec = RunRecorder::create(&path, &config, 5).unwrap();
        for c in [1, 2, 3, 6, 7] {
            rec.cycle(&telemetry(c));
        }
        rec.status(9, &ControllerStatus::default());
        let stats = rec.finish();
        assert_eq!(
            stats,
            RecorderStats {
                cycles: 5,
                missing_cycles: 2,
                ..RecorderStats::default()
            }
        );
        let file = Recording::open(&path).unwrap();
        let infos: Vec<Stamped<RunInfo>> = file.decode_all().unwrap();
        let back = Config::from_toml_str(&infos[0].msg.config_toml, "recorded").unwrap();
        assert_eq!(back, config);
        assert_eq!(infos[0].msg.clock, "realtime");
        let cycles: Vec<Stamped<CycleRecord>> = file.decode(&cycle_topic("rectest")).unwrap();
        let numbers: Vec<u64> = cycles.iter().map(|c| c.msg.cycle).collect();
        assert_eq!(numbers, vec![1, 2, 3, 6, 7]);
        assert_eq!(input_of(&cycles[3].msg.input), telemetry(6).input);
        let (l, r) = RobotParams::pmb2().wheels_from_body(0.2, 0.0);
        assert_eq!(
            (cycles[0].msg.command.left, cycles[0].msg.command.right),
            (l, r)
        );
    }

    #[test]
    fn a_file_that_cannot_be_written_is_a_start_up_error() {
        // /dev/full accepts the open and fails every write with ENOSPC: the header
        // (flushed at once so that the run info survives a crash) fails already.
        // Write errors in mid-run: tests/record_write_error.rs.
        let e = RunRecorder::create(Path::new("/dev/full"), &Config::default(), 0).unwrap_err();
        assert!(matches!(e, StartError::Write { .. }), "{e}");
        assert!(e.to_string().contains("/dev/full"), "{e}");
        let e = RunRecorder::create(Path::new("/nonexistent/x.mcap"), &Config::default(), 0)
            .unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.mcap"), "{e}");
    }
}
