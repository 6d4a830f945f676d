//! A stand-in for perception and the operator, as a process of its own so that a test
//! can run it as another user (`setpriv --reuid … --regid …`): for `--duration`
//! seconds it publishes, every 10 ms, a robot at (-1.5, 0, 0) on the motion-capture
//! and odometry services, a tracked box at the origin, and after 0.5 s one goal
//! (`--goal-id`, box to (1.5, 0.3, 0); 0: none), all under `--prefix`, on the
//! iceoryx2 configuration that `./config/iceoryx2.toml` of its working directory
//! selects. `--only-goal`: the goal and nothing else (the simulator is perception).
//! `--flood-object`: after the goal, object samples as fast as it can send them
//! (robot and odometry stay at 100 Hz).
//!
//! Exit status: 0 when everything was published, 3 when iceoryx2 refused the node, a
//! service or a publisher (the error, with iceoryx2's reason, on stderr), 2 on bad
//! arguments.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;

use anyhow::{Context, bail};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{
    ObjectSource, ObjectState, Pose2, PushGoal, RobotSource, RobotState, ServiceNames,
};

/// Exit status when iceoryx2 refuses this process its resources.
const REFUSED: u8 = 3;

struct Args {
    prefix: String,
    duration: Duration,
    goal_id: u64,
    only_goal: bool,
    flood_object: bool,
}

fn parse() -> anyhow::Result<Args> {
    let mut prefix = None;
    let mut duration = Duration::from_secs(2);
    let mut goal_id = 1;
    let (mut only_goal, mut flood_object) = (false, false);
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        match flag.as_str() {
            "--only-goal" => {
                only_goal = true;
                continue;
            }
            "--flood-object" => {
                flood_object = true;
                continue;
            }
            _ => {}
        }
        let value = it.next().with_context(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--prefix" => prefix = Some(value),
            "--duration" => {
                let s: f64 = value.parse().context("--duration: seconds")?;
                if !(0.0..=3600.0).contains(&s) {
                    bail!("--duration {s}: allowed 0–3600 s");
                }
                duration = Duration::from_secs_f64(s);
            }
            "--goal-id" => goal_id = value.parse().context("--goal-id: an integer")?,
            other => bail!("unknown flag {other}"),
        }
    }
    Ok(Args {
        prefix: prefix.context("--prefix is required")?,
        duration,
        goal_id,
        only_goal,
        flood_object,
    })
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("basepush-test-publisher: {e:#}");
            return ExitCode::from(2);
        }
    };
    let n = ServiceNames::new(&args.prefix);
    // Every iceoryx2 set-up step: a failure here is iceoryx2 (the kernel) refusing us.
    let only_goal = args.only_goal;
    let setup = || -> Result<_, ipc::IpcError> {
        let node = ipc::create_node(&format!("test-publisher-{}", std::process::id()), false)?;
        let rob_s = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
        let odo_s = ipc::open_service::<RobotState>(&node, &n.robot_odometry(), Qos::Samples)?;
        let obj_s = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
        let goal_s = ipc::open_service::<PushGoal>(&node, &n.push_goal(), Qos::Goals)?;
        // robot, odometry and object admit one publisher each: take them only when
        // this process is the perception
        let states = if only_goal {
            None
        } else {
            Some((
                ipc::publisher(&rob_s, "robot")?,
                ipc::publisher(&odo_s, "odometry")?,
                ipc::publisher(&obj_s, "object")?,
            ))
        };
        let goal = ipc::publisher(&goal_s, "goal")?;
        Ok((node, (rob_s, odo_s, obj_s, goal_s), states, goal))
    };
    let (_node, _services, states, goal) = match setup() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("basepush-test-publisher: refused: {e}");
            return ExitCode::from(REFUSED);
        }
    };

    let start = Instant::now();
    let (mut seq, mut goal_sent) = (0u64, args.goal_id == 0);
    let mut next_tick = Instant::now();
    while start.elapsed() < args.duration {
        let t = monotonic_ns();
        let tick = Instant::now() >= next_tick;
        if let Some((robot, odometry, object)) = &states
            && (tick || (args.flood_object && goal_sent))
        {
            seq += 1;
            let o = ObjectState {
                stamp_ns: t,
                seq,
                pose: Pose2::new(0.0, 0.0, 0.0),
                valid: 1,
                source: ObjectSource::MotionCapture.code(),
                ..Default::default()
            };
            let mut sent = ipc::send(object, o).map(|_| ());
            if tick {
                let r = RobotState {
                    stamp_ns: t,
                    seq,
                    pose: Pose2::new(-1.5, 0.0, 0.0),
                    source: RobotSource::MotionCapture.code(),
                    ..Default::default()
                };
                let odo = RobotState {
                    source: RobotSource::Odometry.code(),
                    ..r
                };
                sent = sent
                    .and_then(|_| ipc::send(robot, r))
                    .and_then(|_| ipc::send(odometry, odo))
                    .map(|_| ());
            }
            if let Err(e) = sent {
                eprintln!("basepush-test-publisher: sending: {e:?}");
                return ExitCode::FAILURE;
            }
        }
        if !goal_sent && start.elapsed() >= Duration::from_millis(500) {
            let g = PushGoal {
                stamp_ns: t,
                seq: 1,
                id: args.goal_id,
                pose: Pose2::new(1.5, 0.3, 0.0),
                pos_tolerance: 0.05,
                yaw_tolerance: 0.1,
            };
            if let Err(e) = ipc::send(&goal, g) {
                eprintln!("basepush-test-publisher: sending the goal: {e:?}");
                return ExitCode::FAILURE;
            }
            goal_sent = true;
        }
        if tick {
            // A subscriber that joins later (a restarted daemon) gets the goal from
            // the service's history only when its publisher updates its
            // connections: the goal is sent once.
            let _ = goal.update_connections();
            next_tick += Duration::from_millis(10);
            // After a stall (SIGSTOP in the dropout test) resume the 100 Hz beat
            // instead of catching up in a burst.
            if Instant::now() > next_tick + Duration::from_millis(100) {
                next_tick = Instant::now();
            }
        }
        if !(args.flood_object && goal_sent) {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    ExitCode::SUCCESS
}
