//! Telemetry: the fixed-size record the real-time thread pushes into the SPSC ring
//! every cycle, and the non-real-time side that turns records into
//! ControllerStatus and Plan samples and throttled log lines, and (with
//! `basepushd --record`) into a recording ([`record`]).

pub mod record;

use basepush_hal::BaseCommand;
use basepush_ipc_types::{CommandMode, ControllerStatus, Plan, SafeStopReason, ValidationError};

use super::clock::Tick;
use super::cycle::reported_task;
use super::monitor::{DeadlineCounters, TimingStats};
use crate::controller::{CycleInput, CycleOutput};

/// Rejections kept per record; further ones in the same cycle are only counted.
pub const MAX_REJECTIONS: usize = 4;

/// Which input stream a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputStream {
    /// RobotState.
    Robot,
    /// ObjectState.
    Object,
    /// PushGoal.
    Goal,
}

impl InputStream {
    /// Name for logs.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Robot => "robot_state",
            Self::Object => "object_state",
            Self::Goal => "push_goal",
        }
    }
}

/// One rejected sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejection {
    /// Its stream.
    pub stream: InputStream,
    /// Why.
    pub error: ValidationError,
}

/// Runtime counters since start (deadline counters live in [`DeadlineCounters`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Cycles run (the warm-up cycle included).
    pub cycles: u64,
    /// Input samples rejected by validation (every stream, every cause). A
    /// rejected sample is dropped and counted; it never stops the base by itself.
    pub rejected_inputs: u64,
    /// Of those, RobotState samples.
    pub rejected_robot: u64,
    /// Of those, ObjectState samples.
    pub rejected_object: u64,
    /// Of those, PushGoal samples.
    pub rejected_goal: u64,
    /// Of those, object states their tracker marked invalid (`valid != 1`).
    pub rejected_marked_invalid: u64,
    /// Of those, samples stamped too old or too far in the future.
    pub rejected_stamp: u64,
    /// Of those, samples whose sequence number did not increase.
    pub rejected_seq: u64,
    /// Of those, samples with a non-finite, out-of-range or unknown-code field.
    pub rejected_content: u64,
    /// Commands the HAL refused or could not publish.
    pub hal_errors: u64,
    /// Receive calls that failed on the input services or the HAL's feedback (the
    /// stream then goes stale, which the task reports as a safe stop).
    pub receive_errors: u64,
    /// Commands the HAL's limiter changed (velocity or acceleration limits).
    pub clamped_commands: u64,
    /// Records lost because the ring was full.
    pub telemetry_dropped: u64,
}

/// What one cycle tells the non-real-time thread. `Copy` and fixed-size: pushing it
/// into the ring is a memcpy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Cycle number since start, from 1.
    pub cycle: u64,
    /// The cycle's tick.
    pub tick: Tick,
    /// `CLOCK_MONOTONIC` once the cycle's inputs were read and validated, ns.
    pub read_mono_ns: u64,
    /// `CLOCK_MONOTONIC` once the command was written, ns.
    pub command_mono_ns: u64,
    /// What the control law was given (what a replay feeds it again).
    pub input: CycleInput,
    /// What the control law returned.
    pub output: CycleOutput,
    /// The command written (or, in the warm-up, that would have been).
    pub command: BaseCommand,
    /// Whether the command was written.
    pub sent: bool,
    /// Body velocity of the command, m/s.
    pub v: f64,
    /// Yaw rate of the command, rad/s.
    pub omega: f64,
    /// Id of the goal being worked on, 0 for none.
    pub goal_id: u64,
    /// Id of the goal the newest cancel dropped, 0 when the newest request was a goal.
    pub cancelled_goal_id: u64,
    /// Wake-up to telemetry push, ns.
    pub compute_ns: u64,
    /// The robot state was stale.
    pub robot_stale: bool,
    /// The object state was stale.
    pub object_stale: bool,
    /// The HAL reported a fault.
    pub hal_fault: bool,
    /// The HAL's message when this cycle's write failed.
    pub hal_error: Option<&'static str>,
    /// Why the runtime overrode the law with its own stop ramp (None: it did not).
    pub override_reason: SafeStopReason,
    /// The fallback command was sent because the law ran past the deadline.
    pub fallback: bool,
    /// The command went out after the deadline.
    pub overrun: bool,
    /// Deadline counters since start.
    pub deadline: DeadlineCounters,
    /// Runtime counters since start.
    pub counters: Counters,
    /// The first rejections of this cycle.
    pub rejections: [Option<Rejection>; MAX_REJECTIONS],
    /// How many samples were rejected this cycle.
    pub rejections_this_cycle: u32,
    /// Percentiles, attached every `stats_every` cycles.
    pub stats: Option<TimingStats>,
    /// The final record of a shutdown: the base has been commanded to rest.
    pub last: bool,
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            cycle: 0,
            tick: Tick::default(),
            read_mono_ns: 0,
            command_mono_ns: 0,
            input: CycleInput::default(),
            output: CycleOutput::default(),
            command: BaseCommand {
                stamp_ns: 0,
                seq: 0,
                v: 0.0,
                omega: 0.0,
                mode: CommandMode::Stop,
            },
            sent: false,
            v: 0.0,
            omega: 0.0,
            goal_id: 0,
            cancelled_goal_id: 0,
            compute_ns: 0,
            robot_stale: false,
            object_stale: false,
            hal_fault: false,
            hal_error: None,
            override_reason: SafeStopReason::None,
            fallback: false,
            overrun: false,
            deadline: DeadlineCounters::default(),
            counters: Counters::default(),
            rejections: [None; MAX_REJECTIONS],
            rejections_this_cycle: 0,
            stats: None,
            last: false,
        }
    }
}

