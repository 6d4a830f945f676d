//! The loop body: one control cycle, from the newest samples to the command written
//! through the HAL and the telemetry record handed to the non-real-time thread.
//!
//! Everything here runs on the real-time thread after start-up: no allocation, no
//! lock, no log, no blocking call. [`LoopCore`] owns all its state up front.

use basepush_hal::BaseCommand;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::{
    CommandMode, ObjectState, PushGoal, RobotState, SafeStopReason, SeqGuard, StampCheck,
    TaskState, Validate, ValidationError,
};
use ringbuf::traits::Producer;

use super::clock::Tick;
use super::monitor::DeadlineMonitor;
use super::telemetry::{Counters, InputStream, MAX_REJECTIONS, Rejection, Telemetry};
use super::{CommandSink, ControlLaw, Inputs, Origin, Sample};
use crate::config::Config;
use crate::controller::{CycleInput, CycleOutput};
use crate::safe_stop::{Hazards, more_urgent};

/// The numbers the loop body needs, taken from the [`Config`] once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreSettings {
    /// Control period, ns.
    pub period_ns: u64,
    /// Robot-state stale age, ns.
    pub stale_robot_ns: u64,
    /// Object-state stale age, ns.
    pub stale_object_ns: u64,
    /// Allowed lead of a stamp over the daemon's clock, ns.
    pub max_future_ns: u64,
    /// Content limits of the validation.
    pub limits: basepush_ipc_types::InputBounds,
    /// Linear acceleration limit for stop ramps, m/s².
    pub a_max: f64,
    /// Angular acceleration limit for stop ramps, rad/s².
    pub alpha_max: f64,
    /// Time kept free after the control law, ns.
    pub compute_margin_ns: u64,
    /// Every how many cycles the percentiles are attached to the telemetry.
    pub stats_every: u64,
}

impl CoreSettings {
    /// The settings of a validated configuration.
    pub fn from_config(c: &Config) -> Self {
        let period_ns = c.period_ns();
        let status_period_ns = (1e9 / c.runtime.status_rate_hz) as u64;
        Self {
            period_ns,
            stale_robot_ns: c.stale_robot_ns(),
            stale_object_ns: c.stale_object_ns(),
            max_future_ns: (c.validation.max_future_s * 1e9) as u64,
            limits: c.validation.bounds(),
            a_max: c.base.a_max,
            alpha_max: c.base.alpha_max,
            compute_margin_ns: (c.runtime.compute_margin_s * 1e9) as u64,
            stats_every: (status_period_ns / period_ns.max(1)).max(1),
        }
    }
}

/// What the loop should do after a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Keep cycling.
    Continue,
    /// Shutdown was requested and the base has been commanded to rest: exit.
    ShutdownComplete,
}

/// Publishers whose sequence numbers one stream tracks: as many as an input service
/// admits, so that a publisher never seen before means one of them has left.
const PUBLISHER_SLOTS: usize = basepush_ipc_types::ipc::MAX_PUBLISHERS;

/// The sequence guard of one publisher of a stream.
#[derive(Debug, Clone, Copy)]
struct PublisherSlot {
    origin: Origin,
    guard: SeqGuard,
    /// Cycle time of its last sample (accepted or not), ns: the slot of the
    /// longest-silent publisher is the one a new publisher takes over.
    heard_ns: u64,
}

/// One input stream's validation state: a sequence guard per publisher, and the
/// newest valid sample of any of them (kept until it goes stale).
#[derive(Debug, Clone, Copy)]
struct Stream<T> {
    publishers: [Option<PublisherSlot>; PUBLISHER_SLOTS],
    latest: Option<T>,
    last_stamp_ns: u64,
}

impl<T> Default for Stream<T> {
    fn default() -> Self {
        Self {
            publishers: [None; PUBLISHER_SLOTS],
            latest: None,
            last_stamp_ns: 0,
        }
    }
}

impl<T: Validate + Copy> Stream<T> {
    fn is_stale(&self, now_ns: u64, max_age_ns: u64) -> bool {
        self.latest.is_none() || now_ns.saturating_sub(self.last_stamp_ns) > max_age_ns
    }

