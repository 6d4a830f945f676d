//! The zero-allocation proof (issue 5 item 2): ≥ 10,000 cycles of the real loop
//! body — the monotonic clock's absolute-time wake-up, iceoryx2 input subscriptions,
//! validation, the control law, the simulator HAL's command write over iceoryx2,
//! the deadline histograms and the telemetry push — after warm-up, under a global
//! allocator that counts every allocation the control thread makes
//! (`allocation-counter`: per thread, nested measurements).
//!
//! Nothing is counted apart: iceoryx2 0.10 as released allocated one 48-byte `Rc`
//! per published sample inside `Publisher::loan_uninit`; the workspace patches it
//! (vendor/README.md), and this test is what holds it to zero.

use std::sync::atomic::AtomicBool;

use basepush_daemon::config::Config;
use basepush_daemon::controller::{CycleInput, CycleOutput};
use basepush_daemon::runtime::clock::{Clock, MonotonicClock, Wait};
use basepush_daemon::runtime::ports::{HalSink, IoxInputs};
use basepush_daemon::runtime::{ControlLaw, CoreSettings, LoopCore, Telemetry};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{
    CommandMode, ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState, ServiceNames,
    TaskState, Twist2,
};
use ringbuf::HeapRb;
use ringbuf::traits::{Consumer, Split};

mod support;

/// A proportional go-to-goal law: enough arithmetic and branching to exercise the
/// output path (the real `Controller` runs in `no_alloc_controller.rs`).
struct GoToGoal;

impl ControlLaw for GoToGoal {
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        match (input.robot, input.goal) {
            (Some(r), Some(g)) => {
                let (dx, dy) = (g.pose.x - r.pose.x, g.pose.y - r.pose.y);
                let heading = dy.atan2(dx) - r.pose.theta;
                out.v = (0.5 * dx.hypot(dy)).min(0.3);
                out.omega = heading.sin().clamp(-1.0, 1.0);
                out.mode.0 = CommandMode::Drive;
                out.task.0 = TaskState::Approach;
                out.distance_to_goal = dx.hypot(dy);
                out.plan.len = 2;
                out.plan.robot[1] = Pose2::new(r.pose.x + 0.1, r.pose.y, r.pose.theta);
                out.solve_ns = 1_000 + input.now_ns % 1_000;
            }
            _ => {
                out.v = 0.0;
                out.omega = 0.0;
                out.mode.0 = CommandMode::Stop;
                out.task.0 = TaskState::Idle;
            }
        }
    }
}

