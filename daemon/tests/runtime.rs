//! Behaviour of the loop body against cases with known answers: staleness → stop
//! within 4 periods, rejected samples never used, restarted publishers, the deadline
//! fallback, the shutdown ramp within the base's limits, HAL faults, lockstep seq,
//! and determinism.

use std::collections::VecDeque;

use basepush_daemon::config::Config;
use basepush_daemon::controller::{CycleInput, CycleOutput};
use basepush_daemon::runtime::clock::Tick;
use basepush_daemon::runtime::{
    CommandSink, ControlLaw, CoreSettings, Inputs, LoopCore, Origin, Sample, SinkError, Telemetry,
    Verdict,
};
use basepush_hal::BaseCommand;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::{
    CommandMode, ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState,
    SafeStopReason, TaskState,
};
use ringbuf::HeapRb;
use ringbuf::traits::{Consumer, Split};

const PERIOD: u64 = 100_000_000;

/// Samples queued per cycle by the test, each with its publisher.
#[derive(Default)]
struct Script(VecDeque<Vec<(Origin, Sample)>>);

impl Inputs for Script {
    fn drain(&mut self, f: &mut dyn FnMut(Origin, Sample)) {
        if let Some(v) = self.0.pop_front() {
            for (o, s) in v {
                f(o, s);
            }
        }
    }
}

/// Records what reaches the HAL boundary; can be told to fail.
#[derive(Default)]
struct Recorder {
    sent: Vec<BaseCommand>,
    fail: bool,
}

impl CommandSink for Recorder {
    fn send(&mut self, cmd: &BaseCommand) -> Result<(), SinkError> {
        if self.fail {
            return Err(SinkError("test: link down"));
        }
        self.sent.push(*cmd);
        Ok(())
    }
    fn healthy(&mut self, _now_ns: u64) -> bool {
        !self.fail
    }
}

/// Drives forward at 0.5 m/s whenever it has a robot state; remembers its inputs.
#[derive(Default)]
struct Forward {
    seen: Vec<CycleInput>,
    spin_ns: u64,
}

impl ControlLaw for Forward {
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        self.seen.push(*input);
        if self.spin_ns > 0 {
            let t0 = monotonic_ns();
            while monotonic_ns() - t0 < self.spin_ns {}
        }
        out.v = if input.robot.is_some() { 0.5 } else { 0.0 };
        out.omega = 0.2;
        out.mode.0 = CommandMode::Drive;
        out.task.0 = TaskState::Push;
    }
}

fn robot(seq: u64, t: u64) -> Sample {
    Sample::Robot(RobotState {
        stamp_ns: t,
        seq,
        pose: Pose2::new(seq as f64 * 0.01, 0.0, 0.0),
        source: RobotSource::MotionCapture.code(),
        ..Default::default()
    })
}

fn object(seq: u64, t: u64) -> Sample {
    Sample::Object(ObjectState {
        stamp_ns: t,
        seq,
        pose: Pose2::new(1.0, 0.0, 0.0),
        valid: 1,
        source: ObjectSource::MotionCapture.code(),
        ..Default::default()
    })
}

fn goal(seq: u64, id: u64, t: u64) -> Sample {
    Sample::Goal(PushGoal {
        stamp_ns: t,
        seq,
        id,
        pose: Pose2::new(2.0, 0.0, 0.0),
        pos_tolerance: 0.05,
        yaw_tolerance: 0.05,
    })
}

fn lockstep_tick(i: u64) -> Tick {
    Tick {
        seq: i,
        now_ns: i * PERIOD,
        ..Default::default()
    }
}

struct Rig {
    core: LoopCore<Forward>,
    tx: ringbuf::HeapProd<Telemetry>,
    rx: ringbuf::HeapCons<Telemetry>,
    sink: Recorder,
}

