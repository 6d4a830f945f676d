//! Start-up, the two threads and shutdown of `basepushd` (issue 5 item 1).
//!
//! Order: (the caller has parsed and validated the configuration) termination
//! handlers → dead-node clean-up → telemetry thread with its publishers → control
//! thread: input subscriptions, HAL port, control law, pre-sized loop state,
//! `mlockall`, CPU pin, SCHED_FIFO → first cycle (real time; in lockstep the first
//! cycle needs the simulator's first tick, so readiness comes once the ports are
//! open) → `READY=1`. Each real-time request the system refuses costs one warning.
//!
//! With `runtime.record` (`basepushd --record FILE`) the recording file is created
//! before either thread starts (a path that cannot be written is a start-up error),
//! and the telemetry thread writes every cycle's record into it; SIGTERM/SIGINT end
//! the loop, the telemetry thread drains the ring and closes the file.

use basepush_ipc_types::clock::monotonic_ns;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use basepush_hal::BaseCommand;
use basepush_ipc_types::{CommandMode, ControllerStatus, ServiceNames};
use ringbuf::HeapRb;
use ringbuf::traits::{Consumer, Split};

use super::clock::{Clock, LockstepClock, MonotonicClock, Wait};
use super::cycle::{CoreSettings, LoopCore, Verdict};
use super::monitor::{DeadlineCounters, TimingStats};
use super::ports::{self, HalSink, IoxInputs, IoxStatus, IoxTicks};
use super::telemetry::record::{RecorderStats, RunRecorder};
use super::telemetry::{Counters, Telemetry, TelemetryWorker};
use super::{CommandSink, ControlLaw, os};
use crate::config::Config;

/// What a finished run reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSummary {
    /// Runtime counters.
    pub counters: Counters,
    /// Deadline counters.
    pub deadline: DeadlineCounters,
    /// Final percentiles.
    pub stats: TimingStats,
    /// The last status published.
    pub final_status: Option<ControllerStatus>,
    /// What the recording got and lost (with `runtime.record`).
    pub recording: Option<RecorderStats>,
}

struct Shared {
    heartbeat: AtomicU64,
    ready: AtomicBool,
    control_done: AtomicBool,
}

enum AnyClock {
    Mono(MonotonicClock),
    Lockstep(LockstepClock<IoxTicks>),
}

impl Clock for AnyClock {
    fn next_tick(&mut self, stop: &AtomicBool) -> Wait {
        match self {
            Self::Mono(c) => c.next_tick(stop),
            Self::Lockstep(c) => c.next_tick(stop),
        }
    }
    fn has_deadlines(&self) -> bool {
        matches!(self, Self::Mono(_))
    }
}

fn notify(state: &[sd_notify::NotifyState]) {
    // Not under systemd (no NOTIFY_SOCKET) this is a no-op; a failing socket is
    // worth a warning but never stops the robot.
    if let Err(e) = sd_notify::notify(false, state) {
        tracing::warn!(error = %e, "sd_notify failed");
    }
}

/// Runs the daemon until SIGTERM/SIGINT; `make_law` builds the control law on the
/// control thread from the validated configuration.
pub fn run<L, F>(config: &Config, make_law: F) -> Result<RunSummary>
where
    L: ControlLaw,
    F: FnOnce(&Config) -> Result<L> + Send + 'static,
{
    os::install_termination_handlers().context("cannot install SIGTERM/SIGINT handlers")?;
    let names = ServiceNames::new(config.runtime.service_prefix.clone());

    let cleaned = basepush_ipc_types::ipc::cleanup_dead_nodes();
    if cleaned.removed + cleaned.failed > 0 {
        tracing::info!(
            removed = cleaned.removed,
            failed = cleaned.failed,
            "cleaned up after dead iceoryx2 nodes"
        );
    }

    let shared = Arc::new(Shared {
        heartbeat: AtomicU64::new(0),
        ready: AtomicBool::new(false),
        control_done: AtomicBool::new(false),
    });
    let recorder = match &config.runtime.record {
        Some(path) => {
            let r = RunRecorder::create(path, config, monotonic_ns())?;
            tracing::info!(file = %path.display(), "recording every cycle");
            Some(r)
        }
        None => None,
    };
    let ring = HeapRb::<Telemetry>::new(config.runtime.telemetry_capacity);
    let (mut tx, rx) = ring.split();

    let telemetry = start_telemetry(config, &names, &shared, recorder, rx)?;
    let control = {
        let config = config.clone();
        let shared = Arc::clone(&shared);
        thread::Builder::new()
            .name("basepushd-rt".into())
            .spawn(move || -> Result<()> {
                let result = control_thread(&config, &names, make_law, &mut tx, &shared);
                shared.control_done.store(true, Ordering::SeqCst);
                result
            })
            .context("cannot spawn the control thread")?
    };
    announce_when_ready(config, &shared, &control);
    let control_result = control
        .join()
        .map_err(|_| anyhow!("the control thread panicked"))?;
    notify(&[sd_notify::NotifyState::Stopping]);
    let summary = telemetry
        .join()
        .map_err(|_| anyhow!("the telemetry thread panicked"))??;
    control_result?;
    Ok(summary)
}

