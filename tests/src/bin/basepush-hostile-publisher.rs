//! A hostile publisher beside a lockstep simulator (fault matrix row "hostile
//! publisher", `tests/tests/faults_hostile.rs`). It tries the robot (motion capture)
//! and object services, which admit one publisher (the simulator's), and says
//! `refused robot` / `refused object` (or `admitted …`) on stderr; then for each
//! lockstep tick it sees it sends `--per-tick` hostile goals of
//! [`basepush_tests::hostile`], stamped relative to the tick, until `--count` are out;
//! then it prints `sent N` on stderr and exits 0. It exits 3 when
//! iceoryx2 refuses it a port, 2 on bad arguments, 1 when the ticks stop for 10 s.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{LockstepTick, ObjectState, PushGoal, RobotState, ServiceNames};
use basepush_tests::hostile::Hostile;

struct Args {
    prefix: String,
    count: u64,
    per_tick: u64,
    seed: u64,
}

fn parse() -> anyhow::Result<Args> {
    let (mut prefix, mut count, mut per_tick, mut seed) = (None, 10_000, 30, 17);
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().with_context(|| format!("{flag} needs a value"))?;
        let int = || -> anyhow::Result<u64> {
            value.parse().with_context(|| format!("{flag}: an integer"))
        };
        match flag.as_str() {
            "--prefix" => prefix = Some(value.clone()),
            "--count" => count = int()?,
            "--per-tick" => per_tick = int()?.max(1),
            "--seed" => seed = int()?,
            other => bail!("unknown flag {other}"),
        }
    }
    Ok(Args {
        prefix: prefix.context("--prefix is required")?,
        count,
        per_tick,
        seed,
    })
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("basepush-hostile-publisher: {e:#}");
            return ExitCode::from(2);
        }
    };
    let n = ServiceNames::new(&args.prefix);
    let setup = || -> Result<_, ipc::IpcError> {
        let node = ipc::create_node(&format!("hostile-{}", std::process::id()), false)?;
        let tick_s = ipc::open_service::<LockstepTick>(&node, &n.sim_tick(), Qos::Ticks)?;
        let rob_s = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
        let obj_s = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
        let goal_s = ipc::open_service::<PushGoal>(&node, &n.push_goal(), Qos::Goals)?;
        let ticks = ipc::subscriber(&tick_s, "tick")?;
        let goal = ipc::publisher(&goal_s, "goal")?;
        // The robot and object services admit one publisher, the simulator's: a second
        // one must be refused. Say so; the goal service takes the hostile samples.
        for (what, refused) in [
            ("robot", ipc::publisher(&rob_s, "robot").is_err()),
            ("object", ipc::publisher(&obj_s, "object").is_err()),
        ] {
            if refused {
                eprintln!("refused {what}");
            } else {
                eprintln!("admitted {what}");
            }
        }
        Ok((node, (tick_s, rob_s, obj_s, goal_s), ticks, goal))
    };
    let (_node, _services, ticks, goal) = match setup() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("basepush-hostile-publisher: refused: {e}");
            return ExitCode::from(3);
        }
    };
    let mut hostile = Hostile::new(args.seed);
    let (mut sent, mut last_tick) = (0u64, Instant::now());
    while sent < args.count {
        let tick = match ipc::receive_latest(&ticks) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("basepush-hostile-publisher: receiving ticks: {e:?}");
                return ExitCode::FAILURE;
            }
        };
        let Some(tick) = tick else {
            if last_tick.elapsed() > Duration::from_secs(10) {
                eprintln!("basepush-hostile-publisher: no tick for 10 s; sent {sent}");
                return ExitCode::FAILURE;
            }
            std::thread::sleep(Duration::from_micros(100));
            continue;
        };
        last_tick = Instant::now();
        for _ in 0..args.per_tick.min(args.count - sent) {
            if let Err(e) = ipc::send(&goal, hostile.goal(tick.stamp_ns)) {
                eprintln!("basepush-hostile-publisher: sending: {e:?}");
                return ExitCode::FAILURE;
            }
            sent += 1;
        }
    }
    eprintln!("sent {sent}");
    ExitCode::SUCCESS
}
