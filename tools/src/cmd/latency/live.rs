//! The live run: the schedule published into a running basepushd at its times, the
//! daemon's commands collected meanwhile, and the report computed from both.

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcNode, IpcPubSub, IpcPublisher, IpcSubscriber, Qos};
use basepush_ipc_types::{ObjectState, PushGoal, RobotState, ServiceNames, WheelCommand};
use serde_json::{Value, json};

use super::{Args, Input, Percentiles, measure, plot};

/// A received command and its receive time (monotonic ns).
type Received = (u64, WheelCommand);

/// Publishes `plan` into the daemon and collects its commands; returns the report.
pub(super) fn measure_live(
    a: &Args,
    plan: &[(u64, Input)],
    goal: Option<PushGoal>,
) -> Result<Value> {
    let ports = Ports::open(a)?;
    let hog = Hog::start(a.load);
    let bar = progress_bar(plan.len());
    let mut replay = Replay {
        a,
        ports,
        poll: Duration::from_micros(a.poll_us.max(1)),
        published: Vec::with_capacity(plan.len()),
        commands: Vec::with_capacity(plan.len()),
    };
    let start = monotonic_ns();
    if let Some(mut g) = goal {
        g.stamp_ns = start;
        g.seq = 1;
        ipc::send(&replay.ports.goal, g)?;
    }
    let interrupted = replay.publish(plan, start, bar.as_ref(), &hog)?;
    // The last cycles' commands.
    replay.drain_until(monotonic_ns() + 300_000_000)?;
    let end = monotonic_ns();
    hog.finish();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    // Commands from before our first sample answer someone else's inputs.
    replay.commands.retain(|(_, c)| c.stamp_ns >= start);
    report(
        a,
        (start, end),
        interrupted,
        &replay.published,
        &replay.commands,
    )
}

/// The daemon's input and command services, as the replay uses them.
struct Ports {
    // Declared in the reverse order of opening, so that they drop as locals would.
    commands: IpcSubscriber<WheelCommand>,
    goal: IpcPublisher<PushGoal>,
    object: IpcPublisher<ObjectState>,
    robot: IpcPublisher<RobotState>,
    _services: (
        IpcPubSub<WheelCommand>,
        IpcPubSub<PushGoal>,
        IpcPubSub<ObjectState>,
        IpcPubSub<RobotState>,
    ),
    /// The command service's name, for the error when no daemon answers.
    cmd_name: String,
    node: IpcNode,
}

impl Ports {
    /// Opens the services of `--prefix`, listening on `--backend`'s command service.
    fn open(a: &Args) -> Result<Self> {
        let names = ServiceNames::new(a.prefix.clone());
        let node = ipc::create_node(&format!("basepush-latency-{}", std::process::id()), true)?;
        let robot_s = ipc::open_service::<RobotState>(&node, &names.robot_state(), Qos::Samples)?;
        let object_s =
            ipc::open_service::<ObjectState>(&node, &names.object_state(), Qos::Samples)?;
        let goal_s = ipc::open_service::<PushGoal>(&node, &names.push_goal(), Qos::Goals)?;
        let cmd_name = match a.backend.as_str() {
            "sim" => names.sim_wheel_command(),
            "tiago" => names.tiago_wheel_command(),
            other => bail!("--backend must be sim or tiago, got {other:?}"),
        };
        let cmd_s = ipc::open_service::<WheelCommand>(&node, &cmd_name, Qos::Commands)?;
        let robot = ipc::publisher(&robot_s, "robot_state")?;
        let object = ipc::publisher(&object_s, "object_state")?;
        let goal = ipc::publisher(&goal_s, "push_goal")?;
        let commands = ipc::subscriber(&cmd_s, &cmd_name)?;
        Ok(Self {
            commands,
            goal,
            object,
            robot,
            _services: (cmd_s, goal_s, object_s, robot_s),
            cmd_name,
            node,
        })
    }
}