/// Starts the telemetry thread (status and plan publishers, the recorder, the
/// watchdog) and waits until its publishers are open.
fn start_telemetry(
    config: &Config,
    names: &ServiceNames,
    shared: &Arc<Shared>,
    recorder: Option<RunRecorder>,
    rx: ringbuf::HeapCons<Telemetry>,
) -> Result<thread::JoinHandle<Result<RunSummary>>> {
    let names = names.clone();
    let shared = Arc::clone(shared);
    let status_every_ns = (1e9 / config.runtime.status_rate_hz) as u64;
    let warn_ns = (config.runtime.warn_interval_s * 1e9) as u64;
    let idle = Duration::from_nanos((config.period_ns() / 4).clamp(200_000, 5_000_000));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<()>>();
    let handle = thread::Builder::new()
        .name("basepushd-telemetry".into())
        .spawn(move || -> Result<RunSummary> {
            let opened = ports::node("basepushd-telemetry")
                .and_then(|n| IoxStatus::open(&n, &names).map(|p| (n, p)));
            let (_node, pubs) = match opened {
                Ok(x) => {
                    let _ = ready_tx.send(Ok(()));
                    x
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(anyhow!("{e:#}")));
                    return Err(e);
                }
            };
            let sinks = TelemetrySinks {
                pubs,
                recorder,
                publish_errors: 0,
                last_status: None,
            };
            telemetry_loop(rx, sinks, shared, status_every_ns, warn_ns, idle)
        })
        .context("cannot spawn the telemetry thread")?;
    ready_rx
        .recv()
        .context("the telemetry thread died during start-up")??;
    Ok(handle)
}

/// Tells systemd (and the log) that the daemon is ready once the control thread
/// runs; returns early, silently, when the control thread ended before that.
fn announce_when_ready<T>(config: &Config, shared: &Shared, control: &thread::JoinHandle<T>) {
    while !shared.ready.load(Ordering::SeqCst) && !control.is_finished() {
        thread::sleep(Duration::from_millis(1));
    }
    if shared.ready.load(Ordering::SeqCst) {
        notify(&[
            sd_notify::NotifyState::Ready,
            sd_notify::NotifyState::Status("controlling"),
        ]);
        tracing::info!(
            period_s = config.runtime.period_s,
            lockstep = config.runtime.lockstep,
            hal = config.runtime.hal.as_str(),
            prefix = %config.runtime.service_prefix,
            "basepushd ready"
        );
    }
}

fn control_thread<L, F>(
    config: &Config,
    names: &ServiceNames,
    make_law: F,
    tx: &mut ringbuf::HeapProd<Telemetry>,
    shared: &Shared,
) -> Result<()>
where
    L: ControlLaw,
    F: FnOnce(&Config) -> Result<L>,
{
    let node = ports::node("basepushd-rt")?;
    let mut inputs = IoxInputs::open(&node, names, config.runtime.robot_pose_source)?;
    let mut sink = HalSink::open(config)?;
    let mut clock = if config.runtime.lockstep {
        AnyClock::Lockstep(LockstepClock::new(
            IoxTicks::open(&node, names)?,
            (config.runtime.lockstep_poll_s * 1e9) as u64,
            500_000_000,
        ))
    } else {
        AnyClock::Mono(MonotonicClock::new(config.period_ns()))
    };
    let law = make_law(config).context("cannot build the control law")?;
    let mut core = LoopCore::new(CoreSettings::from_config(config), law);

    if config.runtime.mlockall {
        match os::lock_memory() {
            Ok(()) => tracing::info!("memory locked (mlockall)"),
            Err(e) => tracing::warn!("{e}; running with pageable memory"),
        }
    }
    if config.runtime.cpu >= 0 {
        match os::pin_current_thread(config.runtime.cpu as usize) {
            Ok(()) => tracing::info!(cpu = config.runtime.cpu, "control thread pinned"),
            Err(e) => tracing::warn!("{e}; the control thread runs unpinned"),
        }
    }
    if config.runtime.priority > 0 {
        match os::set_fifo_priority(config.runtime.priority) {
            Ok(()) => tracing::info!(priority = config.runtime.priority, "SCHED_FIFO set"),
            Err(e) => tracing::warn!("{e}; the control thread runs under SCHED_OTHER"),
        }
    }
    if !clock.has_deadlines() {
        shared.ready.store(true, Ordering::SeqCst);
    }

    // From here on: no allocation, no lock, no log, no blocking but the clock.
    let stop = os::termination_flag();
    let mut last_seq = None;
    loop {
        match clock.next_tick(stop) {
            Wait::Tick(t) => {
                let shutdown = stop.load(Ordering::Relaxed);
                let verdict = core.cycle(&t, &mut inputs, &mut sink, tx, shutdown, true);
                last_seq = Some(t.seq);
                shared.heartbeat.fetch_add(1, Ordering::Relaxed);
                shared.ready.store(true, Ordering::Release);
                if verdict == Verdict::ShutdownComplete {
                    break;
                }
            }
            Wait::Stopped => {
                // Lockstep without further ticks: one last unsolicited stop.
                let cmd = BaseCommand {
                    stamp_ns: 0,
                    seq: last_seq.map_or(0, |s| s + 1),
                    v: 0.0,
                    omega: 0.0,
                    mode: CommandMode::Stop,
                };
                let _ = sink.send(&cmd);
                break;
            }
        }
    }
    Ok(())
}