impl Rig {
    fn new() -> Self {
        let config = Config::default();
        let (tx, rx) = HeapRb::<Telemetry>::new(4096).split();
        Self {
            core: LoopCore::new(CoreSettings::from_config(&config), Forward::default()),
            tx,
            rx,
            sink: Recorder::default(),
        }
    }

    fn step(&mut self, tick: Tick, samples: Vec<Sample>, shutdown: bool) -> (Verdict, Telemetry) {
        let local = samples.into_iter().map(|s| (Origin::LOCAL, s)).collect();
        self.step_from(tick, local, shutdown)
    }

    /// A cycle whose samples come from the given publishers.
    fn step_from(
        &mut self,
        tick: Tick,
        samples: Vec<(Origin, Sample)>,
        shutdown: bool,
    ) -> (Verdict, Telemetry) {
        let mut inputs = Script(VecDeque::from([samples]));
        let v = self.core.cycle(
            &tick,
            &mut inputs,
            &mut self.sink,
            &mut self.tx,
            shutdown,
            true,
        );
        let mut last = None;
        while let Some(t) = self.rx.try_pop() {
            last = Some(t);
        }
        (v, last.expect("one record per cycle"))
    }
}

#[test]
fn stale_object_state_stops_the_base_within_four_periods() {
    let mut rig = Rig::new();
    for i in 1..=10 {
        let t = i * PERIOD;
        let (_, rec) = rig.step(lockstep_tick(i), vec![robot(i, t), object(i, t)], false);
        assert_eq!(rec.override_reason, SafeStopReason::None, "cycle {i}");
        assert_eq!(rec.command.mode, CommandMode::Drive);
    }
    // The box's publisher falls silent after its sample at t = 10 periods.
    let mut stopped_at = None;
    for i in 11..=20 {
        let (_, rec) = rig.step(lockstep_tick(i), vec![robot(i, i * PERIOD)], false);
        if rec.command.mode == CommandMode::Stop && stopped_at.is_none() {
            stopped_at = Some(i);
            assert_eq!(rec.override_reason, SafeStopReason::StaleObjectState);
            assert!(rec.object_stale && !rec.robot_stale);
        }
    }
    let at = stopped_at.expect("the daemon must command a stop");
    assert!(
        at - 10 <= 4,
        "stop came {} periods after the last sample",
        at - 10
    );
    // 3 periods is the configured age: stale once older than that.
    assert_eq!(at, 14);
}

#[test]
fn rejected_samples_are_counted_and_never_used() {
    let mut rig = Rig::new();
    rig.step(
        lockstep_tick(1),
        vec![robot(1, PERIOD), object(1, PERIOD)],
        false,
    );
    let mut bad = robot(2, 2 * PERIOD);
    if let Sample::Robot(r) = &mut bad {
        r.pose.x = f64::NAN;
    }
    let (_, rec) = rig.step(lockstep_tick(2), vec![bad, object(2, 2 * PERIOD)], false);
    assert_eq!(rec.counters.rejected_inputs, 1);
    assert_eq!(rec.rejections_this_cycle, 1);
    assert!(rec.rejections[0].is_some());
    let seen = rig.core.law().seen.last().unwrap();
    assert!(seen.rejected_input);
    // The law still sees the last good sample, not the NaN one.
    assert_eq!(seen.robot.unwrap().seq, 1);
    // A replayed old sequence number and a stamp from the future are rejected too.
    let future = robot(9, 2 * PERIOD + 10 * PERIOD);
    let (_, rec) = rig.step(lockstep_tick(3), vec![robot(1, 3 * PERIOD), future], false);
    assert_eq!(rec.counters.rejected_inputs, 3);
    assert_eq!(rig.core.law().seen.last().unwrap().robot.unwrap().seq, 1);
}