#[test]
fn ten_thousand_cycles_of_the_loop_body_allocate_nothing() {
    const WARM_UP: u64 = 300;
    // BASEPUSH_NO_ALLOC_CYCLES=100000 for the long count (100 s at 1 ms)
    let cycles = support::no_alloc_cycles(10_000);
    let prefix = format!("noalloc{}", std::process::id());
    let names = ServiceNames::new(prefix.clone());

    let mut config = Config::default();
    config.runtime.service_prefix = prefix;
    // The shortest allowed period, so that 10,000 cycles take 10 s; misses are expected on
    // this machine and exercise the skip-ahead and fallback paths too.
    config.runtime.period_s = 0.001;
    config.runtime.compute_margin_s = 0.0001;
    config.runtime.status_rate_hz = 500.0;
    config.validate().unwrap();

    // The far side of the pipes: a sensor publisher and a telemetry consumer.
    let peer = ipc::create_node("noalloc-peer", false).unwrap();
    let pub_of = |name: String| {
        let s = ipc::open_service::<RobotState>(&peer, &name, Qos::Samples).unwrap();
        (ipc::publisher(&s, &name).unwrap(), s)
    };
    let (robot_pub, _rs) = pub_of(names.robot_state());
    let (odo_pub, _os) = pub_of(names.robot_odometry());
    let object_service =
        ipc::open_service::<ObjectState>(&peer, &names.object_state(), Qos::Samples).unwrap();
    let object_pub = ipc::publisher(&object_service, &names.object_state()).unwrap();
    let goal_service =
        ipc::open_service::<PushGoal>(&peer, &names.push_goal(), Qos::Goals).unwrap();
    let goal_pub = ipc::publisher(&goal_service, &names.push_goal()).unwrap();

    let node = ipc::create_node("noalloc-rt", false).unwrap();
    let mut inputs = IoxInputs::open(
        &node,
        &names,
        basepush_daemon::config::RobotPoseSource::MotionCapture,
    )
    .unwrap();
    let mut sink = HalSink::open(&config).unwrap();
    let mut core = LoopCore::new(CoreSettings::from_config(&config), GoToGoal);
    let mut clock = MonotonicClock::new(config.period_ns());
    let (mut tx, mut rx) = HeapRb::<Telemetry>::new(config.runtime.telemetry_capacity).split();
    let stop = AtomicBool::new(false);

    let mut seq = 0u64;
    let mut publish = |now_ns: u64, bad: bool| {
        seq += 1;
        let robot = RobotState {
            stamp_ns: now_ns,
            seq,
            pose: Pose2::new(0.001 * seq as f64, 0.0, 0.0),
            v: if bad { f64::NAN } else { 0.1 },
            source: RobotSource::MotionCapture.code(),
            ..Default::default()
        };
        robot_pub.send_copy(robot).unwrap();
        odo_pub
            .send_copy(RobotState {
                source: RobotSource::Odometry.code(),
                ..robot
            })
            .unwrap();
        object_pub
            .send_copy(ObjectState {
                stamp_ns: now_ns,
                seq,
                pose: Pose2::new(1.0, 0.0, 0.0),
                twist: Twist2::default(),
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
            })
            .unwrap();
        if seq % 1000 == 1 {
            goal_pub
                .send_copy(PushGoal {
                    stamp_ns: now_ns,
                    seq,
                    id: seq,
                    pose: Pose2::new(3.0, 1.0, 0.0),
                    pos_tolerance: 0.05,
                    yaw_tolerance: 0.05,
                })
                .unwrap();
        }
    };

    let mut counted_cycles = 0u64;
    let mut drained = 0u64;
    let mut allocations = 0u64;
    let mut bytes = 0u64;
    for i in 0..WARM_UP + cycles {
        // The peer's side (not the control thread's work) runs uncounted.
        publish(monotonic_ns(), i % 97 == 5);
        while rx.try_pop().is_some() {
            drained += 1;
        }
        let info = allocation_counter::measure(|| {
            let tick = match clock.next_tick(&stop) {
                Wait::Tick(t) => t,
                Wait::Stopped => unreachable!("a periodic clock always ticks"),
            };
            core.cycle(
                &tick,
                &mut inputs,
                &mut sink,
                &mut tx,
                i % 2000 == 1999,
                true,
            );
        });
        if i >= WARM_UP {
            counted_cycles += 1;
            allocations += info.count_total;
            bytes += info.bytes_total;
        }
    }
    let c = *core.counters();
    let d = core.monitor().counters;
    let s = core.monitor().stats();
    println!(
        "no_alloc: {counted_cycles} counted cycles, {allocations} allocations \
         ({bytes} bytes) on the control thread, iceoryx2's publish included; \
         rejected {} samples, {} HAL errors, {} telemetry records drained, \
         deadline misses {} (skipped periods {}, overruns {}, fallbacks {}); \
         compute p50 {} ns p99 {} ns max {} ns",
        c.rejected_inputs,
        c.hal_errors,
        drained,
        d.deadline_misses(),
        d.missed_cycles,
        d.overruns,
        d.fallbacks,
        s.compute.p50_ns,
        s.compute.p99_ns,
        s.compute.max_ns
    );
    assert!(counted_cycles >= cycles);
    // The paths the proof must cover were really taken.
    assert!(
        c.rejected_inputs > 50,
        "bad samples must have been rejected"
    );
    assert!(drained > 0);
    assert_eq!(allocations, 0, "the loop body allocated ({bytes} bytes)");
}