/// Where the telemetry thread sends what the control thread produced.
struct TelemetrySinks {
    pubs: IoxStatus,
    recorder: Option<RunRecorder>,
    publish_errors: u64,
    last_status: Option<ControllerStatus>,
}

impl TelemetrySinks {
    /// Records one cycle and publishes the status and plan the worker made of it.
    fn forward(&mut self, worker: &mut TelemetryWorker, rec: &Telemetry) {
        let now = monotonic_ns();
        let out = worker.handle(rec, now);
        if let Some(r) = self.recorder.as_mut() {
            r.cycle(rec);
        }
        if let Some(s) = out.status {
            if self.pubs.status.send_copy(s).is_err() {
                self.publish_errors += 1;
            }
            if let Some(r) = self.recorder.as_mut() {
                r.status(now, &s);
            }
            self.last_status = Some(s);
        }
        if let Some(p) = out.plan {
            if self.pubs.plan.send_copy(p).is_err() {
                self.publish_errors += 1;
            }
            if let Some(r) = self.recorder.as_mut() {
                r.plan(now, &p);
            }
        }
    }
}

/// systemd's watchdog, fed only while the control loop advances.
struct Watchdog {
    enabled: bool,
    every_ns: u64,
    last_ns: u64,
    last_beat: u64,
}

impl Watchdog {
    fn from_env() -> Self {
        let mut usec = 0u64;
        let enabled = sd_notify::watchdog_enabled(false, &mut usec);
        Self {
            enabled,
            every_ns: usec * 1000 / 2,
            last_ns: monotonic_ns(),
            last_beat: 0,
        }
    }

    fn poll(&mut self, shared: &Shared) {
        let now = monotonic_ns();
        if self.enabled && now.saturating_sub(self.last_ns) >= self.every_ns {
            let beat = shared.heartbeat.load(Ordering::Relaxed);
            // Only a loop that advanced since the last check is healthy.
            if beat != self.last_beat {
                notify(&[sd_notify::NotifyState::Watchdog]);
                self.last_beat = beat;
            }
            self.last_ns = now;
        }
    }
}

fn telemetry_loop(
    mut rx: ringbuf::HeapCons<Telemetry>,
    mut sinks: TelemetrySinks,
    shared: Arc<Shared>,
    status_every_ns: u64,
    warn_ns: u64,
    idle: Duration,
) -> Result<RunSummary> {
    let mut worker = TelemetryWorker::new(status_every_ns, warn_ns);
    let mut watchdog = Watchdog::from_env();
    loop {
        let done = shared.control_done.load(Ordering::SeqCst);
        let mut any = false;
        while let Some(rec) = rx.try_pop() {
            any = true;
            sinks.forward(&mut worker, &rec);
        }
        watchdog.poll(&shared);
        if done && !any {
            break;
        }
        if !any {
            thread::sleep(idle);
        }
    }
    Ok(finish_telemetry(&mut worker, sinks))
}

/// After the control thread ended: the final status, the recording's end, the
/// summary.
fn finish_telemetry(worker: &mut TelemetryWorker, sinks: TelemetrySinks) -> RunSummary {
    let TelemetrySinks {
        pubs,
        recorder,
        publish_errors,
        last_status,
    } = sinks;
    if publish_errors > 0 {
        tracing::warn!(
            publish_errors,
            "some status/plan samples could not be published"
        );
    }
    let Some(latest) = worker.latest().copied() else {
        return RunSummary {
            recording: recorder.map(RunRecorder::finish),
            ..RunSummary::default()
        };
    };
    let final_status = worker.status_of(&latest);
    if pubs.status.send_copy(final_status).is_err() {
        tracing::warn!("the final status could not be published");
    }
    let recording = recorder.map(|mut r| {
        r.status(monotonic_ns(), &final_status);
        r.finish()
    });
    let last_status = Some(final_status).or(last_status);
    let stats = worker.stats();
    tracing::info!(
        cycles = latest.counters.cycles,
        deadline_misses = latest.deadline.deadline_misses(),
        missed_periods = latest.deadline.missed_cycles,
        overruns = latest.deadline.overruns,
        fallbacks = latest.deadline.fallbacks,
        rejected_inputs = latest.counters.rejected_inputs,
        "basepushd stopped"
    );
    RunSummary {
        counters: latest.counters,
        deadline: latest.deadline,
        stats,
        final_status: last_status,
        recording,
    }
}
