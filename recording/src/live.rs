//! Recording live iceoryx2 services: what `basepush record` runs.
//!
//! Every service of [`crate::all_services`] is opened with the quality of
//! service that `basepush_ipc_types::ipc` gives it everywhere (so the recorder may start
//! before or after the other processes); a service somebody created with other
//! settings is opened without requirements instead, and one that cannot be opened at
//! all is reported and skipped. Subscribers are polled in a fixed order; each sample is
//! written with its receive time on `CLOCK_MONOTONIC` (the clock of the stamps).

use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcNode, IpcSubscriber, Qos};
use basepush_ipc_types::{
    BridgeHeartbeat, ControllerStatus, LockstepTick, ObjectState, Plan, PushGoal, RobotState,
    ServiceNames, SimTruth, WheelCommand,
};
use iceoryx2::prelude::*;

use crate::error::WriteError;
use crate::messages::{Payload, PayloadKind, ServiceSpec, all_services};
use crate::writer::{ChannelId, RecordingWriter};

/// How to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Service prefix.
    pub prefix: String,
    /// Stop after this long (None: until SIGINT/SIGTERM or the stop flag).
    pub duration: Option<Duration>,
    /// Close the current chunk this often, bounding what a crash loses.
    pub flush_every: Duration,
    /// Sleep between polling rounds.
    pub poll_interval: Duration,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            prefix: basepush_ipc_types::DEFAULT_PREFIX.to_owned(),
            duration: None,
            flush_every: Duration::from_secs(1),
            poll_interval: Duration::from_micros(250),
        }
    }
}

/// What a recording session did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecorderReport {
    /// Messages written, per service, in service order.
    pub per_service: Vec<(String, u64)>,
    /// Services that could not be opened, with the reason.
    pub skipped: Vec<(String, String)>,
    /// Receive calls that failed (a publisher that died mid-sample, …).
    pub receive_errors: u64,
    /// Why recording ended: `"signal"`, `"duration"` or `"stop flag"`.
    pub ended_by: &'static str,
}

impl RecorderReport {
    /// Messages written in all.
    pub fn total(&self) -> u64 {
        self.per_service.iter().map(|x| x.1).sum()
    }
}

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The iceoryx2 node could not be created.
    #[error("cannot start the recorder's iceoryx2 node: {0}")]
    Node(String),
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

trait Tap {
    /// Writes every pending sample; returns how many.
    fn drain(&mut self, w: &mut RecordingWriter, errors: &mut u64) -> Result<u64, WriteError>;
}

struct TapOf<T: Debug + ZeroCopySend + 'static> {
    sub: IpcSubscriber<T>,
    channel: ChannelId,
}

impl<T: Payload + Debug + Copy + ZeroCopySend + 'static> Tap for TapOf<T> {
    fn drain(&mut self, w: &mut RecordingWriter, errors: &mut u64) -> Result<u64, WriteError> {
        let mut n = 0;
        loop {
            match self.sub.receive() {
                Ok(Some(sample)) => {
                    let now = monotonic_ns();
                    let msg: T = *sample.payload();
                    drop(sample);
                    w.write(self.channel, now, &msg)?;
                    n += 1;
                }
                Ok(None) => return Ok(n),
                Err(_) => {
                    *errors += 1;
                    return Ok(n);
                }
            }
        }
    }
}

fn qos_of(kind: PayloadKind) -> Qos {
    match kind {
        PayloadKind::WheelCommand => Qos::Commands,
        PayloadKind::LockstepTick => Qos::Ticks,
        PayloadKind::PushGoal => Qos::Goals,
        _ => Qos::Samples,
    }
}

fn open_tap<T: Payload + Debug + Copy + ZeroCopySend + 'static>(
    node: &IpcNode,
    spec: &ServiceSpec,
    w: &mut RecordingWriter,
) -> Result<Box<dyn Tap>, String> {
    let sub = match ipc::open_service::<T>(node, &spec.name, qos_of(spec.kind)) {
        Ok(service) => ipc::subscriber(&service, &spec.name).map_err(|e| e.to_string())?,
        Err(first) => {
            // Created by a process with other settings (e.g. iceoryx2's defaults):
            // open it with no requirements of our own.
            let service = ipc::open_existing_service::<T>(node, &spec.name)
                .map_err(|e| format!("{first}; opening it as it is: {e}"))?;
            ipc::subscriber(&service, &spec.name).map_err(|e| e.to_string())?
        }
    };
    let channel = w.channel::<T>(&spec.name).map_err(|e| e.to_string())?;
    Ok(Box::new(TapOf { sub, channel }))
}