    /// The slot of `origin`: its own, else a free one, else the longest-silent
    /// publisher's (which must have left: the service admits no more publishers
    /// than there are slots). A new slot starts with a fresh guard.
    fn slot(&mut self, origin: Origin, now_ns: u64) -> &mut PublisherSlot {
        let p = &self.publishers;
        let heard = |i: &usize| p[*i].map_or(0, |p| p.heard_ns);
        let i = p
            .iter()
            .position(|p| p.is_some_and(|p| p.origin == origin))
            .or_else(|| p.iter().position(Option::is_none))
            .unwrap_or_else(|| (0..PUBLISHER_SLOTS).min_by_key(heard).unwrap_or(0));
        let slot = self.publishers[i]
            .filter(|p| p.origin == origin)
            .unwrap_or(PublisherSlot {
                origin,
                guard: SeqGuard::new(),
                heard_ns: now_ns,
            });
        self.publishers[i].insert(PublisherSlot {
            heard_ns: now_ns,
            ..slot
        })
    }

    /// Validates and, on success, keeps the sample. Sequence numbers are checked
    /// per publisher. A publisher whose numbers went backwards (restarted in place,
    /// without a new iceoryx2 port) is accepted again once the stream has gone
    /// stale, so it is picked up without a daemon restart, while a replayed old
    /// sample on a live stream is still rejected.
    fn offer(
        &mut self,
        origin: Origin,
        s: T,
        limits: &basepush_ipc_types::InputBounds,
        stamps: &StampCheck,
        stale_age_ns: u64,
    ) -> Result<(), ValidationError> {
        let stale = self.is_stale(stamps.now_ns, stale_age_ns);
        let guard = &mut self.slot(origin, stamps.now_ns).guard;
        let r = match s.validate_all(limits, stamps, guard) {
            Err(ValidationError::SeqNotIncreasing { .. }) if stale => {
                guard.reset();
                s.validate_all(limits, stamps, guard)
            }
            other => other,
        };
        if r.is_ok() {
            self.latest = Some(s);
            self.last_stamp_ns = s.stamp_ns();
        }
        r
    }
}

/// Moves `x` towards 0 by at most `step`; within rounding of `step` it snaps to 0
/// so that a ramp of whole steps ends exactly at rest.
fn toward_zero(x: f64, step: f64) -> f64 {
    if !x.is_finite() || x.abs() <= step * (1.0 + 1e-9) {
        0.0
    } else if x > step {
        x - step
    } else if x < -step {
        x + step
    } else {
        0.0
    }
}

/// The state of the control loop and its body, generic over the control law.
pub struct LoopCore<L> {
    settings: CoreSettings,
    law: L,
    input: CycleInput,
    out: CycleOutput,
    robot: Stream<RobotState>,
    object: Stream<ObjectState>,
    goal: Stream<PushGoal>,
    monitor: DeadlineMonitor,
    counters: Counters,
    /// Body velocity of the last command sent (for stop ramps and the fallback).
    last_v: f64,
    last_omega: f64,
    hal_fault: bool,
    /// The goal the newest cancel dropped (0: the newest request was a goal).
    cancelled_goal_id: u64,
    record: Telemetry,
}

