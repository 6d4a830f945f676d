//! The zero-allocation proof with the real control law: ≥ 10,000 cycles of the loop
//! body running the daemon's `Controller` (task state machine + SQP-MPC) through
//! approach, engage and push of a box in a kinematic stand-in world, with
//! validation, the simulator HAL's command write over iceoryx2 and the telemetry
//! push, under a global allocator that counts the control thread's allocations
//! (`allocation-counter`: per thread, nested measurements).
//! Ticks are synthetic (0.1 s of virtual time each, no wall-clock budget, as in
//! lockstep), so the run takes as long as the controller computes.
//!
//! Nothing is counted apart: iceoryx2 0.10 as released allocated one 48-byte `Rc`
//! per published sample inside `Publisher::loan_uninit`; the workspace patches it
//! (vendor/README.md), and this test is what holds it to zero.

use basepush_daemon::config::Config;
use basepush_daemon::runtime::clock::Tick;
use basepush_daemon::runtime::ports::HalSink;
use basepush_daemon::runtime::{CoreSettings, Inputs, LoopCore, Origin, Sample, Telemetry};
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{
    ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState, ServiceNames, TaskState,
    Twist2,
};
use ringbuf::HeapRb;
use ringbuf::traits::{Consumer, Split};

mod support;

/// The stand-in world: a unicycle robot that follows its commands exactly and a box
/// that moves with it while the robot presses on its -x face.
struct World {
    robot: Pose2,
    v: f64,
    omega: f64,
    object: Pose2,
    seq: u64,
    now_ns: u64,
    goal_sent: bool,
}

impl World {
    const CONTACT: f64 = 0.27 + 0.565 / 2.0;

    fn step(&mut self, v: f64, omega: f64, dt: f64) {
        self.v = v;
        self.omega = omega;
        let (x0, y0) = (self.robot.x, self.robot.y);
        self.robot.theta += omega * dt;
        self.robot.x += v * self.robot.theta.cos() * dt;
        self.robot.y += v * self.robot.theta.sin() * dt;
        // Penetration of the -x face along the box axis pushes the box forward.
        let (c, s) = (self.object.theta.cos(), self.object.theta.sin());
        let along = c * (self.robot.x - self.object.x) + s * (self.robot.y - self.object.y);
        let across = -s * (self.robot.x - self.object.x) + c * (self.robot.y - self.object.y);
        if along > -Self::CONTACT && along < 0.0 && across.abs() < 0.755 / 2.0 {
            let push = along + Self::CONTACT;
            self.object.x += push * c;
            self.object.y += push * s;
        }
        let _ = (x0, y0);
    }
}

impl Inputs for World {
    fn drain(&mut self, f: &mut dyn FnMut(Origin, Sample)) {
        self.seq += 1;
        f(
            Origin::LOCAL,
            Sample::Robot(RobotState {
                stamp_ns: self.now_ns,
                seq: self.seq,
                pose: self.robot,
                v: self.v,
                omega: self.omega,
                source: RobotSource::MotionCapture.code(),
                ..Default::default()
            }),
        );
        f(
            Origin::LOCAL,
            Sample::Object(ObjectState {
                stamp_ns: self.now_ns,
                seq: self.seq,
                pose: self.object,
                twist: Twist2::default(),
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
            }),
        );
        if !self.goal_sent {
            self.goal_sent = true;
            f(
                Origin::LOCAL,
                Sample::Goal(PushGoal {
                    stamp_ns: self.now_ns,
                    seq: 1,
                    id: 1,
                    pose: Pose2::new(2.0, 0.5, 0.3),
                    pos_tolerance: 0.05,
                    yaw_tolerance: 0.1,
                }),
            );
        }
    }
}

