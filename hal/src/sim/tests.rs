use super::*;
use basepush_ipc_types::CommandMode;

const MS: u64 = 1_000_000;

/// The shipped example's world, with a coarse patch so the tests run fast.
pub(crate) const SCENARIO: &str = r#"
[box]
mass = 1.5
depth = 0.565
width = 0.755
mu = 0.4
[friction]
law = "isotropic"
k = 50.0
model = "patch"
resolution = 4
[robot]
radius = 0.27
wheel_radius = 0.0985
wheel_separation = 0.4044
wheel_lag = 0.05
v_min = -0.2
v_max = 1.0
a_max = 0.5
omega_max = 1.05
alpha_max = 1.05
[initial]
robot = [-0.5525, 0.0, 0.0]
box = [0.0, 0.0, 0.0]
[sim]
dt = 0.001
integrator = "rk4"
"#;

fn scenario() -> Scenario {
    Scenario::from_str(SCENARIO, "test.toml").unwrap()
}

fn body_cmd(seq: u64, v: f64, omega: f64) -> WheelCommand {
    let (left, right) = RobotParams::pmb2().wheels_from_body(v, omega);
    WheelCommand {
        stamp_ns: seq * 100 * MS,
        seq,
        left,
        right,
        mode: CommandMode::Drive.code(),
        reserved: 0,
    }
}

/// A ramp within the acceleration limit, then a gentle turn.
fn script(k: u64) -> (f64, f64) {
    let v = (0.04 * k as f64).min(0.3);
    let omega = if k > 10 { 0.1 } else { 0.0 };
    (v, omega)
}

#[derive(Debug, PartialEq)]
struct Trace {
    steps: Vec<[u64; 13]>,
    mocap: Vec<RobotState>,
    odometry: Vec<RobotState>,
    object: Vec<ObjectState>,
}

fn bits(s: &WorldState) -> [u64; 13] {
    [
        s.t.to_bits(),
        s.robot[0].to_bits(),
        s.robot[1].to_bits(),
        s.robot[2].to_bits(),
        s.v.to_bits(),
        s.omega.to_bits(),
        s.object[0].to_bits(),
        s.object[1].to_bits(),
        s.object[2].to_bits(),
        s.object_twist[0].to_bits(),
        s.object_twist[1].to_bits(),
        s.object_twist[2].to_bits(),
        s.push_force.to_bits() ^ u64::from(s.in_contact),
    ]
}

fn run(options: SimOptions, ticks: u64) -> (Trace, SimCounters) {
    let mut sim = SimCore::new(&scenario(), options).unwrap();
    let mut t = Trace {
        steps: Vec::new(),
        mocap: Vec::new(),
        odometry: Vec::new(),
        object: Vec::new(),
    };
    let record = |t: &mut Trace, o: &TickOutput| {
        t.steps.extend(o.steps.iter().map(bits));
        t.mocap.extend_from_slice(&o.robot_mocap);
        t.odometry.extend_from_slice(&o.odometry);
        t.object.extend_from_slice(&o.object_mocap);
    };
    record(&mut t, sim.output());
    for k in 0..ticks {
        let (v, w) = script(k);
        let o = sim.tick(Some(&body_cmd(k, v, w)));
        record(&mut t, o);
    }
    (t, sim.counters())
}

#[test]
fn same_seed_same_bits_other_seed_same_truth_other_noise() {
    let o = SimOptions::lockstep(11, 100 * MS);
    let (a, ca) = run(o, 20);
    let (b, cb) = run(o, 20);
    assert_eq!(a, b);
    assert_eq!(ca, cb);
    let (c, _) = run(SimOptions { seed: 12, ..o }, 20);
    assert_eq!(a.steps, c.steps, "the sensors must not change the truth");
    assert_ne!(a.mocap, c.mocap);
    assert_eq!(a.steps.len(), 1 + 20 * 100);
}

#[test]
fn reproduces_a_direct_world_rollout_bit_for_bit() {
    let sc = scenario();
    let (trace, counters) = run(SimOptions::lockstep(1, 100 * MS), 20);
    assert_eq!(counters.commands.accepted, 20);
    assert_eq!(counters.commands.clamped, 0);
    let mut w = World::new(sc.world_config(), sc.robot_pose, sc.box_pose).unwrap();
    let mut rows = vec![bits(&w.state())];
    for k in 0..20 {
        let (v, om) = script(k);
        for _ in 0..100 {
            w.set_body_command(v, om);
            w.step();
            rows.push(bits(&w.state()));
        }
    }
    assert_eq!(trace.steps, rows);
}

