//! Harness of the ROS end-to-end tests: a real roscore on a loopback port of its own,
//! the rospy stand-in for the Tiago base (`fake_tiago_base.py`), the bridge binary, and
//! an iceoryx2 node playing the daemon; [`dds`] holds the ROS 2 parts (Cyclone DDS
//! base, network namespace). Every process started here is killed by its own id (or
//! process group, for roscore and its children) when its guard drops.

#![allow(dead_code)]

pub mod checks;
pub mod dds;

use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{BridgeHeartbeat, CommandMode, RobotState, ServiceNames, WheelCommand};
use std::io::{BufRead, BufReader};
use std::net::{TcpListener, TcpStream};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The tests start processes and measure timing: one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Holds the test lock (poison from an earlier failed test is ignored).
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Installs Debian's ROS 1 packages when missing (scripts/install-ros.sh).
pub fn ensure_ros() {
    let status = Command::new("bash")
        .arg(repo().join("scripts/install-ros.sh"))
        .status()
        .expect("run scripts/install-ros.sh");
    assert!(status.success(), "scripts/install-ros.sh failed: {status}");
}

/// A loopback port for one test's master: 11311 + 8·(pid mod 1000) + slot, moved on
/// while something else listens there.
pub fn free_port(slot: u16) -> u16 {
    let base = 11311 + 8 * (std::process::id() % 1000) as u16 + slot;
    (base..base + 4000)
        .find(|p| TcpListener::bind(("127.0.0.1", *p)).is_ok())
        .expect("a free port")
}

/// A scratch directory (ROS_HOME, logs) for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("basepush-bridge-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// ROS environment of one test.
#[derive(Clone)]
pub struct RosEnv {
    pub port: u16,
    pub home: PathBuf,
}

impl RosEnv {
    pub fn uri(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }

    pub fn apply(&self, cmd: &mut Command) {
        cmd.env("ROS_MASTER_URI", self.uri())
            .env("ROS_IP", "127.0.0.1")
            .env_remove("ROS_HOSTNAME")
            .env("ROS_HOME", &self.home)
            .env("ROS_LOG_DIR", self.home.join("log"))
            .env("PYTHONUNBUFFERED", "1");
    }
}

/// Sends `sig` to a process (or, negated, a process group) we started.
pub fn signal(pid: i32, sig: i32) {
    // SAFETY: plain kill(2) on an id of our own child.
    unsafe {
        libc::kill(pid, sig);
    }
}

/// Waits up to `t` for a child to exit; its status if it did.
pub fn wait_exit(child: &mut Child, t: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + t;
    while Instant::now() < end {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

/// A real roscore (roslaunch + rosmaster + rosout) in a process group of its own.
pub struct Roscore {
    child: Child,
}

impl Roscore {
    pub fn start(env: &RosEnv) -> Self {
        let mut cmd = Command::new("roscore");
        cmd.arg("-p").arg(env.port.to_string()).process_group(0);
        env.apply(&mut cmd);
        let log = std::fs::File::create(env.home.join(format!("roscore-{}.log", monotonic_ns())))
            .expect("roscore log");
        let child = cmd
            .stdout(log.try_clone().expect("log fd"))
            .stderr(log)
            .spawn()
            .expect("start roscore (is python3-roslaunch installed?)");
        let end = Instant::now() + Duration::from_secs(30);
        while TcpStream::connect(("127.0.0.1", env.port)).is_err() {
            assert!(
                Instant::now() < end,
                "roscore did not listen on {}",
                env.port
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Self { child }
    }

    /// SIGINT to the group (roscore's own clean shutdown), then SIGKILL if needed.
    pub fn stop(&mut self) {
        let pgid = self.child.id() as i32;
        signal(-pgid, libc::SIGINT);
        if wait_exit(&mut self.child, Duration::from_secs(10)).is_none() {
            signal(-pgid, libc::SIGKILL);
            let _ = self.child.wait();
        }
        // rosmaster may outlive roslaunch for a moment.
        std::thread::sleep(Duration::from_millis(200));
        signal(-pgid, libc::SIGKILL);
    }
}

impl Drop for Roscore {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.stop();
        }
    }
}

/// What the rospy base printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BaseEvent {
    /// A Twist arrived at monotonic `t_ns`.
    Twist { t_ns: u64, v: f64, w: f64 },
    /// Odometry number `seq` was sent with ROS stamp `stamp_ns`.
    Odom { seq: u64, stamp_ns: u64 },
}

/// The rospy stand-in for the Tiago base.
pub struct FakeBase {
    child: Child,
    events: Arc<Mutex<Vec<BaseEvent>>>,
    ready: Arc<Mutex<bool>>,
}

impl FakeBase {
    pub fn start(env: &RosEnv, cmd_topic: &str) -> Self {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fake_tiago_base.py");
        // Debian's rospy lives in /usr/lib/python3: another python3 first on PATH
        // (pyenv, a venv) would not see it.
        let mut cmd = Command::new("/usr/bin/python3");
        cmd.arg(script).arg("--cmd-topic").arg(cmd_topic);
        env.apply(&mut cmd);
        Self::spawn(cmd, &env.home)
    }

    /// Starts a stand-in base (`cmd`, which prints the lines `fake_tiago_base.py`
    /// prints) with its stderr in `home`, and waits for its `ready`.
    pub fn spawn(mut cmd: Command, home: &Path) -> Self {
        let log = std::fs::File::create(home.join(format!("base-{}.log", monotonic_ns())))
            .expect("base log");
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("start the stand-in base");
        let out = child.stdout.take().expect("piped stdout");
        let events = Arc::new(Mutex::new(Vec::new()));
        let ready = Arc::new(Mutex::new(false));
        {
            let events = Arc::clone(&events);
            let ready = Arc::clone(&ready);
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    let f: Vec<&str> = line.split_whitespace().collect();
                    let ev = match f.as_slice() {
                        ["ready"] => {
                            *ready.lock().unwrap() = true;
                            continue;
                        }
                        ["twist", t, v, w] => BaseEvent::Twist {
                            t_ns: t.parse().unwrap(),
                            v: v.parse().unwrap(),
                            w: w.parse().unwrap(),
                        },
                        ["odom", s, st] => BaseEvent::Odom {
                            seq: s.parse().unwrap(),
                            stamp_ns: st.parse().unwrap(),
                        },
                        _ => continue,
                    };
                    events.lock().unwrap().push(ev);
                }
            });
        }
        let base = Self {
            child,
            events,
            ready,
        };
        wait_for(
            "the stand-in base to start",
            Duration::from_secs(30),
            || *base.ready.lock().unwrap(),
        );
        base
    }

    /// Every Twist received so far: (monotonic ns, v, ω).
    pub fn twists(&self) -> Vec<(u64, f64, f64)> {
        self.events
            .lock()
            .unwrap()
            .iter()
            .filter_map(|e| match *e {
                BaseEvent::Twist { t_ns, v, w } => Some((t_ns, v, w)),
                BaseEvent::Odom { .. } => None,
            })
            .collect()
    }

    /// Odometry messages sent so far.
    pub fn odom_count(&self) -> usize {
        self.events
            .lock()
            .unwrap()
            .iter()
            .filter(|e| matches!(e, BaseEvent::Odom { .. }))
            .count()
    }

    pub fn stop(&mut self) {
        signal(self.child.id() as i32, libc::SIGKILL);
        let _ = self.child.wait();
    }
}

