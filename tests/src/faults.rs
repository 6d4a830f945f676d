//! Helpers of the fault suite (`tests/tests/faults_*.rs`, `docs/faults.md`): a seeded
//! random source, the observer of a daemon's inputs and outputs, the "no command while
//! an input is stale" check, and the figures each row reports.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::ensure;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcSubscriber, Qos};
use basepush_ipc_types::{
    CommandMode, ControllerStatus, ObjectState, RobotState, ServiceNames, SimTruth, WheelCommand,
};

pub use basepush_ipc_types::clock::monotonic_ns;

use crate::{Process, binary};

/// Whether the long soak was asked for (`BASEPUSH_SOAK=1`): the fault tests then use
/// their full sizes (≥ 50 kills per process, 10⁵ hostile samples) instead of CI's.
pub fn soak() -> bool {
    std::env::var_os("BASEPUSH_SOAK").is_some_and(|v| v != "0")
}

/// The seed of the fault tests: `BASEPUSH_FAULT_SEED`, else 17 (issue 17).
pub fn seed() -> u64 {
    std::env::var("BASEPUSH_FAULT_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(17)
}

/// A small seeded generator (SplitMix64): the fault moments are reproducible from the
/// printed seed, without a dependency.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform duration in `[lo, hi)`.
    pub fn duration(&mut self, lo: Duration, hi: Duration) -> Duration {
        let span = hi.saturating_sub(lo).as_nanos() as u64;
        let off = if span == 0 { 0 } else { self.next_u64() % span };
        lo + Duration::from_nanos(off)
    }
}

/// The median and the maximum of `values` (zero for none).
pub fn p50_max(values: &[Duration]) -> (Duration, Duration) {
    let mut v = values.to_vec();
    v.sort();
    let p50 = v.get(v.len() / 2).copied().unwrap_or_default();
    (p50, v.last().copied().unwrap_or_default())
}

/// Milliseconds of `d`, for printing.
pub fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The `basepush-test-publisher` binary (perception and operator stand-in).
pub fn publisher_binary() -> anyhow::Result<PathBuf> {
    binary("basepush-tests", "basepush-test-publisher")
}

/// The `basepushd` binary.
pub fn daemon_binary() -> anyhow::Result<PathBuf> {
    binary("basepush-daemon", "basepushd")
}

/// Starts `basepushd --prefix P --period 0.1 --realtime EXTRA…`.
pub fn spawn_daemon(prefix: &str, extra: &[&str], stderr: &Path) -> anyhow::Result<Process> {
    let mut args = vec!["--prefix", prefix, "--period", "0.1", "--realtime"];
    args.extend_from_slice(extra);
    Process::spawn(&daemon_binary()?, &args, stderr)
}

/// Starts the test publisher under `prefix` for `seconds`, with goal `goal_id` (0: no
/// goal) and `extra` flags.
pub fn spawn_publisher(
    prefix: &str,
    seconds: f64,
    goal_id: u64,
    extra: &[&str],
    stderr: &Path,
) -> anyhow::Result<Process> {
    let (secs, id) = (seconds.to_string(), goal_id.to_string());
    let mut args = vec![
        "--prefix",
        prefix,
        "--duration",
        secs.as_str(),
        "--goal-id",
        id.as_str(),
    ];
    args.extend_from_slice(extra);
    Process::spawn(&publisher_binary()?, &args, stderr)
}

/// Everything the observer saw, in arrival order.
#[derive(Debug, Default)]
pub struct Seen {
    /// Commands to the simulated base.
    pub commands: Vec<(Instant, WheelCommand)>,
    /// Controller status samples.
    pub status: Vec<(Instant, ControllerStatus)>,
    /// Stamps of the robot (motion-capture) samples.
    pub robot_stamps: Vec<u64>,
    /// Stamps of the valid object samples.
    pub object_stamps: Vec<u64>,
    /// The simulator's truth (only with [`Observer::open_with_truth`]).
    pub truths: Vec<SimTruth>,
}

