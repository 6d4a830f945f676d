//! The recording side of `basepushd --record FILE`: what the daemon's non-real-time
//! thread feeds, record by record, from the telemetry ring.

use std::path::Path;

use basepush_ipc_types::{ControllerStatus, Plan, ServiceNames};

use crate::cycle::{CycleRecord, RunInfo, cycle_topic, run_info_topic};
use crate::error::WriteError;
use crate::writer::{ChannelId, RecordingWriter};
use basepush_ipc_types::clock::monotonic_ns;

/// Writes a daemon recording: the [`RunInfo`] first, then per-cycle records and the
/// status and plan samples the daemon publishes (on the same topics as the live
/// services, so that `basepush plot` and Foxglove read both kinds of file alike).
///
/// Not for the real-time thread: it encodes JSON and writes files.
#[derive(Debug)]
pub struct CycleRecorder {
    w: RecordingWriter,
    cycle: ChannelId,
    status: ChannelId,
    plan: ChannelId,
    flush_every_ns: u64,
    last_flush_ns: u64,
}

impl CycleRecorder {
    /// Creates `path` and writes `info` (its `stamp_ns` is the log time). Chunks are
    /// closed at least once a second so that a crash loses at most a second.
    pub fn create(
        path: impl AsRef<Path>,
        prefix: &str,
        info: &RunInfo,
    ) -> Result<Self, WriteError> {
        let mut w = RecordingWriter::create(path)?;
        let names = ServiceNames::new(prefix);
        w.write_to(&run_info_topic(prefix), info.stamp_ns, info)?;
        let cycle = w.channel::<CycleRecord>(&cycle_topic(prefix))?;
        let status = w.channel::<ControllerStatus>(&names.controller_status())?;
        let plan = w.channel::<Plan>(&names.plan())?;
        w.flush()?;
        Ok(Self {
            w,
            cycle,
            status,
            plan,
            flush_every_ns: 1_000_000_000,
            last_flush_ns: monotonic_ns(),
        })
    }

    fn maybe_flush(&mut self) -> Result<(), WriteError> {
        let now = monotonic_ns();
        if now.saturating_sub(self.last_flush_ns) >= self.flush_every_ns {
            self.w.flush()?;
            self.last_flush_ns = now;
        }
        Ok(())
    }

    /// One cycle; its log time is when the cycle read its inputs (`read_ns`).
    pub fn cycle(&mut self, rec: &CycleRecord) -> Result<(), WriteError> {
        self.w.write(self.cycle, rec.read_ns, rec)?;
        self.maybe_flush()
    }

    /// A status sample as published, received at `log_time_ns`.
    pub fn status(&mut self, log_time_ns: u64, s: &ControllerStatus) -> Result<(), WriteError> {
        self.w.write(self.status, log_time_ns, s)
    }

    /// A plan sample as published, received at `log_time_ns`.
    pub fn plan(&mut self, log_time_ns: u64, p: &Plan) -> Result<(), WriteError> {
        self.w.write(self.plan, log_time_ns, p)
    }

    /// Closes the current chunk and writes it to the file now (normally done at
    /// least once a second by [`CycleRecorder::cycle`]).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.w.flush()?;
        self.last_flush_ns = monotonic_ns();
        Ok(())
    }

    /// Finishes the file; returns the number of messages.
    pub fn finish(self) -> Result<u64, WriteError> {
        self.w.finish()
    }
}