impl<L: ControlLaw> LoopCore<L> {
    /// Allocates everything the loop will ever need.
    pub fn new(settings: CoreSettings, law: L) -> Self {
        Self {
            settings,
            law,
            input: CycleInput::default(),
            out: CycleOutput::default(),
            robot: Stream::default(),
            object: Stream::default(),
            goal: Stream::default(),
            monitor: DeadlineMonitor::new(),
            counters: Counters::default(),
            last_v: 0.0,
            last_omega: 0.0,
            hal_fault: false,
            cancelled_goal_id: 0,
            record: Telemetry::default(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &CoreSettings {
        &self.settings
    }

    /// The control law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The control law, mutably (between cycles).
    pub fn law_mut(&mut self) -> &mut L {
        &mut self.law
    }

    /// The counters since start.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The deadline monitor.
    pub fn monitor(&self) -> &DeadlineMonitor {
        &self.monitor
    }

    fn note_rejection(&mut self, stream: InputStream, error: ValidationError) {
        let c = &mut self.counters;
        c.rejected_inputs += 1;
        match stream {
            InputStream::Robot => c.rejected_robot += 1,
            InputStream::Object => c.rejected_object += 1,
            InputStream::Goal => c.rejected_goal += 1,
        }
        match error {
            ValidationError::MarkedInvalid => c.rejected_marked_invalid += 1,
            ValidationError::TooOld { .. } | ValidationError::FromTheFuture { .. } => {
                c.rejected_stamp += 1
            }
            // (the daemon keys guards by publisher and never follows only one)
            ValidationError::SeqNotIncreasing { .. } | ValidationError::OtherPublisher { .. } => {
                c.rejected_seq += 1
            }
            ValidationError::NonFinite { .. }
            | ValidationError::OutOfRange { .. }
            | ValidationError::UnknownCode { .. } => c.rejected_content += 1,
        }
        let n = self.record.rejections_this_cycle as usize;
        if n < MAX_REJECTIONS {
            self.record.rejections[n] = Some(Rejection { stream, error });
        }
        self.record.rejections_this_cycle = self.record.rejections_this_cycle.saturating_add(1);
    }

    fn offer(&mut self, origin: Origin, sample: Sample) {
        let s = &self.settings;
        let limits = s.limits;
        let check = |max_age_ns| StampCheck {
            now_ns: self.input.now_ns,
            max_age_ns,
            max_future_ns: s.max_future_ns,
        };
        let (stream, r) = match sample {
            Sample::Robot(x) => {
                let c = check(s.stale_robot_ns);
                (
                    InputStream::Robot,
                    self.robot.offer(origin, x, &limits, &c, s.stale_robot_ns),
                )
            }
            Sample::Object(x) => {
                let c = check(s.stale_object_ns);
                (
                    InputStream::Object,
                    self.object.offer(origin, x, &limits, &c, s.stale_object_ns),
                )
            }
            // A goal is a latched request, valid however long ago it was issued.
            Sample::Goal(x) => {
                let c = check(u64::MAX);
                let before = self.active_goal();
                let r = self.goal.offer(origin, x, &limits, &c, u64::MAX);
                if r.is_ok() {
                    if !x.is_cancel() {
                        self.cancelled_goal_id = 0;
                    } else if let Some(g) = before {
                        self.cancelled_goal_id = g.id;
                    }
                }
                (InputStream::Goal, r)
            }
        };
        if let Err(e) = r {
            self.note_rejection(stream, e);
        }
    }

    /// The goal being worked on: the newest accepted goal request unless it was a
    /// cancel. (The cancel stays the stream's newest sample, so that its
    /// publisher's sequence numbers keep being checked.)
    fn active_goal(&self) -> Option<PushGoal> {
        self.goal.latest.filter(|g| !g.is_cancel())
    }

    /// The command to send when the runtime itself must stop the base: one period of
    /// deceleration within the base's limits from the last command.
    fn ramp_down(&self) -> (f64, f64) {
        let dt = self.settings.period_ns as f64 * 1e-9;
        (
            toward_zero(self.last_v, self.settings.a_max * dt),
            toward_zero(self.last_omega, self.settings.alpha_max * dt),
        )
    }

    /// Runs one cycle. `shutdown` asks for a stop within the base's limits;
    /// `send` false runs the body without writing a command (the start-up warm-up).
    pub fn cycle<I, S, P>(
        &mut self,
        tick: &Tick,
        inputs: &mut I,
        sink: &mut S,
        tx: &mut P,
        shutdown: bool,
        send: bool,
    ) -> Verdict
    where
        I: Inputs + ?Sized,
        S: CommandSink + ?Sized,
        P: Producer<Item = Telemetry>,
    {
        self.record.rejections = [None; MAX_REJECTIONS];
        self.record.rejections_this_cycle = 0;
        self.record.hal_error = None;
        self.input.now_ns = tick.now_ns;
        self.monitor.record_lateness(tick.lateness_ns);
        self.monitor.counters.missed_cycles += tick.missed;

        inputs.drain(&mut |o, s| self.offer(o, s));
        self.record.read_mono_ns = monotonic_ns();

        let findings = self.run_law(tick, sink, shutdown);
        let (command, fallback) = self.command(tick, &findings);
        if send {
            self.send(sink, &command);
        }
        self.counters.receive_errors = inputs.receive_errors() + sink.feedback_errors();
        self.counters.clamped_commands = sink.clamped_commands();
        let timing = self.account(tick, fallback);
        self.counters.cycles += 1;
        self.write_record(tick, &findings, &command, send, fallback, timing);
        let stopped = command.v == 0.0 && command.omega == 0.0;
        self.record.last = shutdown && stopped && send;
        if tx.try_push(self.record).is_err() {
            self.counters.telemetry_dropped += 1;
        }
        if shutdown && stopped && send {
            Verdict::ShutdownComplete
        } else {
            Verdict::Continue
        }
    }

    /// Builds the law's input from the streams' state and runs the law; returns what
    /// the runtime found on its own (staleness, HAL fault, shutdown, lateness).
    fn run_law<S: CommandSink + ?Sized>(
        &mut self,
        tick: &Tick,
        sink: &mut S,
        shutdown: bool,
    ) -> Findings {
        let now = tick.now_ns;
        let st = self.settings;
        let robot_stale = self.robot.is_stale(now, st.stale_robot_ns);
        let object_stale = self.object.is_stale(now, st.stale_object_ns);
        let hal_fault = self.hal_fault || !sink.healthy(now);
        let solve_budget_ns = tick.deadline_mono_ns.map(|d| {
            d.saturating_sub(st.compute_margin_ns)
                .saturating_sub(monotonic_ns())
        });
        self.input = CycleInput {
            now_ns: now,
            robot: self.robot.latest,
            object: self.object.latest,
            goal: self.active_goal(),
            robot_stale,
            object_stale,
            hal_fault,
            rejected_input: self.record.rejections_this_cycle > 0,
            shutdown,
            solve_budget_ns,
            solve_stops: None,
        };
        self.law.cycle(&self.input, &mut self.out);
        let after_law = monotonic_ns();

        // The runtime's own safe stop, whatever the control law says: the base must
        // stop on stale input, a HAL fault or shutdown even if the law misbehaves.
        let override_reason = Hazards {
            shutdown,
            hal_fault,
            robot_stale,
            object_stale,
            solver_failure: !(self.out.v.is_finite() && self.out.omega.is_finite()),
        }
        .reason();
        let late = tick
            .deadline_mono_ns
            .is_some_and(|d| after_law.saturating_add(st.compute_margin_ns) > d);
        Findings {
            robot_stale,
            object_stale,
            hal_fault,
            override_reason,
            late,
        }
    }

    /// The command to send, and whether it is the late-answer fallback: the runtime's
    /// own stop when it found a hazard, a gentle brake when the law answered late,
    /// else the law's command.
    fn command(&self, tick: &Tick, f: &Findings) -> (BaseCommand, bool) {
        let (v, omega, mode, fallback) = if f.override_reason != SafeStopReason::None {
            let (v, w) = self.ramp_down();
            (v, w, CommandMode::Stop, false)
        } else if f.late {
            // The law's answer is for a state the base has left; brake gently
            // from the last command instead of sending it late.
            let (v, w) = self.ramp_down();
            (v, w, CommandMode::Drive, true)
        } else {
            (self.out.v, self.out.omega, self.out.mode.0, false)
        };
        let command = BaseCommand {
            stamp_ns: tick.now_ns,
            seq: tick.seq,
            v,
            omega,
            mode,
        };
        (command, fallback)
    }

    /// Writes `command` to the HAL; a failure is counted and makes the HAL faulty
    /// until a write succeeds.
    fn send<S: CommandSink + ?Sized>(&mut self, sink: &mut S, command: &BaseCommand) {
        // The ramp follows what was commanded even when the write failed, so
        // that a stop completes however the HAL behaves.
        self.last_v = command.v;
        self.last_omega = command.omega;
        match sink.send(command) {
            Ok(()) => self.hal_fault = false,
            Err(e) => {
                self.hal_fault = true;
                self.counters.hal_errors += 1;
                self.record.hal_error = Some(e.0);
            }
        }
    }

    /// Counts the cycle's fallback, solve time, overrun and compute time.
    fn account(&mut self, tick: &Tick, fallback: bool) -> CycleTiming {
        if fallback {
            self.monitor.counters.fallbacks += 1;
        }
        if self.out.solve_ns > 0 {
            self.monitor.record_solve(self.out.solve_ns);
        }
        let done = monotonic_ns();
        let overrun = tick.deadline_mono_ns.is_some_and(|d| done > d);
        if overrun {
            self.monitor.counters.overruns += 1;
        }
        let compute_ns = done.saturating_sub(tick.wake_mono_ns);
        self.monitor.record_compute(compute_ns);
        CycleTiming {
            done_mono_ns: done,
            compute_ns,
            overrun,
        }
    }

    /// Fills the cycle's telemetry record (all but `last`).
    fn write_record(
        &mut self,
        tick: &Tick,
        f: &Findings,
        command: &BaseCommand,
        send: bool,
        fallback: bool,
        timing: CycleTiming,
    ) {
        let st = self.settings;
        let r = &mut self.record;
        r.cycle = self.counters.cycles;
        r.tick = *tick;
        r.command_mono_ns = timing.done_mono_ns;
        r.input = self.input;
        r.output = self.out;
        r.command = *command;
        r.sent = send;
        r.v = command.v;
        r.omega = command.omega;
        r.goal_id = self.input.goal.map_or(0, |g| g.id);
        r.cancelled_goal_id = self.cancelled_goal_id;
        r.compute_ns = timing.compute_ns;
        r.robot_stale = f.robot_stale;
        r.object_stale = f.object_stale;
        r.hal_fault = f.hal_fault;
        r.override_reason = f.override_reason;
        r.fallback = fallback;
        r.overrun = timing.overrun;
        r.deadline = self.monitor.counters;
        r.counters = self.counters;
        r.stats = if self.input.shutdown
            || self.counters.cycles % st.stats_every == 1
            || st.stats_every == 1
        {
            Some(self.monitor.stats())
        } else {
            None
        };
    }
}

/// What the runtime found in a cycle on its own, before choosing the command.
#[derive(Debug, Clone, Copy)]
struct Findings {
    robot_stale: bool,
    object_stale: bool,
    hal_fault: bool,
    /// The runtime's own safe stop ([`SafeStopReason::None`] when there is none).
    override_reason: SafeStopReason,
    /// The law answered too close to the deadline.
    late: bool,
}

/// When a cycle's command was done and what it cost.
#[derive(Debug, Clone, Copy)]
struct CycleTiming {
    done_mono_ns: u64,
    compute_ns: u64,
    overrun: bool,
}

/// The task state and safe-stop reason a status should show for a record: the
/// controller's, unless the runtime overrode it with its own safe stop; when both
/// stopped, the reason that wins by [`crate::safe_stop::PRECEDENCE`].
pub fn reported_task(t: &Telemetry) -> (TaskState, SafeStopReason) {
    let task = t.output.task.0;
    let law = t.output.safe_stop_reason.0;
    let reason = more_urgent(law, t.override_reason);
    if t.override_reason == SafeStopReason::None || law != SafeStopReason::None {
        return (task, reason);
    }
    match task {
        // a goal-less or finished task is not interrupted by a stale stream: it
        // shows its state and why the base is held
        TaskState::Idle | TaskState::Done if reason != SafeStopReason::Shutdown => (task, reason),
        _ => (TaskState::SafeStop, reason),
    }
}