/// The test's side of a daemon: its commands and status, and the perception samples
/// it is given (whoever publishes them).
pub struct Observer {
    commands: IpcSubscriber<WheelCommand>,
    status: IpcSubscriber<ControllerStatus>,
    /// The perception streams (none for [`Observer::open_outputs`]).
    states: Option<StateTaps>,
    /// The simulator's truth ([`Observer::open_with_truth`]).
    truth: Option<(IpcSubscriber<SimTruth>, IpcPubSub<SimTruth>)>,
    _services: (IpcPubSub<WheelCommand>, IpcPubSub<ControllerStatus>),
    _node: IpcNode,
    /// What was seen so far.
    pub seen: Seen,
}

/// The observer's subscriptions to the robot and object streams.
struct StateTaps {
    robot: IpcSubscriber<RobotState>,
    object: IpcSubscriber<ObjectState>,
    _services: (IpcPubSub<RobotState>, IpcPubSub<ObjectState>),
}

impl Observer {
    /// Opens the services under `prefix` (creating them if nobody is up yet).
    pub fn open(prefix: &str) -> anyhow::Result<Self> {
        Self::with_node(
            ipc::create_node(&format!("fault-observer-{prefix}"), false)?,
            prefix,
            true,
        )
    }

    /// As [`Observer::open`], and the simulator's truth too (`Seen::truths`): for a
    /// closed loop whose result is the box's true pose.
    pub fn open_with_truth(prefix: &str) -> anyhow::Result<Self> {
        let mut obs = Self::open(prefix)?;
        let name = ServiceNames::new(prefix).sim_truth();
        let service = ipc::open_service::<SimTruth>(&obs._node, &name, Qos::Samples)?;
        obs.truth = Some((ipc::subscriber(&service, "truth")?, service));
        Ok(obs)
    }

    /// As [`Observer::open`], but only the daemon's outputs (commands, status): for a
    /// test that holds an input service with settings of its own.
    pub fn open_outputs(prefix: &str) -> anyhow::Result<Self> {
        Self::with_node(
            ipc::create_node(&format!("fault-observer-{prefix}"), false)?,
            prefix,
            false,
        )
    }

    /// As [`Observer::open`], on the iceoryx2 configuration `config` instead of the
    /// global one (see [`crate::private_iceoryx2_root`]).
    pub fn open_in(config: &iceoryx2::config::Config, prefix: &str) -> anyhow::Result<Self> {
        let name = format!("fault-observer-{prefix}");
        let node_name = iceoryx2::prelude::NodeName::new(&name)
            .map_err(|e| anyhow::anyhow!("node name {name}: {e:?}"))?;
        let node = iceoryx2::prelude::NodeBuilder::new()
            .name(&node_name)
            .config(config)
            .create::<ipc::IpcService>()
            .map_err(|e| anyhow::anyhow!("creating node {name}: {e:?}"))?;
        Self::with_node(node, prefix, true)
    }

    fn with_node(node: IpcNode, prefix: &str, with_states: bool) -> anyhow::Result<Self> {
        let n = ServiceNames::new(prefix);
        let cmd_s =
            ipc::open_service::<WheelCommand>(&node, &n.sim_wheel_command(), Qos::Commands)?;
        let st_s =
            ipc::open_service::<ControllerStatus>(&node, &n.controller_status(), Qos::Samples)?;
        let states = if with_states {
            let rob_s = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
            let obj_s = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
            Some(StateTaps {
                robot: ipc::subscriber(&rob_s, "robot")?,
                object: ipc::subscriber(&obj_s, "object")?,
                _services: (rob_s, obj_s),
            })
        } else {
            None
        };
        Ok(Self {
            commands: ipc::subscriber(&cmd_s, "commands")?,
            status: ipc::subscriber(&st_s, "status")?,
            states,
            truth: None,
            _services: (cmd_s, st_s),
            _node: node,
            seen: Seen::default(),
        })
    }