#[test]
fn a_tracker_that_loses_the_box_briefly_does_not_stop_the_base_until_stale() {
    // issue 17: honest `valid = 0` frames are rejected and counted, the last valid
    // box state stays in use, and only staleness (3 periods by default) stops.
    let mut rig = Rig::new();
    for i in 1..=5 {
        let t = i * PERIOD;
        rig.step(lockstep_tick(i), vec![robot(i, t), object(i, t)], false);
    }
    let lost = |seq: u64, t: u64| {
        let mut s = object(seq, t);
        if let Sample::Object(o) = &mut s {
            o.valid = 0;
        }
        s
    };
    let mut stopped_at = None;
    for i in 6..=12 {
        let t = i * PERIOD;
        let (_, rec) = rig.step(lockstep_tick(i), vec![robot(i, t), lost(i, t)], false);
        assert_eq!(rec.counters.rejected_marked_invalid, i - 5);
        assert_eq!(rec.counters.rejected_object, i - 5);
        let seen = rig.core.law().seen.last().unwrap();
        assert_eq!(
            seen.object.unwrap().seq,
            5,
            "the last valid box state is kept"
        );
        if rec.override_reason != SafeStopReason::None && stopped_at.is_none() {
            stopped_at = Some(i);
            assert_eq!(rec.override_reason, SafeStopReason::StaleObjectState);
        }
        if stopped_at.is_none() {
            assert_eq!(rec.command.mode, CommandMode::Drive, "cycle {i}");
            assert_eq!(rec.v, 0.5);
        }
    }
    assert_eq!(stopped_at, Some(9), "stale once older than 3 periods");
    // the tracker finds the box again: the base drives again at once
    let (_, rec) = rig.step(
        lockstep_tick(13),
        vec![robot(13, 13 * PERIOD), object(13, 13 * PERIOD)],
        false,
    );
    assert_eq!(rec.override_reason, SafeStopReason::None);
    assert_eq!(rec.counters.rejected_inputs, 7);
}

#[test]
fn rejections_are_counted_by_stream_and_cause() {
    let mut rig = Rig::new();
    rig.step(lockstep_tick(1), vec![robot(1, PERIOD)], false);
    let mut nan = robot(2, 2 * PERIOD);
    if let Sample::Robot(r) = &mut nan {
        r.v = f64::NAN;
    }
    let bad_goal = Sample::Goal(PushGoal::default()); // zero tolerances
    let future = robot(3, 12 * PERIOD);
    let replay = robot(1, 2 * PERIOD);
    let (_, rec) = rig.step(lockstep_tick(2), vec![nan, bad_goal, future, replay], false);
    let c = rec.counters;
    assert_eq!(c.rejected_inputs, 4);
    assert_eq!(
        (c.rejected_robot, c.rejected_object, c.rejected_goal),
        (3, 0, 1)
    );
    assert_eq!(
        (c.rejected_content, c.rejected_stamp, c.rejected_seq),
        (2, 1, 1)
    );
    assert_eq!(c.rejected_marked_invalid, 0);
    // and they reach the status
    let mut w = basepush_daemon::runtime::TelemetryWorker::new(1, 1);
    let s = w.status_of(&rec);
    assert_eq!(s.rejected_inputs, 4);
    assert_eq!(
        (s.rejected_robot, s.rejected_goal, s.rejected_content),
        (3, 1, 2)
    );
    assert_eq!((s.rejected_stamp, s.rejected_seq), (1, 1));
}

#[test]
fn sequence_numbers_are_checked_per_publisher() {
    // issue 17: one guard per stream let a stray publisher with a large seq stall
    // the real one (all its samples "not increasing") until the stream went stale.
    let (a, b) = (Origin(11), Origin(22));
    let mut rig = Rig::new();
    rig.step_from(lockstep_tick(1), vec![(a, robot(1, PERIOD))], false);
    let mut stray = robot(1, 2 * PERIOD);
    if let Sample::Robot(r) = &mut stray {
        r.seq = u64::MAX;
    }
    let (_, rec) = rig.step_from(lockstep_tick(2), vec![(b, stray)], false);
    assert_eq!(rec.counters.rejected_inputs, 0);
    let (_, rec) = rig.step_from(lockstep_tick(3), vec![(a, robot(2, 3 * PERIOD))], false);
    assert_eq!(
        rec.counters.rejected_inputs, 0,
        "the stray seq blocks nobody"
    );
    assert_eq!(rig.core.law().seen.last().unwrap().robot.unwrap().seq, 2);
    // each publisher's own numbers must still increase
    let (_, rec) = rig.step_from(
        lockstep_tick(4),
        vec![(a, robot(2, 4 * PERIOD)), (b, robot(5, 4 * PERIOD))],
        false,
    );
    assert_eq!(rec.counters.rejected_seq, 2);
    assert_eq!(rig.core.law().seen.last().unwrap().robot.unwrap().seq, 2);
}

