//! Helpers of the process-level tests in `tests/tests/`: they start the real binaries
//! over real shared memory.
//!
//! # How the binaries are found
//!
//! Cargo builds a package's own binaries for its integration tests, not those of
//! other packages. [`binary`] (and [`library_dir`] for a shared library) therefore
//! runs `cargo build -p <package> --bin <name>`
//! once per test process, with the `cargo` that runs the tests (`$CARGO`), into the
//! target directory and profile of the running test executable (derived from its own
//! path, `target/<profile>/deps/…`), and returns `target/<profile>/<name>`. The
//! tests run one at a time (`--test-threads=1`) because they share `/dev/shm`; each
//! uses a service prefix of its own ([`unique_prefix`]) and kills what it started.

pub mod faults;
pub mod hostile;

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{
    CommandMode, LockstepTick, ObjectState, RobotState, ServiceNames, SimTruth, WheelCommand,
};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// The workspace root (the parent of this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// `target/<profile>` of the running test executable.
fn profile_dir() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the test executable")?;
    // target/<profile>/deps/<test>-<hash>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .context("the test executable is not in target/<profile>/deps")?;
    Ok(dir.to_path_buf())
}

static BUILT: OnceLock<Mutex<Vec<(String, PathBuf)>>> = OnceLock::new();

