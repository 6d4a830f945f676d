//! What the simulator writes: the truth file, the command log, rejected commands, the
//! final summary.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use basepush_dynamics::scenario::{write_trajectory_header, write_trajectory_row};
use basepush_hal::sim::{COMMAND_LOG_HEADER, CommandLine, SimCore, TickOutput, Verdict};
use basepush_ipc_types::WheelCommand;

/// The `--truth-out` file: the rollout's trajectory format, one row per world step.
pub(crate) struct TruthFile {
    path: PathBuf,
    out: BufWriter<File>,
}

impl TruthFile {
    pub(crate) fn create(path: &Path) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = BufWriter::new(file);
        write_trajectory_header(&mut out).with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            path: path.to_owned(),
            out,
        })
    }

    /// Appends the rows of `out.steps`.
    pub(crate) fn write(&mut self, out: &TickOutput) -> anyhow::Result<()> {
        for s in &out.steps {
            write_trajectory_row(&mut self.out, s)
                .with_context(|| format!("writing {}", self.path.display()))?;
        }
        Ok(())
    }

    pub(crate) fn finish(mut self) -> anyhow::Result<()> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The `--commands-out` file: every command received, in arrival order, one line
/// `seq stamp_ns mode left_bits right_bits left right` (the bits as 16 hex digits of
/// the IEEE-754 doubles), after a `#` header. `basepush eval --commands-out` writes
/// the same format, so the two compare with `diff`.
pub(crate) struct CommandLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CommandLog {
    pub(crate) fn create(path: &Path) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{COMMAND_LOG_HEADER}")
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            path: path.to_owned(),
            out,
        })
    }

    /// Appends `cmd`.
    pub(crate) fn write(&mut self, cmd: &WheelCommand) -> anyhow::Result<()> {
        writeln!(self.out, "{}", CommandLine(cmd))
            .with_context(|| format!("writing {}", self.path.display()))
    }

    pub(crate) fn finish(mut self) -> anyhow::Result<()> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// Appends `cmd` to the command log if there is one.
pub(crate) fn log_command(log: &mut Option<CommandLog>, cmd: &WheelCommand) -> anyhow::Result<()> {
    match log {
        Some(l) => l.write(cmd),
        None => Ok(()),
    }
}

/// Writes `out` to the truth file if there is one.
pub(crate) fn write_truth(file: &mut Option<TruthFile>, out: &TickOutput) -> anyhow::Result<()> {
    match file {
        Some(f) => f.write(out),
        None => Ok(()),
    }
}

/// Says on stderr why a command was rejected: every one of the first 20, then one in
/// a hundred, so a flood of garbage cannot flood the log.
pub(crate) fn log_verdict(verdict: &Verdict, cmd: &WheelCommand, tick: u64, rejected_so_far: u64) {
    if let Verdict::Rejected(e) = verdict
        && (rejected_so_far <= 20 || rejected_so_far.is_multiple_of(100))
    {
        eprintln!(
            "basepush-sim: tick {tick}: rejected command seq={} (rejection {rejected_so_far}): {e}",
            cmd.seq
        );
    }
}

/// The final summary line: counters of the command stream and the sensors.
pub(crate) fn print_summary(core: &SimCore, reason: &str) {
    let c = core.counters();
    let k = c.commands;
    eprintln!(
        "basepush-sim: summary end={reason} ticks={} sim_time={} commands_received={} \
         commands_accepted={} commands_rejected={} rejected_non_finite={} \
         rejected_out_of_range={} rejected_unknown_mode={} rejected_seq={} \
         commands_clamped={} commands_late={} command_timeouts={} stops={} \
         dropped_robot_mocap={} dropped_odometry={} dropped_object_mocap={}",
        c.ticks,
        core.world().time(),
        k.received,
        k.accepted,
        k.rejected,
        k.rejected_non_finite,
        k.rejected_out_of_range,
        k.rejected_unknown_mode,
        k.rejected_seq,
        k.clamped,
        k.late,
        k.timeouts,
        k.stops,
        c.robot_mocap.dropped,
        c.odometry.dropped,
        c.object_mocap.dropped,
    );
}