#[test]
fn a_new_publisher_beyond_the_slots_takes_the_longest_silent_ones() {
    let mut rig = Rig::new();
    let slots = basepush_ipc_types::ipc::MAX_PUBLISHERS as u64;
    for p in 1..=slots {
        let t = p * PERIOD;
        rig.step_from(
            lockstep_tick(p),
            vec![(Origin(p.into()), robot(100, t))],
            false,
        );
    }
    // one more publisher than slots: publisher 1, silent longest, must have left
    let t = (slots + 1) * PERIOD;
    let newcomer = Origin(u128::from(slots + 1));
    let (_, rec) = rig.step_from(
        lockstep_tick(slots + 1),
        vec![(newcomer, robot(1, t))],
        false,
    );
    assert_eq!(rec.counters.rejected_inputs, 0);
    // publisher 2 kept its guard; publisher 1 starts afresh
    let t = (slots + 2) * PERIOD;
    let (_, rec) = rig.step_from(
        lockstep_tick(slots + 2),
        vec![(Origin(2), robot(100, t)), (Origin(1), robot(7, t))],
        false,
    );
    assert_eq!(rec.counters.rejected_seq, 1);
    assert_eq!(rig.core.law().seen.last().unwrap().robot.unwrap().seq, 7);
}

#[test]
fn a_goal_with_the_largest_seq_does_not_block_later_goals() {
    // issue 17: `seq = u64::MAX` used to block every later goal until restart. Each
    // `basepush goal` is a new publisher, so its goal passes its own guard.
    let (first, next) = (Origin(1), Origin(2));
    let mut rig = Rig::new();
    let (_, rec) = rig.step_from(
        lockstep_tick(1),
        vec![(first, goal(u64::MAX, 5, PERIOD))],
        false,
    );
    assert_eq!(rec.goal_id, 5);
    let (_, rec) = rig.step_from(
        lockstep_tick(2),
        vec![(first, goal(1, 6, 2 * PERIOD))],
        false,
    );
    assert_eq!((rec.goal_id, rec.counters.rejected_seq), (5, 1));
    let (_, rec) = rig.step_from(
        lockstep_tick(3),
        vec![(next, goal(1, 6, 3 * PERIOD))],
        false,
    );
    assert_eq!(rec.goal_id, 6);
    assert_eq!(rig.core.law().seen.last().unwrap().goal.unwrap().id, 6);
}