/// Runs `cargo build -p <package> <what…>` (once per test process and `key`) into the
/// target directory and profile of the running test executable; returns
/// `target/<profile>`.
fn build_once(key: &str, package: &str, what: &[&str]) -> anyhow::Result<PathBuf> {
    let built = BUILT.get_or_init(|| Mutex::new(Vec::new()));
    let mut built = built
        .lock()
        .map_err(|_| anyhow::anyhow!("build lock poisoned"))?;
    if let Some((_, p)) = built.iter().find(|(n, _)| n == key) {
        return Ok(p.clone());
    }
    let dir = profile_dir()?;
    let profile = dir
        .file_name()
        .and_then(|s| s.to_str())
        .context("target/<profile> has no name")?
        .to_owned();
    let target = dir.parent().context("target/<profile> has no parent")?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let mut cmd = Command::new(&cargo);
    cmd.current_dir(workspace_root())
        .args(["build", "--quiet", "-p", package])
        .args(what)
        .env("CARGO_TARGET_DIR", target);
    match profile.as_str() {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    let shown = format!("cargo build -p {package} {}", what.join(" "));
    let status = cmd.status().with_context(|| format!("running {shown}"))?;
    if !status.success() {
        bail!("`{shown}` failed: {status}");
    }
    built.push((key.to_owned(), dir.clone()));
    Ok(dir)
}

/// Builds (once per test process) and returns the binary `name` of `package`.
pub fn binary(package: &str, name: &str) -> anyhow::Result<PathBuf> {
    let path = build_once(&format!("bin:{name}"), package, &["--bin", name])?.join(name);
    if !path.exists() {
        bail!("{} does not exist after the build", path.display());
    }
    Ok(path)
}

/// Builds (once per test process) the library of `package` (a `cdylib` such as
/// `basepush-capi`'s `libbasepush_capi.so`) and returns the directory it is in.
pub fn library_dir(package: &str) -> anyhow::Result<PathBuf> {
    build_once(&format!("lib:{package}"), package, &["--lib"])
}

/// The `basepush-sim` binary.
pub fn sim_binary() -> anyhow::Result<PathBuf> {
    binary("basepush-hal", "basepush-sim")
}

/// The example scenario of the process tests, relative to the workspace root (where
/// [`Process::spawn`] starts every process).
pub const SCENARIO: &str = "config/scenarios/tiago-box.toml";

/// Starts `basepush-sim --mode MODE --scenario SCENARIO --prefix PREFIX EXTRA…`, its
/// stderr in `stderr`.
pub fn spawn_sim(
    mode: &str,
    prefix: &str,
    extra: &[&str],
    stderr: &Path,
) -> anyhow::Result<Process> {
    let mut args = vec!["--mode", mode, "--scenario", SCENARIO, "--prefix", prefix];
    args.extend_from_slice(extra);
    Process::spawn(&sim_binary()?, &args, stderr)
}

/// A service prefix no other test (or test process) uses: `t<pid>_<tag>_<n>`.
pub fn unique_prefix(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}_{tag}_{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A scratch directory for one test, emptied first.
pub fn scratch_dir(name: &str) -> anyhow::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("basepush-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// A started process whose stderr goes to a file; killed when dropped.
pub struct Process {
    child: Child,
    stderr: PathBuf,
    status: Option<ExitStatus>,
}

impl Process {
    /// Starts `program args…` in the workspace root, stderr to `stderr`.
    pub fn spawn(program: &Path, args: &[&str], stderr: &Path) -> anyhow::Result<Self> {
        Self::spawn_in(&workspace_root(), program, args, stderr)
    }

    /// Starts `program args…` in the working directory `cwd` (iceoryx2 reads
    /// `./config/iceoryx2.toml` from it), stderr to `stderr`.
    pub fn spawn_in(
        cwd: &Path,
        program: &Path,
        args: &[&str],
        stderr: &Path,
    ) -> anyhow::Result<Self> {
        let err = File::create(stderr).with_context(|| format!("creating {}", stderr.display()))?;
        let child = Command::new(program)
            .args(args)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .with_context(|| format!("starting {}", program.display()))?;
        Ok(Self {
            child,
            stderr: stderr.to_path_buf(),
            status: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal`.
    pub fn signal(&self, signal: nix::sys::signal::Signal) -> anyhow::Result<()> {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, signal).context("sending a signal")
    }

    /// Waits up to `timeout` for the exit; kills the process and fails after it.
    pub fn wait(&mut self, timeout: Duration) -> anyhow::Result<ExitStatus> {
        if let Some(s) = self.status {
            return Ok(s);
        }
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().context("waiting for the process")? {
                self.status = Some(s);
                return Ok(s);
            }
            if start.elapsed() > timeout {
                let _ = self.child.kill();
                let _ = self.child.wait();
                bail!(
                    "the process did not exit within {timeout:?}; stderr:\n{}",
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The exit status if the process has exited, without waiting.
    pub fn exited(&mut self) -> anyhow::Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait().context("polling the process")?;
        }
        Ok(self.status)
    }

    /// Everything written to stderr so far.
    pub fn stderr_text(&self) -> String {
        let mut s = String::new();
        if let Ok(mut f) = File::open(&self.stderr) {
            let _ = f.read_to_string(&mut s);
        }
        s
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The services a [`Controller`] keeps open.
type Services = (
    IpcPubSub<LockstepTick>,
    IpcPubSub<SimTruth>,
    IpcPubSub<RobotState>,
    IpcPubSub<RobotState>,
    IpcPubSub<ObjectState>,
    IpcPubSub<WheelCommand>,
);

/// A test-side controller: the other end of a simulator's services.
pub struct Controller {
    /// Lockstep ticks.
    pub ticks: IpcSubscriber<LockstepTick>,
    /// Ground truth.
    pub truth: IpcSubscriber<SimTruth>,
    /// Robot motion capture.
    pub mocap: IpcSubscriber<RobotState>,
    /// Wheel odometry.
    pub odometry: IpcSubscriber<RobotState>,
    /// Box motion capture.
    pub object: IpcSubscriber<ObjectState>,
    /// Wheel commands to the simulator.
    pub commands: IpcPublisher<WheelCommand>,
    _services: Services,
    _node: IpcNode,
}

impl Controller {
    /// Opens every simulator service under `prefix` (creating them if the simulator
    /// is not up yet).
    pub fn open(prefix: &str) -> anyhow::Result<Self> {
        let n = ServiceNames::new(prefix);
        let node = ipc::create_node(&format!("test-controller-{prefix}"), false)?;
        let tick_s = ipc::open_service::<LockstepTick>(&node, &n.sim_tick(), Qos::Ticks)?;
        let truth_s = ipc::open_service::<SimTruth>(&node, &n.sim_truth(), Qos::Samples)?;
        let mocap_s = ipc::open_service::<RobotState>(&node, &n.robot_state(), Qos::Samples)?;
        let odo_s = ipc::open_service::<RobotState>(&node, &n.robot_odometry(), Qos::Samples)?;
        let obj_s = ipc::open_service::<ObjectState>(&node, &n.object_state(), Qos::Samples)?;
        let cmd_s =
            ipc::open_service::<WheelCommand>(&node, &n.sim_wheel_command(), Qos::Commands)?;
        Ok(Self {
            ticks: ipc::subscriber(&tick_s, "tick")?,
            truth: ipc::subscriber(&truth_s, "truth")?,
            mocap: ipc::subscriber(&mocap_s, "mocap")?,
            odometry: ipc::subscriber(&odo_s, "odometry")?,
            object: ipc::subscriber(&obj_s, "object")?,
            commands: ipc::publisher(&cmd_s, "commands")?,
            _services: (tick_s, truth_s, mocap_s, odo_s, obj_s, cmd_s),
            _node: node,
        })
    }

    /// Waits up to `timeout` for the next lockstep tick.
    pub fn next_tick(&self, timeout: Duration) -> anyhow::Result<LockstepTick> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.ticks.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
                return Ok(*s.payload());
            }
            if start.elapsed() > timeout {
                bail!("no lockstep tick within {timeout:?}");
            }
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    /// Sends a drive command of body velocities `(v, ω)` answering tick `seq`.
    pub fn drive(&self, seq: u64, stamp_ns: u64, v: f64, omega: f64) -> anyhow::Result<()> {
        let robot = basepush_dynamics::RobotParams::pmb2();
        let (left, right) = robot.wheels_from_body(v, omega);
        self.send(WheelCommand {
            stamp_ns,
            seq,
            left,
            right,
            mode: CommandMode::Drive.code(),
            reserved: 0,
        })
    }

    /// Sends `cmd` as it is.
    pub fn send(&self, cmd: WheelCommand) -> anyhow::Result<()> {
        ipc::send(&self.commands, cmd).map_err(|e| anyhow::anyhow!("sending a command: {e:?}"))?;
        Ok(())
    }

    /// Every pending sample of `sub`.
    pub fn drain<T: Copy + core::fmt::Debug + ZeroCopySend + 'static>(
        sub: &IpcSubscriber<T>,
    ) -> anyhow::Result<Vec<T>> {
        let mut v = Vec::new();
        while let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
            v.push(*s.payload());
        }
        Ok(v)
    }
}

/// Nodes named `name` that iceoryx2 knows of: (alive, dead).
pub fn nodes_named(name: &str) -> anyhow::Result<(usize, usize)> {
    let (mut alive, mut dead) = (0, 0);
    let matches = |d: &Option<iceoryx2::node::NodeDetails>| {
        d.as_ref()
            .is_some_and(|d| d.name().as_bytes() == name.as_bytes())
    };
    IpcNode::list(Config::global_config(), |state| {
        match &state {
            NodeState::Alive(v) if matches(v.details()) => alive += 1,
            NodeState::Dead(v) if matches(v.details()) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing iceoryx2 nodes: {e:?}"))?;
    Ok((alive, dead))
}

/// Writes `dir/config/iceoryx2.toml` that moves iceoryx2's root directory into
/// `dir/iox2/` and returns that configuration for the test's own nodes
/// (`NodeBuilder::new().config(..)`) with the file's path: basepush processes use
/// it when their environment names it in
/// [`ICEORYX2_CONFIG_ENV`](basepush_ipc_types::ipc::ICEORYX2_CONFIG_ENV) (they never
/// pick up a file from their working directory). The test then owns the root's modes.
pub fn private_iceoryx2_root(dir: &Path) -> anyhow::Result<(Config, PathBuf)> {
    let root = dir.join("iox2");
    let cfg_dir = dir.join("config");
    std::fs::create_dir_all(&cfg_dir).with_context(|| format!("creating {}", cfg_dir.display()))?;
    let file = cfg_dir.join("iceoryx2.toml");
    std::fs::write(
        &file,
        format!("[global]\nroot-path = \"{}/\"\n", root.display()),
    )
    .with_context(|| format!("writing {}", file.display()))?;
    let path = iceoryx2::prelude::FilePath::new(file.as_os_str().as_encoded_bytes())
        .map_err(|e| anyhow::anyhow!("{}: not an iceoryx2 file path: {e:?}", file.display()))?;
    let config = Config::from_file(&path)
        .map_err(|e| anyhow::anyhow!("loading {}: {e:?}", file.display()))?;
    Ok((config, file))
}