impl Drop for FakeBase {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The bridge binary under test.
pub struct Bridge {
    pub child: Child,
    pub log: PathBuf,
}

impl Bridge {
    /// Starts the bridge with the shipped configuration, its command timeout set to
    /// `command_timeout_s`.
    pub fn start(env: &RosEnv, prefix: &str, command_timeout_s: f64, extra: &[&str]) -> Self {
        let mut args = vec!["--master-uri".to_string(), env.uri()];
        args.extend(extra.iter().map(|s| s.to_string()));
        Self::spawn(&env.home, prefix, command_timeout_s, &[], &args, |cmd| {
            env.apply(cmd);
        })
    }

    /// Starts the bridge with the shipped configuration (command timeout
    /// `command_timeout_s`, each `(from, to)` of `edits` replaced), `--prefix prefix`,
    /// `args`, in `home`; `setup` adds the environment.
    pub fn spawn(
        home: &Path,
        prefix: &str,
        command_timeout_s: f64,
        edits: &[(&str, &str)],
        args: &[String],
        setup: impl FnOnce(&mut Command),
    ) -> Self {
        let shipped = std::fs::read_to_string(repo().join("config/tiago-bridge.toml"))
            .expect("read config/tiago-bridge.toml");
        let key = "command_timeout_s = 0.2\n";
        assert!(shipped.contains(key), "the shipped timeout moved");
        let mut text =
            shipped.replace(key, &format!("command_timeout_s = {command_timeout_s:?}\n"));
        for (from, to) in edits {
            assert!(text.contains(from), "the shipped config lacks {from:?}");
            text = text.replace(from, to);
        }
        let config = home.join(format!("bridge-{}.toml", monotonic_ns()));
        std::fs::write(&config, text).expect("write the bridge config");
        let log = home.join(format!("bridge-{}.log", monotonic_ns()));
        let file = std::fs::File::create(&log).expect("bridge log");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_basepush-tiago-bridge"));
        cmd.arg("--config")
            .arg(&config)
            .arg("--prefix")
            .arg(prefix)
            .args(args)
            // No iceoryx2.toml in the CWD (iceoryx2 searches config/ relative to it).
            .current_dir(home);
        setup(&mut cmd);
        let child = cmd
            .stdout(file.try_clone().expect("log fd"))
            .stderr(file)
            .spawn()
            .expect("start basepush-tiago-bridge");
        Self { child, log }
    }

    /// SIGKILL, and reap it.
    pub fn kill(&mut self) {
        signal(self.child.id() as i32, libc::SIGKILL);
        let _ = self.child.wait();
    }