#[test]
fn samples_respect_rate_latency_and_truth_without_noise() {
    let sc = scenario();
    let mut sim = SimCore::new(
        &sc,
        SimOptions {
            noise: false,
            ..SimOptions::lockstep(1, 100 * MS)
        },
    )
    .unwrap();
    let lat = to_ns(sc.sensors.robot_mocap.latency);
    let mut truth_at = std::collections::BTreeMap::new();
    truth_at.insert(0, sim.output().steps[0]);
    for k in 0..10 {
        let (v, w) = script(k);
        let o = sim.tick(Some(&body_cmd(k, v, w))).clone();
        for s in &o.steps {
            truth_at.insert(to_ns(s.t), *s);
        }
        // 100 Hz: ten samples per tick once the pipeline is full.
        if k > 0 {
            assert_eq!(o.robot_mocap.len(), 10);
            assert_eq!(o.odometry.len(), 5);
        }
        for r in &o.robot_mocap {
            assert!(r.stamp_ns + lat <= o.stamp_ns);
            assert!(r.stamp_ns + lat + 100 * MS > o.stamp_ns);
            let s = truth_at[&r.stamp_ns];
            assert_eq!((r.pose.x, r.pose.y, r.v), (s.robot[0], s.robot[1], s.v));
            assert_eq!(r.source, RobotSource::MotionCapture.code());
        }
        for b in &o.object_mocap {
            let s = truth_at[&b.stamp_ns];
            assert_eq!(b.pose.x, s.object[0]);
            assert_eq!(b.valid, 1);
        }
        assert_eq!(o.truth.stamp_ns, o.stamp_ns);
        assert_eq!(o.truth.robot.x, o.steps.last().unwrap().robot[0]);
    }
    assert_eq!(sim.counters().robot_mocap.dropped, 0);
}

#[test]
fn without_commands_the_base_holds_then_brakes() {
    let p = RobotParams::pmb2();
    let mut sim = SimCore::new(&scenario(), SimOptions::lockstep(1, 100 * MS)).unwrap();
    // Ramp to 0.3 m/s, then go silent.
    for k in 0..10 {
        let v = (0.04 * (k + 1) as f64).min(0.3);
        sim.tick(Some(&body_cmd(k, v, 0.0)));
    }
    let (l, r) = sim.output().wheel_targets;
    assert!((p.body_from_wheels(l, r).0 - 0.3).abs() < 1e-12);
    // Commands at tick 10 and later are bad: rejected, counted, the base holds…
    let mut nan = body_cmd(10, 0.3, 0.0);
    nan.left = f64::NAN;
    sim.tick(Some(&nan));
    assert_eq!(sim.output().base, BaseMode::Hold);
    sim.tick(Some(&body_cmd(3, 0.3, 0.0)));
    let mut absurd = body_cmd(12, 0.3, 0.0);
    absurd.right = 1e6;
    sim.tick(Some(&absurd));
    // … until 0.25 s after the last good command (tick 9 at 0.9 s), then brakes.
    assert_eq!(sim.output().base, BaseMode::Brake);
    let c = sim.counters().commands;
    assert_eq!(
        (
            c.rejected,
            c.rejected_non_finite,
            c.rejected_seq,
            c.rejected_out_of_range
        ),
        (3, 1, 1, 1)
    );
    let mut v_prev = sim.output().truth.v;
    for _ in 0..10 {
        let o = sim.tick(None);
        assert!(o.truth.v <= v_prev + 1e-12);
        // The braking never exceeds the deceleration limit over a tick.
        assert!(v_prev - o.truth.v <= p.a_max * 0.1 + 1e-9);
        v_prev = o.truth.v;
    }
    // 0.3 m/s brakes to rest in 0.6 s (plus the wheel lag).
    assert!(v_prev.abs() < 1e-3, "{v_prev}");
    assert_eq!(sim.counters().commands.timeouts, 1);
}

#[test]
fn bad_options_are_named() {
    let e = SimCore::new(&scenario(), SimOptions::lockstep(1, 100 * MS + 1)).unwrap_err();
    assert!(e.to_string().contains("period"), "{e}");
    let e = SimCore::new(&scenario(), SimOptions::lockstep(1, 0)).unwrap_err();
    assert!(e.to_string().contains("period"), "{e}");
}