/// Keeps the same kind of warning from flooding the log.
#[derive(Debug, Clone, Copy)]
pub struct Throttle {
    interval_ns: u64,
    last_ns: Option<u64>,
    suppressed: u64,
}

impl Throttle {
    /// At most one warning per `interval_ns`.
    pub fn new(interval_ns: u64) -> Self {
        Self {
            interval_ns,
            last_ns: None,
            suppressed: 0,
        }
    }

    /// Whether to emit now; if so, also how many were suppressed since the last one.
    pub fn allow(&mut self, now_ns: u64) -> Option<u64> {
        match self.last_ns {
            Some(t) if now_ns.saturating_sub(t) < self.interval_ns => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last_ns = Some(now_ns);
                let n = self.suppressed;
                self.suppressed = 0;
                Some(n)
            }
        }
    }
}

/// The non-real-time side: builds status and plan samples from records and logs
/// what deserves it, throttled.
#[derive(Debug)]
pub struct TelemetryWorker {
    status_every_ns: u64,
    last_status_ns: Option<u64>,
    status_seq: u64,
    plan_seq: u64,
    stats: TimingStats,
    latest: Option<Telemetry>,
    overrun_warn: Throttle,
    reject_warn: Throttle,
    hal_warn: Throttle,
    drop_warn: Throttle,
    last_override: SafeStopReason,
    last_dropped: u64,
}

/// What the worker wants published after a record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outgoing {
    /// A status sample, when one is due.
    pub status: Option<ControllerStatus>,
    /// A plan sample, when the law produced one this cycle.
    pub plan: Option<Plan>,
}

impl TelemetryWorker {
    /// A worker that publishes status every `status_every_ns` (on the record clock)
    /// and warns at most once per `warn_interval_ns` per kind.
    pub fn new(status_every_ns: u64, warn_interval_ns: u64) -> Self {
        Self {
            status_every_ns,
            last_status_ns: None,
            status_seq: 0,
            plan_seq: 0,
            stats: TimingStats::default(),
            latest: None,
            overrun_warn: Throttle::new(warn_interval_ns),
            reject_warn: Throttle::new(warn_interval_ns),
            hal_warn: Throttle::new(warn_interval_ns),
            drop_warn: Throttle::new(warn_interval_ns),
            last_override: SafeStopReason::None,
            last_dropped: 0,
        }
    }

    /// The newest percentiles seen.
    pub fn stats(&self) -> TimingStats {
        self.stats
    }

    /// The newest record seen.
    pub fn latest(&self) -> Option<&Telemetry> {
        self.latest.as_ref()
    }

    /// The status a record stands for (with the newest percentiles seen).
    pub fn status_of(&mut self, t: &Telemetry) -> ControllerStatus {
        self.status_seq += 1;
        let (task, reason) = reported_task(t);
        ControllerStatus {
            stamp_ns: t.tick.now_ns,
            seq: self.status_seq,
            cycle: t.cycle,
            goal_id: t.goal_id,
            cancelled_goal_id: t.cancelled_goal_id,
            task_state: task.code(),
            contact_state: t.output.contact.0.code(),
            safe_stop_reason: reason.code(),
            qp_iterations: t.output.qp_iterations,
            last_solve_ns: t.output.solve_ns,
            deadline_misses: t.deadline.deadline_misses(),
            rejected_inputs: t.counters.rejected_inputs,
            rejected_robot: t.counters.rejected_robot,
            rejected_object: t.counters.rejected_object,
            rejected_goal: t.counters.rejected_goal,
            rejected_marked_invalid: t.counters.rejected_marked_invalid,
            rejected_stamp: t.counters.rejected_stamp,
            rejected_seq: t.counters.rejected_seq,
            rejected_content: t.counters.rejected_content,
            contact_losses: t.output.contact_losses,
            receive_errors: t.counters.receive_errors,
            hal_errors: t.counters.hal_errors,
            clamped_commands: t.counters.clamped_commands,
            cost: t.output.cost,
            distance_to_goal: t.output.distance_to_goal,
            yaw_error: t.output.yaw_error,
            lateness: self.stats.lateness,
            compute: self.stats.compute,
            solve: self.stats.solve,
        }
    }