/// `--load`'s CPU-bound thread, spinning until stopped.
struct Hog {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Hog {
    /// Starts the thread when `on`.
    fn start(on: bool) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let thread = on.then(|| {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    std::hint::black_box(x);
                }
            })
        });
        Self { stop, thread }
    }

    /// Tells the thread to end, without waiting for it.
    fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Ends the thread and waits for it.
    fn finish(self) {
        self.stop();
        if let Some(h) = self.thread {
            let _ = h.join();
        }
    }
}

/// A progress bar on a terminal, none otherwise.
fn progress_bar(samples: usize) -> Option<indicatif::ProgressBar> {
    std::io::stdout().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(samples as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("latency {bar:40} {pos}/{len} samples")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    })
}

/// The replay in progress: what was published when, and what came back.
struct Replay<'a> {
    a: &'a Args,
    ports: Ports,
    poll: Duration,
    /// Publish time of every sample, in order.
    published: Vec<u64>,
    commands: Vec<Received>,
}

impl Replay<'_> {
    /// Takes in every command waiting, stamped with its receive time.
    fn drain(&mut self) -> Result<()> {
        while let Some(s) = self
            .ports
            .commands
            .receive()
            .context("receiving commands")?
        {
            self.commands.push((monotonic_ns(), *s.payload()));
        }
        Ok(())
    }

    /// Takes commands in until the monotonic time `until`, ns.
    fn drain_until(&mut self, until: u64) -> Result<()> {
        while monotonic_ns() < until {
            self.drain()?;
            std::thread::sleep(self.poll);
        }
        Ok(())
    }

    /// Publishes every sample of `plan` at its time after `start`; returns whether
    /// Ctrl-C cut the replay short.
    fn publish(
        &mut self,
        plan: &[(u64, Input)],
        start: u64,
        bar: Option<&indicatif::ProgressBar>,
        hog: &Hog,
    ) -> Result<bool> {
        let (mut robot_seq, mut object_seq) = (0u64, 0u64);
        for (k, (at, input)) in plan.iter().enumerate() {
            self.drain_until(start + at)?;
            let now = monotonic_ns();
            match *input {
                Input::Robot(mut r) => {
                    robot_seq += 1;
                    r.stamp_ns = now;
                    r.seq = robot_seq;
                    ipc::send(&self.ports.robot, r)?;
                }
                Input::Object(mut o) => {
                    object_seq += 1;
                    o.stamp_ns = now;
                    o.seq = object_seq;
                    ipc::send(&self.ports.object, o)?;
                }
            }
            self.published.push(now);
            if let Some(b) = bar
                && k % 32 == 0
            {
                b.set_position(k as u64);
            }
            if self.ports.node.wait(Duration::ZERO).is_err() {
                return Ok(true);
            }
            if k == 0 {
                self.await_first_command(now, hog)?;
            }
        }
        Ok(false)
    }

    /// Waits up to `--wait` after the first sample for a command: nothing more is
    /// worth sending if no daemon answers.
    fn await_first_command(&mut self, now: u64, hog: &Hog) -> Result<()> {
        let give_up = now + (self.a.wait * 1e9) as u64;
        while self.commands.is_empty() && monotonic_ns() < give_up {
            self.drain()?;
            std::thread::sleep(self.poll);
        }
        if self.commands.is_empty() {
            hog.stop();
            bail!(
                "no WheelCommand on {} within {} s: is basepushd running with --prefix {}?",
                self.ports.cmd_name,
                self.a.wait,
                self.a.prefix
            );
        }
        Ok(())
    }
}