    /// SIGTERM and wait for the exit status.
    pub fn terminate(&mut self) -> std::process::ExitStatus {
        signal(self.child.id() as i32, libc::SIGTERM);
        wait_exit(&mut self.child, Duration::from_secs(10))
            .unwrap_or_else(|| panic!("bridge ignored SIGTERM; log:\n{}", self.log_text()))
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            signal(self.child.id() as i32, libc::SIGKILL);
            let _ = self.child.wait();
        }
    }
}

/// The daemon's side of the iceoryx2 services.
pub struct Daemon {
    // Ports first: fields drop in order, ports before the node.
    /// The one command publisher the service admits; `None` once released.
    commands: Option<IpcPublisher<WheelCommand>>,
    odometry: IpcSubscriber<RobotState>,
    heartbeat: IpcSubscriber<BridgeHeartbeat>,
    _node: IpcNode,
    seq: u64,
    pub last_heartbeat: Option<BridgeHeartbeat>,
}

impl Daemon {
    pub fn new(prefix: &str) -> Self {
        let names = ServiceNames::new(prefix);
        let node = ipc::create_node("bridge-test-daemon", false).expect("iceoryx2 node");
        let (c, o, h) = (
            names.tiago_wheel_command(),
            names.robot_odometry(),
            names.tiago_heartbeat(),
        );
        let cs = ipc::open_service::<WheelCommand>(&node, &c, Qos::Commands).expect("service");
        let os = ipc::open_service::<RobotState>(&node, &o, Qos::Samples).expect("service");
        let hs = ipc::open_service::<BridgeHeartbeat>(&node, &h, Qos::Samples).expect("service");
        let commands = Some(ipc::publisher(&cs, &c).expect("command publisher"));
        let odometry = ipc::subscriber(&os, &o).expect("odometry subscriber");
        let heartbeat = ipc::subscriber(&hs, &h).expect("heartbeat subscriber");
        Self {
            commands,
            odometry,
            heartbeat,
            _node: node,
            seq: 0,
            last_heartbeat: None,
        }
    }

    /// Only watches the bridge (heartbeat, odometry): the command service admits one
    /// publisher, which a real daemon or HAL then takes.
    pub fn watch(prefix: &str) -> Self {
        let mut d = Self::new(prefix);
        d.release_commands();
        d
    }

    /// Gives up the command publisher, for a real daemon or HAL to take.
    pub fn release_commands(&mut self) {
        self.commands = None;
    }

    /// Publishes a Drive command; returns its stamp (monotonic ns at publish).
    pub fn drive(&mut self, left: f64, right: f64) -> u64 {
        self.send(left, right, CommandMode::Drive)
    }

    pub fn send(&mut self, left: f64, right: f64, mode: CommandMode) -> u64 {
        self.seq += 1;
        let stamp = monotonic_ns();
        let cmd = WheelCommand {
            stamp_ns: stamp,
            seq: self.seq,
            left,
            right,
            mode: mode.code(),
            reserved: 0,
        };
        self.commands
            .as_ref()
            .expect("the command publisher was released")
            .send_copy(cmd)
            .expect("publish command");
        stamp
    }

    /// Publishes a raw command (for rejection tests).
    pub fn send_raw(&mut self, cmd: WheelCommand) {
        self.commands
            .as_ref()
            .expect("the command publisher was released")
            .send_copy(cmd)
            .expect("publish command");
    }

    /// Every RobotState waiting, with our receipt time.
    pub fn odometry(&mut self) -> Vec<(u64, RobotState)> {
        let mut out = Vec::new();
        while let Some(s) = self.odometry.receive().expect("receive odometry") {
            out.push((monotonic_ns(), *s.payload()));
        }
        out
    }

    /// The newest heartbeat (also kept in `last_heartbeat`).
    pub fn heartbeat(&mut self) -> Option<BridgeHeartbeat> {
        while let Some(s) = self.heartbeat.receive().expect("receive heartbeat") {
            self.last_heartbeat = Some(*s.payload());
        }
        self.last_heartbeat
    }

    /// Waits until a heartbeat satisfies `pred`.
    pub fn wait_heartbeat(
        &mut self,
        what: &str,
        t: Duration,
        pred: impl Fn(&BridgeHeartbeat) -> bool,
    ) -> BridgeHeartbeat {
        let end = Instant::now() + t;
        loop {
            if let Some(h) = self.heartbeat()
                && pred(&h)
            {
                return h;
            }
            assert!(
                Instant::now() < end,
                "timed out waiting for {what}; last heartbeat {:?}",
                self.last_heartbeat
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Polls `cond` every 10 ms for up to `t`; panics naming `what` on timeout.
pub fn wait_for(what: &str, t: Duration, mut cond: impl FnMut() -> bool) {
    let end = Instant::now() + t;
    while !cond() {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sleeps until monotonic time `t_ns`.
pub fn sleep_until(t_ns: u64) {
    let now = monotonic_ns();
    if t_ns > now {
        std::thread::sleep(Duration::from_nanos(t_ns - now));
    }
}

/// Percentile (nearest rank) of sorted values.
pub fn percentile(sorted: &[u64], p: f64) -> u64 {
    assert!(!sorted.is_empty());
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}