    /// Handles one record: logs, and says what to publish. `wall_ns` is the
    /// monotonic time used for throttling (independent of lockstep time).
    pub fn handle(&mut self, t: &Telemetry, wall_ns: u64) -> Outgoing {
        if let Some(s) = t.stats {
            self.stats = s;
        }
        self.latest = Some(*t);
        self.log(t, wall_ns);
        let due = t.last
            || self
                .last_status_ns
                .is_none_or(|l| t.tick.now_ns.saturating_sub(l) >= self.status_every_ns);
        let status = if due {
            self.last_status_ns = Some(t.tick.now_ns);
            Some(self.status_of(t))
        } else {
            None
        };
        let plan = if t.output.plan.len > 0 && t.sent {
            self.plan_seq += 1;
            let mut p = t.output.plan;
            p.seq = self.plan_seq;
            p.stamp_ns = t.tick.now_ns;
            Some(p)
        } else {
            None
        };
        Outgoing { status, plan }
    }

    fn log(&mut self, t: &Telemetry, wall_ns: u64) {
        if (t.overrun || t.fallback || t.tick.missed > 0)
            && let Some(suppressed) = self.overrun_warn.allow(wall_ns)
        {
            tracing::warn!(
                cycle = t.cycle,
                missed_periods = t.tick.missed,
                lateness_us = t.tick.lateness_ns / 1000,
                compute_us = t.compute_ns / 1000,
                fallback = t.fallback,
                deadline_misses = t.deadline.deadline_misses(),
                suppressed,
                "control cycle overran its deadline"
            );
        }
        for r in t.rejections.iter().flatten() {
            if let Some(suppressed) = self.reject_warn.allow(wall_ns) {
                tracing::warn!(
                    stream = r.stream.as_str(),
                    error = %r.error,
                    total = t.counters.rejected_inputs,
                    suppressed,
                    "input sample rejected"
                );
            }
        }
        if let Some(e) = t.hal_error
            && let Some(suppressed) = self.hal_warn.allow(wall_ns)
        {
            tracing::error!(error = e, suppressed, "HAL refused the command");
        }
        if t.counters.telemetry_dropped > self.last_dropped {
            self.last_dropped = t.counters.telemetry_dropped;
            if let Some(suppressed) = self.drop_warn.allow(wall_ns) {
                tracing::warn!(
                    dropped = t.counters.telemetry_dropped,
                    suppressed,
                    "telemetry ring full: records dropped"
                );
            }
        }
        if t.override_reason != self.last_override {
            if t.override_reason == SafeStopReason::None {
                tracing::info!(
                    cycle = t.cycle,
                    "inputs healthy again: the controller drives"
                );
            } else {
                tracing::warn!(
                    cycle = t.cycle,
                    reason = t.override_reason.as_str(),
                    robot_stale = t.robot_stale,
                    object_stale = t.object_stale,
                    hal_fault = t.hal_fault,
                    "runtime safe stop: commanding the base to rest"
                );
            }
            self.last_override = t.override_reason;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_lets_one_through_per_interval_and_counts_the_rest() {
        let mut t = Throttle::new(100);
        assert_eq!(t.allow(0), Some(0));
        assert_eq!(t.allow(50), None);
        assert_eq!(t.allow(99), None);
        assert_eq!(t.allow(100), Some(2));
    }

    #[test]
    fn status_is_published_at_its_rate_and_on_the_last_record() {
        let mut w = TelemetryWorker::new(100, 1_000);
        let mut t = Telemetry::default();
        let mut published = vec![];
        for i in 0..25u64 {
            t.tick.now_ns = i * 10;
            t.cycle = i + 1;
            if w.handle(&t, 0).status.is_some() {
                published.push(i);
            }
        }
        assert_eq!(published, vec![0, 10, 20]);
        t.last = true;
        t.tick.now_ns = 241;
        let s = w.handle(&t, 0).status.unwrap();
        assert_eq!(s.seq, 4);
        assert_eq!(s.cycle, 25);
    }

    #[test]
    fn a_runtime_stop_shows_as_safe_stop_with_its_reason() {
        let mut w = TelemetryWorker::new(1, 1);
        let mut t = Telemetry {
            override_reason: SafeStopReason::StaleObjectState,
            ..Default::default()
        };
        t.output.task.0 = basepush_ipc_types::TaskState::Push;
        let s = w.handle(&t, 0).status.unwrap();
        assert_eq!(s.task_state, basepush_ipc_types::TaskState::SafeStop.code());
        assert_eq!(s.safe_stop_reason, SafeStopReason::StaleObjectState.code());
    }
}