/// The JSON report of a replay from `start` to `end` (monotonic ns), with the plots.
fn report(
    a: &Args,
    (start, end): (u64, u64),
    interrupted: bool,
    published: &[u64],
    commands: &[Received],
) -> Result<Value> {
    let (mut latency, mut jitter) = measure(published, commands);
    let plots = if latency.is_empty() {
        Vec::new()
    } else {
        plot(&latency, &jitter, &a.out, &a.file.display().to_string())?
    };
    let lat = Percentiles::of(&mut latency);
    let jit = Percentiles::of(&mut jitter);
    Ok(json!({
        "file": a.file.display().to_string(),
        "prefix": a.prefix,
        "rate_hz": a.rate,
        "interrupted": interrupted,
        "duration_s": (end - start) as f64 / 1e9,
        "samples_published": published.len(),
        "commands_received": commands.len(),
        "poll_interval_us": a.poll_us,
        "load": a.load,
        "latency_us": lat.map_or(Value::Null, Percentiles::to_json_us),
        "jitter_us": jit.map_or(Value::Null, Percentiles::to_json_us),
        "plots": plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    }))
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use basepush_recording::Recording;

    use super::super::schedule;
    use super::*;

    /// A recording of 150 robot and object samples, 10 ms apart.
    fn write_inputs(file: &Path) {
        let names = ServiceNames::new("rec");
        let mut w = basepush_recording::RecordingWriter::create(file).unwrap();
        for k in 0..150u64 {
            let t = 1_000_000_000 + k * 10_000_000;
            let robot = RobotState {
                stamp_ns: t,
                seq: k,
                pose: basepush_ipc_types::Pose2::new(-0.6, 0.0, 0.0),
                source: 1,
                ..RobotState::default()
            };
            let object = ObjectState {
                stamp_ns: t,
                seq: k,
                valid: 1,
                source: 1,
                ..ObjectState::default()
            };
            w.write_to(&names.robot_state(), t, &robot).unwrap();
            w.write_to(&names.object_state(), t + 1000, &object)
                .unwrap();
        }
        w.finish().unwrap();
    }

    /// `basepushd` of the same build: `target/<profile>/basepushd`, beside `deps/`.
    fn basepushd() -> PathBuf {
        let exe = std::env::current_exe().unwrap();
        let dir = exe.parent().and_then(Path::parent).unwrap();
        let bin = dir.join("basepushd");
        assert!(
            bin.exists(),
            "{} is missing: build it first (cargo build -p basepush-daemon)",
            bin.display()
        );
        bin
    }

    #[test]
    fn a_live_daemon_yields_a_complete_report() {
        let prefix = format!("lattest{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("basepush-latency-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("inputs.mcap");
        write_inputs(&file);

        let mut daemon = std::process::Command::new(basepushd())
            .args([
                "--realtime",
                "--hal",
                "sim",
                "--no-mlockall",
                "--period",
                "0.01",
            ])
            .args(["--prefix", &prefix])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let args = Args {
            file: file.clone(),
            prefix,
            rate: None,
            backend: "sim".into(),
            wait: 20.0,
            poll_us: 50,
            out: dir.join("plots"),
            json: true,
            load: true,
        };
        let rec = Recording::open(&file).unwrap();
        let (plan, goal) = schedule(&rec, None).unwrap();
        assert_eq!(plan.len(), 300);
        assert!(goal.is_none());
        let report = measure_live(&args, &plan, goal);
        // SIGINT, as Ctrl-C would send: the daemon stops the base and exits 0.
        let killed = std::process::Command::new("kill")
            .args(["-INT", &daemon.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = daemon.wait().unwrap();
        let report = report.unwrap();
        assert!(status.success(), "{status:?}");
        assert_eq!(report["samples_published"], 300);
        assert!(
            report["commands_received"].as_u64().unwrap() > 10,
            "{report}"
        );
        for key in ["latency_us", "jitter_us"] {
            for p in ["count", "p50", "p90", "p99", "p99_9", "max"] {
                assert!(report[key][p].is_number(), "{key}.{p} in {report}");
            }
            assert!(report[key]["p50"].as_f64() <= report[key]["max"].as_f64());
        }
        assert_eq!(report["load"], true);
        let plots = report["plots"].as_array().unwrap();
        assert_eq!(plots.len(), 4);
        for p in plots {
            assert!(Path::new(p.as_str().unwrap()).exists());
        }
    }
}
