//! `basepushd --lockstep` as a process, with the test as the simulator: every tick
//! is answered by the WheelCommand carrying its seq, and the sample-publish →
//! command latency of the pipeline is measured.
//!
//! The benchmark (ignored by default; 100 s):
//! `cargo test --release -p basepush-tests --test daemon_lockstep -- --ignored --nocapture`

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{
    LockstepTick, ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState,
    ServiceNames, WheelCommand,
};
use basepush_tests::{Process, binary, scratch_dir, unique_prefix};
use nix::sys::signal::Signal;

use basepush_ipc_types::clock::monotonic_ns as now_ns;

macro_rules! send {
    ($p:expr, $v:expr) => {
        ipc::send(&$p, $v).map_err(|e| anyhow::anyhow!("{e:?}"))?
    };
}

/// The simulator's side of the daemon's services.
struct FakeSim {
    tick: IpcPublisher<LockstepTick>,
    robot: IpcPublisher<RobotState>,
    odometry: IpcPublisher<RobotState>,
    object: IpcPublisher<ObjectState>,
    goal: IpcPublisher<PushGoal>,
    commands: IpcSubscriber<WheelCommand>,
    _services: FakeSimServices,
    _node: IpcNode,
}

/// The services the fake simulator keeps open (tick, robot, odometry, object, goal, commands).
type FakeSimServices = (
    IpcPubSub<LockstepTick>,
    IpcPubSub<RobotState>,
    IpcPubSub<RobotState>,
    IpcPubSub<ObjectState>,
    IpcPubSub<PushGoal>,
    IpcPubSub<WheelCommand>,
);

impl FakeSim {
    fn open(prefix: &str) -> anyhow::Result<Self> {
        let n = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("test-fakesim-{prefix}"), false)?;
        let t = ipc::open_service::<LockstepTick>(&node, &n.sim_tick(), Qos::Ticks)?;
        let r = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
        let o = ipc::open_service::<RobotState>(&node, &n.robot_odometry(), Qos::Samples)?;
        let b = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
        let g = ipc::open_service::<PushGoal>(&node, &n.push_goal(), Qos::Goals)?;
        let c = ipc::open_service::<WheelCommand>(&node, &n.sim_wheel_command(), Qos::Commands)?;
        Ok(Self {
            tick: ipc::publisher(&t, "tick")?,
            robot: ipc::publisher(&r, "robot")?,
            odometry: ipc::publisher(&o, "odometry")?,
            object: ipc::publisher(&b, "object")?,
            goal: ipc::publisher(&g, "goal")?,
            commands: ipc::subscriber(&c, "commands")?,
            _services: (t, r, o, b, g, c),
            _node: node,
        })
    }

    /// Publishes tick `seq`'s samples and the tick; returns the publish time.
    fn tick(&self, seq: u64, period_ns: u64) -> anyhow::Result<u64> {
        let stamp = (seq + 1) * period_ns;
        let robot = RobotState {
            stamp_ns: stamp,
            seq: seq + 1,
            pose: Pose2::new(-1.5, 0.0, 0.0),
            source: RobotSource::MotionCapture.code(),
            ..Default::default()
        };
        let published = now_ns();
        send!(self.robot, robot);
        send!(
            self.odometry,
            RobotState {
                source: RobotSource::Odometry.code(),
                ..robot
            }
        );
        send!(
            self.object,
            ObjectState {
                stamp_ns: stamp,
                seq: seq + 1,
                pose: Pose2::new(0.0, 0.0, 0.0),
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
                ..Default::default()
            }
        );
        if seq == 0 {
            send!(
                self.goal,
                PushGoal {
                    stamp_ns: stamp,
                    seq: 1,
                    id: 3,
                    pose: Pose2::new(1.5, 0.3, 0.0),
                    pos_tolerance: 0.05,
                    yaw_tolerance: 0.1,
                }
            );
        }
        send!(
            self.tick,
            LockstepTick {
                stamp_ns: stamp,
                seq,
                period_ns,
                last: 0,
                reserved: 0,
            }
        );
        Ok(published)
    }

    /// Waits for the command answering `seq`; returns it and its receive time.
    fn answer(&self, seq: u64, timeout: Duration) -> anyhow::Result<(WheelCommand, u64)> {
        let start = Instant::now();
        loop {
            while let Some(s) = self
                .commands
                .receive()
                .map_err(|e| anyhow::anyhow!("{e:?}"))?
            {
                let c = *s.payload();
                if c.seq == seq {
                    return Ok((c, now_ns()));
                }
                ensure!(c.seq < seq, "command seq {} while waiting for {seq}", c.seq);
            }
            ensure!(start.elapsed() < timeout, "no command for tick {seq}");
            std::hint::spin_loop();
        }
    }
}

/// Runs `ticks` lockstep ticks paced at `period_ns`; returns the latencies, ns.
fn run(ticks: u64, period_ns: u64, dir: &Path) -> anyhow::Result<Vec<u64>> {
    let prefix = unique_prefix("lockstep");
    let sim = FakeSim::open(&prefix)?;
    let period = format!("{}", period_ns as f64 * 1e-9);
    let mut daemon = Process::spawn(
        &binary("basepush-daemon", "basepushd")?,
        &["--prefix", &prefix, "--period", &period, "--lockstep"],
        &dir.join("basepushd.err"),
    )?;
    // Readiness in lockstep: the ports are open; give the process time to start.
    std::thread::sleep(Duration::from_millis(1000));
    let mut lat = Vec::with_capacity(ticks as usize);
    let t0 = now_ns();
    for seq in 0..ticks {
        let due = t0 + seq * period_ns;
        while now_ns() < due {
            std::thread::sleep(Duration::from_micros(200));
        }
        let published = sim.tick(seq, period_ns)?;
        let (cmd, received) = sim
            .answer(seq, Duration::from_secs(10))
            .with_context(|| daemon.stderr_text())?;
        ensure!(
            cmd.stamp_ns == (seq + 1) * period_ns,
            "command stamp {cmd:?}"
        );
        lat.push(received - published);
    }
    daemon.signal(Signal::SIGTERM)?;
    let status = daemon.wait(Duration::from_secs(10))?;
    ensure!(
        status.success(),
        "basepushd exited {status}:\n{}",
        daemon.stderr_text()
    );
    Ok(lat)
}

fn percentile(sorted: &[u64], q: f64) -> u64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn print(label: &str, lat: &mut [u64]) {
    lat.sort_unstable();
    println!(
        "{label}: {} cycles, sample-publish → command latency p50 {:.1} µs, p99 {:.1} µs, \
         max {:.1} µs",
        lat.len(),
        percentile(lat, 0.5) as f64 / 1e3,
        percentile(lat, 0.99) as f64 / 1e3,
        lat[lat.len() - 1] as f64 / 1e3
    );
}

#[test]
fn every_lockstep_tick_is_answered_by_its_command() -> anyhow::Result<()> {
    let dir = scratch_dir("daemon-lockstep")?;
    let mut lat = run(300, 10_000_000, &dir)?;
    print("lockstep 10 ms, 300 ticks", &mut lat);
    Ok(())
}

#[test]
#[ignore = "benchmark: 10,000 cycles at 10 ms take 100 s"]
fn latency_benchmark_10k_cycles_at_10_ms() -> anyhow::Result<()> {
    let dir = scratch_dir("daemon-latency")?;
    let mut lat = run(10_000, 10_000_000, &dir)?;
    print("latency benchmark, lockstep 10 ms", &mut lat);
    Ok(())
}