#[test]
fn a_cancel_drops_the_goal_and_the_status_names_it() {
    let mut rig = Rig::new();
    let (_, rec) = rig.step(lockstep_tick(1), vec![goal(1, 5, PERIOD)], false);
    assert_eq!((rec.goal_id, rec.cancelled_goal_id), (5, 0));
    let cancel = |seq, t| Sample::Goal(PushGoal::cancel(t, seq));
    let (_, rec) = rig.step(lockstep_tick(2), vec![cancel(2, 2 * PERIOD)], false);
    assert_eq!((rec.goal_id, rec.cancelled_goal_id), (0, 5));
    assert_eq!(rig.core.law().seen.last().unwrap().goal, None);
    let mut w = basepush_daemon::runtime::TelemetryWorker::new(1, 1);
    let s = w.status_of(&rec);
    assert_eq!((s.goal_id, s.cancelled_goal_id), (0, 5));
    // the CLI repeats its cancel until acknowledged: it keeps naming the goal
    let (_, rec) = rig.step(lockstep_tick(3), vec![cancel(3, 3 * PERIOD)], false);
    assert_eq!((rec.goal_id, rec.cancelled_goal_id), (0, 5));
    // the cancel's seq still counts: a replayed older goal is refused
    let (_, rec) = rig.step(lockstep_tick(4), vec![goal(1, 5, 4 * PERIOD)], false);
    assert_eq!((rec.goal_id, rec.counters.rejected_seq), (0, 1));
    let (_, rec) = rig.step(lockstep_tick(5), vec![goal(4, 6, 5 * PERIOD)], false);
    assert_eq!((rec.goal_id, rec.cancelled_goal_id), (6, 0));
}

#[test]
fn a_restarted_publisher_is_accepted_once_its_stream_went_stale() {
    let mut rig = Rig::new();
    for i in 1..=5 {
        rig.step(lockstep_tick(i), vec![robot(100 + i, i * PERIOD)], false);
    }
    // Restarted tracker: seq starts again at 1. While fresh, that looks like a replay.
    let (_, rec) = rig.step(lockstep_tick(6), vec![robot(1, 6 * PERIOD)], false);
    assert_eq!(rec.counters.rejected_inputs, 1);
    for i in 7..=9 {
        rig.step(lockstep_tick(i), vec![], false);
    }
    let (_, rec) = rig.step(lockstep_tick(10), vec![robot(2, 10 * PERIOD)], false);
    assert_eq!(
        rec.counters.rejected_inputs, 1,
        "accepted after the stream went stale"
    );
    assert_eq!(rig.core.law().seen.last().unwrap().robot.unwrap().seq, 2);
}

#[test]
fn a_law_running_past_its_deadline_gets_the_fallback_command() {
    let mut rig = Rig::new();
    let now = monotonic_ns();
    let tick = |i: u64, now: u64| Tick {
        seq: i,
        now_ns: i * PERIOD,
        wake_mono_ns: now,
        deadline_mono_ns: Some(now + 5_000_000),
        ..Default::default()
    };
    for i in 1..=3 {
        let t = i * PERIOD;
        rig.step(tick(i, now), vec![robot(i, t), object(i, t)], false);
    }
    let before = *rig.sink.sent.last().unwrap();
    assert_eq!(before.v, 0.5);
    rig.core.law_mut().spin_ns = 8_000_000;
    let now = monotonic_ns();
    let (_, rec) = rig.step(
        tick(4, now),
        vec![robot(4, 4 * PERIOD), object(4, 4 * PERIOD)],
        false,
    );
    assert!(rec.fallback && rec.overrun);
    assert_eq!(rec.deadline.fallbacks, 1);
    assert_eq!(rec.deadline.overruns, 1);
    // One period of braking at a_max = 0.5 m/s²: 0.5 → 0.45 m/s; ω 0.2 → 0.095 rad/s.
    assert!((rec.command.v - 0.45).abs() < 1e-12, "{:?}", rec.command);
    assert!(
        (rec.command.omega - (0.2 - 0.105)).abs() < 1e-12,
        "{:?}",
        rec.command
    );
    let budget = rig.core.law().seen.last().unwrap().solve_budget_ns.unwrap();
    assert!(budget <= 5_000_000);
}