fn open(
    node: &IpcNode,
    spec: &ServiceSpec,
    w: &mut RecordingWriter,
) -> Result<Box<dyn Tap>, String> {
    match spec.kind {
        PayloadKind::RobotState => open_tap::<RobotState>(node, spec, w),
        PayloadKind::ObjectState => open_tap::<ObjectState>(node, spec, w),
        PayloadKind::PushGoal => open_tap::<PushGoal>(node, spec, w),
        PayloadKind::WheelCommand => open_tap::<WheelCommand>(node, spec, w),
        PayloadKind::ControllerStatus => open_tap::<ControllerStatus>(node, spec, w),
        PayloadKind::Plan => open_tap::<Plan>(node, spec, w),
        PayloadKind::SimTruth => open_tap::<SimTruth>(node, spec, w),
        PayloadKind::LockstepTick => open_tap::<LockstepTick>(node, spec, w),
        PayloadKind::BridgeHeartbeat => open_tap::<BridgeHeartbeat>(node, spec, w),
    }
}

/// Records every basepush service under `opts.prefix` into `writer` until SIGINT or
/// SIGTERM, `opts.duration`, or `stop` turns true; then finishes the file.
///
/// `on_ready` is called once every service is open (tests and scripts wait for it
/// before publishing); `on_progress` about once a second with the messages so far.
pub fn record(
    mut writer: RecordingWriter,
    opts: &RecorderOptions,
    stop: &AtomicBool,
    on_ready: &mut dyn FnMut(&RecorderReport),
    on_progress: &mut dyn FnMut(u64),
) -> Result<RecorderReport, RecordError> {
    let node_name = format!("basepush-record-{}", std::process::id());
    let node = ipc::create_node(&node_name, true).map_err(|e| RecordError::Node(e.to_string()))?;
    let names = ServiceNames::new(opts.prefix.clone());
    let mut report = RecorderReport::default();
    let mut taps: Vec<(usize, Box<dyn Tap>)> = Vec::new();
    for spec in all_services(&names) {
        match open(&node, &spec, &mut writer) {
            Ok(tap) => {
                taps.push((report.per_service.len(), tap));
                report.per_service.push((spec.name, 0));
            }
            Err(why) => report.skipped.push((spec.name, why)),
        }
    }
    on_ready(&report);

    let start = monotonic_ns();
    let deadline = opts
        .duration
        .map(|d| start.saturating_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)));
    let flush_ns = u64::try_from(opts.flush_every.as_nanos()).unwrap_or(u64::MAX);
    let mut last_flush = start;
    let mut last_progress = start;
    report.ended_by = loop {
        for (i, tap) in &mut taps {
            report.per_service[*i].1 += tap.drain(&mut writer, &mut report.receive_errors)?;
        }
        let now = monotonic_ns();
        if now.saturating_sub(last_flush) >= flush_ns {
            writer.flush()?;
            last_flush = now;
        }
        if now.saturating_sub(last_progress) >= 1_000_000_000 {
            on_progress(report.total());
            last_progress = now;
        }
        // With signal handling on, `wait` reports SIGINT/SIGTERM as an error.
        if node.wait(Duration::ZERO).is_err() {
            break "signal";
        }
        if stop.load(Ordering::Relaxed) {
            break "stop flag";
        }
        if deadline.is_some_and(|d| now >= d) {
            break "duration";
        }
        std::thread::sleep(opts.poll_interval);
    };
    // A last sweep: what arrived while we decided to stop is still recorded.
    for (i, tap) in &mut taps {
        report.per_service[*i].1 += tap.drain(&mut writer, &mut report.receive_errors)?;
    }
    writer.finish()?;
    Ok(report)
}