// Clarabel 0.11.1 as released allocates in every `Solver::solve` (its timers drop and
// re-create their sub-timer maps); the workspace patches it (vendor/README.md). This
// test is what caught it. A failure names the first cycle that allocated and its task
// state; a breakpoint on `malloc` after that many cycles shows where.
#[test]
fn ten_thousand_cycles_of_the_real_controller_allocate_nothing() {
    const WARM_UP: u64 = 100;
    // BASEPUSH_NO_ALLOC_CYCLES=100000 for the long count
    let cycles = support::no_alloc_cycles(10_000);
    const PERIOD_NS: u64 = 100_000_000;
    let prefix = format!("noallocctl{}", std::process::id());
    let names = ServiceNames::new(prefix.clone());
    let mut config = Config::default();
    config.runtime.service_prefix = prefix;
    config.validate().unwrap();

    let peer = ipc::create_node("noalloc-ctl-peer", false).unwrap();
    let odo_service =
        ipc::open_service::<RobotState>(&peer, &names.robot_odometry(), Qos::Samples).unwrap();
    let odo_pub = ipc::publisher(&odo_service, &names.robot_odometry()).unwrap();

    let law = basepush_daemon::runtime::law::build(&config).unwrap();
    let mut core = LoopCore::new(CoreSettings::from_config(&config), law);
    let mut sink = HalSink::open(&config).unwrap();
    let (mut tx, mut rx) = HeapRb::<Telemetry>::new(config.runtime.telemetry_capacity).split();
    let mut world = World {
        robot: Pose2::new(-1.2, -0.4, 0.2),
        v: 0.0,
        omega: 0.0,
        object: Pose2::new(0.0, 0.0, 0.0),
        seq: 0,
        now_ns: 0,
        goal_sent: false,
    };

    let mut states = [0u64; 6];
    let mut mpc_cycles = 0u64;
    let mut allocations = 0u64;
    let mut first_allocating = None;
    for i in 0..WARM_UP + cycles {
        world.now_ns = (i + 1) * PERIOD_NS;
        odo_pub
            .send_copy(RobotState {
                stamp_ns: world.now_ns,
                seq: i + 1,
                pose: world.robot,
                source: RobotSource::Odometry.code(),
                ..Default::default()
            })
            .unwrap();
        let tick = Tick {
            seq: i,
            now_ns: world.now_ns,
            wake_mono_ns: basepush_ipc_types::clock::monotonic_ns(),
            ..Default::default()
        };
        let info = allocation_counter::measure(|| {
            core.cycle(&tick, &mut world, &mut sink, &mut tx, false, true);
        });
        let mut last = None;
        while let Some(r) = rx.try_pop() {
            last = Some(r);
        }
        let r = last.expect("one record per cycle");
        if i >= WARM_UP {
            let own = info.count_total;
            if own > 0 && first_allocating.is_none() {
                first_allocating = Some((i, r.output.task.0, own, info.bytes_total));
            }
            allocations += own;
        }
        states[r.output.task.0.code() as usize % 6] += 1;
        if r.output.solve_ns > 0 {
            mpc_cycles += 1;
        }
        world.step(r.v, r.omega, PERIOD_NS as f64 * 1e-9);
        // Once done, start over from behind the box so that every state recurs.
        if r.output.task.0 == TaskState::Done {
            world.robot = Pose2::new(world.object.x - 1.2, world.object.y - 0.4, 0.2);
            world.goal_sent = false;
        }
    }
    let s = core.monitor().stats();
    println!(
        "no_alloc (Controller): {cycles} counted cycles, {allocations} allocations on the \
         control thread, iceoryx2's publish included; cycles per task state [idle, approach, engage, push, done, safe-stop] = {states:?}; \
         {mpc_cycles} cycles ran the MPC; compute p50 {} µs p99 {} µs max {} µs; \
         solve p50 {} µs p99 {} µs max {} µs; box ended at ({:.2}, {:.2})",
        s.compute.p50_ns / 1000,
        s.compute.p99_ns / 1000,
        s.compute.max_ns / 1000,
        s.solve.p50_ns / 1000,
        s.solve.p99_ns / 1000,
        s.solve.max_ns / 1000,
        world.object.x,
        world.object.y,
    );
    assert_eq!(
        allocations, 0,
        "the loop body with the Controller allocated; first in (cycle, task state, \
         allocations, bytes incl. iceoryx2's) = {first_allocating:?}"
    );
}