#[test]
fn shutdown_ramps_to_rest_within_the_base_limits() {
    let mut rig = Rig::new();
    for i in 1..=3 {
        let t = i * PERIOD;
        rig.step(lockstep_tick(i), vec![robot(i, t), object(i, t)], false);
    }
    let mut prev = *rig.sink.sent.last().unwrap();
    let mut i = 4;
    loop {
        let t = i * PERIOD;
        let (v, rec) = rig.step(lockstep_tick(i), vec![robot(i, t), object(i, t)], true);
        assert_eq!(rec.override_reason, SafeStopReason::Shutdown);
        assert_eq!(rec.command.mode, CommandMode::Stop);
        assert!((prev.v - rec.command.v).abs() <= 0.5 * 0.1 + 1e-12);
        assert!((prev.omega - rec.command.omega).abs() <= 1.05 * 0.1 + 1e-12);
        prev = rec.command;
        if v == Verdict::ShutdownComplete {
            assert_eq!((rec.command.v, rec.command.omega), (0.0, 0.0));
            assert!(rec.last);
            break;
        }
        i += 1;
        assert!(
            i < 20,
            "the ramp must finish: 0.5 m/s at 0.5 m/s² takes 10 periods"
        );
    }
    assert_eq!(i, 4 + 9);
}

#[test]
fn a_hal_fault_stops_the_base_and_is_reported() {
    let mut rig = Rig::new();
    for i in 1..=3 {
        let t = i * PERIOD;
        rig.step(lockstep_tick(i), vec![robot(i, t), object(i, t)], false);
    }
    rig.sink.fail = true;
    let (_, rec) = rig.step(
        lockstep_tick(4),
        vec![robot(4, 4 * PERIOD), object(4, 4 * PERIOD)],
        false,
    );
    assert_eq!(rec.override_reason, SafeStopReason::HalFault);
    assert_eq!(rec.command.mode, CommandMode::Stop);
    assert_eq!(rec.hal_error, Some("test: link down"));
    assert_eq!(rec.counters.hal_errors, 1);
    assert!(rig.core.law().seen.last().unwrap().hal_fault);
    rig.sink.fail = false;
    let (_, rec) = rig.step(
        lockstep_tick(5),
        vec![robot(5, 5 * PERIOD), object(5, 5 * PERIOD)],
        false,
    );
    // The write failed last cycle: one more stop cycle, then the fault clears.
    assert_eq!(rec.override_reason, SafeStopReason::HalFault);
    let (_, rec) = rig.step(
        lockstep_tick(6),
        vec![robot(6, 6 * PERIOD), object(6, 6 * PERIOD)],
        false,
    );
    assert_eq!(rec.override_reason, SafeStopReason::None);
}

#[test]
fn lockstep_commands_answer_their_tick_and_carry_no_budget() {
    let mut rig = Rig::new();
    for i in [0, 1, 2, 7] {
        let t = i * PERIOD;
        rig.step(
            lockstep_tick(i),
            vec![robot(i + 1, t), object(i + 1, t)],
            false,
        );
    }
    let seqs: Vec<u64> = rig.sink.sent.iter().map(|c| c.seq).collect();
    assert_eq!(seqs, vec![0, 1, 2, 7]);
    assert!(
        rig.core
            .law()
            .seen
            .iter()
            .all(|i| i.solve_budget_ns.is_none())
    );
    assert_eq!(rig.sink.sent[3].stamp_ns, 7 * PERIOD);
}

#[test]
fn the_goal_is_latched_and_same_inputs_give_identical_commands() {
    let run = || {
        let mut rig = Rig::new();
        let goal = Sample::Goal(PushGoal {
            stamp_ns: 0,
            seq: 1,
            id: 42,
            pose: Pose2::new(3.0, 0.0, 0.0),
            pos_tolerance: 0.05,
            yaw_tolerance: 0.05,
        });
        for i in 1..=30u64 {
            let t = i * PERIOD;
            let mut s = vec![robot(i, t), object(i, t)];
            if i == 2 {
                s.push(goal);
            }
            let (_, rec) = rig.step(lockstep_tick(i), s, false);
            if i >= 2 {
                // A goal stamped long ago stays valid: it is a latched request.
                assert_eq!(rec.goal_id, 42);
            }
        }
        rig.sink
            .sent
            .iter()
            .map(|c| (c.seq, c.v.to_bits(), c.omega.to_bits(), c.mode.code()))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}