    /// Takes every pending sample.
    pub fn drain(&mut self) -> anyhow::Result<()> {
        let e = |e| anyhow::anyhow!("receiving: {e:?}");
        let now = Instant::now();
        while let Some(s) = self.commands.receive().map_err(e)? {
            self.seen.commands.push((now, *s.payload()));
        }
        while let Some(s) = self.status.receive().map_err(e)? {
            self.seen.status.push((now, *s.payload()));
        }
        if let Some((truth, _)) = &self.truth {
            while let Some(s) = truth.receive().map_err(e)? {
                self.seen.truths.push(*s.payload());
            }
        }
        let Some(taps) = &self.states else {
            return Ok(());
        };
        while let Some(s) = taps.robot.receive().map_err(e)? {
            self.seen.robot_stamps.push(s.payload().stamp_ns);
        }
        while let Some(s) = taps.object.receive().map_err(e)? {
            if s.payload().valid == 1 {
                self.seen.object_stamps.push(s.payload().stamp_ns);
            }
        }
        Ok(())
    }

    /// Drains for `d`, every millisecond.
    pub fn watch(&mut self, d: Duration) -> anyhow::Result<()> {
        let start = Instant::now();
        while start.elapsed() < d {
            self.drain()?;
            std::thread::sleep(Duration::from_millis(1));
        }
        self.drain()
    }

    /// Drains every half millisecond until `until(seen)` holds (true) or `timeout`
    /// passes (false).
    pub fn watch_until(
        &mut self,
        timeout: Duration,
        mut until: impl FnMut(&Seen) -> bool,
    ) -> anyhow::Result<bool> {
        let start = Instant::now();
        loop {
            self.drain()?;
            if until(&self.seen) {
                return Ok(true);
            }
            if start.elapsed() > timeout {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }

    /// Drains until a command after `since` satisfies `pred` or `timeout` passes;
    /// returns how long after `since` it arrived.
    pub fn until_command(
        &mut self,
        since: Instant,
        timeout: Duration,
        pred: impl Fn(&WheelCommand) -> bool,
    ) -> anyhow::Result<Option<Duration>> {
        let mut from = self.seen.commands.len();
        loop {
            self.drain()?;
            if let Some((at, _)) = self.seen.commands[from..]
                .iter()
                .find(|(at, c)| *at >= since && pred(c))
            {
                return Ok(Some(at.duration_since(since)));
            }
            from = self.seen.commands.len();
            if since.elapsed() > timeout {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

/// A command that moves the base.
pub fn drives(c: &WheelCommand) -> bool {
    c.mode == CommandMode::Drive.code() && (c.left != 0.0 || c.right != 0.0)
}

/// Drive commands whose newest robot or object sample (by stamp, at or before the
/// command's stamp) is older than `stale_ns` or missing: (command stamp, robot age,
/// object age) of each. The daemon calls an input stale once it is older than its
/// `stale_*_periods` (3 periods), so `stale_ns` is that plus one period of slack for
/// the cycle that notices it.
pub fn stale_drives(seen: &Seen, stale_ns: u64) -> Vec<(u64, Option<u64>, Option<u64>)> {
    let mut robot = seen.robot_stamps.clone();
    let mut object = seen.object_stamps.clone();
    robot.sort_unstable();
    object.sort_unstable();
    let age = |v: &[u64], t: u64| {
        let i = v.partition_point(|&s| s <= t);
        (i > 0).then(|| t - v[i - 1])
    };
    seen.commands
        .iter()
        .map(|(_, c)| c)
        .filter(|c| drives(c))
        .filter_map(|c| {
            let (r, o) = (age(&robot, c.stamp_ns), age(&object, c.stamp_ns));
            let bad = |a: Option<u64>| a.is_none_or(|a| a > stale_ns);
            (bad(r) || bad(o)).then_some((c.stamp_ns, r, o))
        })
        .collect()
}

/// Fails unless no command moved the base on a stale input.
pub fn ensure_no_stale_drive(seen: &Seen, stale_ns: u64) -> anyhow::Result<()> {
    let bad = stale_drives(seen, stale_ns);
    ensure!(
        bad.is_empty(),
        "{} drive commands on a stale input (stamp, robot age, object age ns), first: {:?}",
        bad.len(),
        &bad[..bad.len().min(5)]
    );
    Ok(())
}
