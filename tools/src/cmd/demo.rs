//! `basepush demo`: the whole system on one machine — `basepush-sim` and `basepushd`
//! as real processes over iceoryx2, one goal, a live progress line, a summary, and a
//! plot of the run.
//!
//! ```text
//! basepush demo [--out DIR] [--mode realtime|lockstep] [--goal X Y THETA] [--robot-pose X Y THETA]
//!               [--scenario FILE] [--seed N] [--timeout S] [--prefix P]
//! ```
//!
//! Writes into `--out`: `trajectory.svg` / `trajectory.png` (top view: footprints
//! over time, goal, executed paths, from the simulator's truth), `summary.json`,
//! `truth.csv` (the simulator's `--truth-out`) and the two processes' logs.
//!
//! Exit codes: 0 when the goal was reached; 1 when it was not (the reason is
//! printed) or the run failed; 2 for bad arguments.

mod children;
mod summary;
mod truth;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use basepush_dynamics::scenario::Scenario;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcSubscriber};
use basepush_ipc_types::{
    ControllerStatus, Pose2, PushGoal, SafeStopReason, ServiceNames, TaskState,
};
use basepush_recording::plot::{Footprints, Trajectories, write_trajectory_plot};
use children::Child;
use summary::Summary;

use super::goal::GoalLink;

/// Grace period between SIGTERM and SIGKILL for a child.
const GRACE: Duration = Duration::from_secs(5);
/// How long (daemon clock) a safe stop may last before the demo gives up, ns.
const SAFE_STOP_PATIENCE_NS: u64 = 2_000_000_000;

/// How simulated time advances in the demo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The simulator paces itself on the wall clock and the daemon runs its real
    /// periodic loop: what the robot PC does, so the timing figures mean something.
    Realtime,
    /// The simulator waits for each tick's command: deterministic and as fast as the
    /// controller computes, whatever the load (CI, debug builds).
    Lockstep,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }
}

/// Arguments of `basepush demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory (created if missing).
    #[arg(long, default_value = "basepush-demo")]
    pub out: PathBuf,
    /// realtime (default: the daemon's real periodic loop against a wall-clock
    /// simulator, as on the robot, so cycle times and deadline misses are the real
    /// figures) or lockstep (deterministic, tick by tick; for CI and slow builds).
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: Mode,
    /// Goal of the box centroid: x m, y m, θ rad (world frame; the box starts at the origin).
    #[arg(long, num_args = 3, value_names = ["X", "Y", "THETA"], allow_negative_numbers = true,
          default_values_t = [2.0, 0.5, 0.3])]
    pub goal: Vec<f64>,
    /// Start pose of the robot: x m, y m, θ rad (world frame). The default stands in
    /// front of the box and beside its path to the goal, so the task shows all of its
    /// phases: the approach drives around the box to the pre-push pose, engages and
    /// pushes.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "THETA"], allow_negative_numbers = true,
          default_values_t = [1.0, 0.9, 3.0])]
    pub robot_pose: Vec<f64>,
    /// Position tolerance of the goal, m.
    #[arg(long, default_value_t = 0.05)]
    pub pos_tol: f64,
    /// Heading tolerance of the goal, degrees.
    #[arg(long, default_value_t = 5.0)]
    pub yaw_tol_deg: f64,
    /// Scenario of the simulator.
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    pub scenario: PathBuf,
    /// Daemon configuration (default: its built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Control period, s (simulator tick and daemon period).
    #[arg(long, default_value_t = 0.1)]
    pub period: f64,
    /// Seed of the simulator's sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wall-clock seconds to wait for the goal before giving up.
    #[arg(long, default_value_t = 120.0)]
    pub timeout: f64,
    /// Service-name prefix (default: unique per run, so a demo never talks to a
    /// running system).
    #[arg(long)]
    pub prefix: Option<String>,
}

/// The checked arguments.
struct Plan {
    goal: Pose2,
    robot: [f64; 3],
    scenario: Scenario,
    prefix: String,
    timeout: Duration,
}

fn check(a: &Args) -> Result<Plan, String> {
    let [x, y, theta] = a.goal[..] else {
        return Err(format!("--goal takes 3 numbers, got {}", a.goal.len()));
    };
    for (name, v) in [("--goal X", x), ("--goal Y", y), ("--goal THETA", theta)] {
        if !v.is_finite() {
            return Err(format!("{name} = {v} is not a finite number"));
        }
    }
    let [rx, ry, rtheta] = a.robot_pose[..] else {
        return Err(format!(
            "--robot-pose takes 3 numbers, got {}",
            a.robot_pose.len()
        ));
    };
    for (name, v) in [
        ("--robot-pose X", rx),
        ("--robot-pose Y", ry),
        ("--robot-pose THETA", rtheta),
    ] {
        if !v.is_finite() {
            return Err(format!("{name} = {v} is not a finite number"));
        }
    }
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{name} = {v} must be a finite number > 0"))
        }
    };
    positive("--pos-tol", a.pos_tol)?;
    positive("--yaw-tol-deg", a.yaw_tol_deg)?;
    positive("--period", a.period)?;
    let timeout = super::goal::timeout_arg("--timeout", a.timeout)?;
    let prefix = match &a.prefix {
        Some(p) => {
            if p.is_empty()
                || !p
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(format!(
                    "--prefix = {p:?}: must be non-empty ASCII letters, digits, '_' or '-'"
                ));
            }
            p.clone()
        }
        None => format!(
            "demo{}_{}",
            std::process::id(),
            monotonic_ns() % 1_000_000_000
        ),
    };
    let scenario = Scenario::load(&a.scenario).map_err(|e| format!("--scenario: {e}"))?;
    Ok(Plan {
        goal: Pose2::new(x, y, theta),
        robot: [rx, ry, rtheta],
        scenario,
        prefix,
        timeout,
    })
}

/// `name` next to the running executable, or an error saying how to build it.
fn sibling(name: &str, package: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the basepush executable")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("{} has no parent directory", exe.display()))?;
    let path = dir.join(name);
    if path.is_file() {
        return Ok(path);
    }
    let release = if dir.ends_with("release") {
        " --release"
    } else {
        ""
    };
    Err(anyhow!(
        "{} not found (basepush demo runs the binaries next to itself); build it with \
         `cargo build{release} -p {package} --bin {name}`",
        path.display()
    ))
}

fn task(s: &ControllerStatus) -> &'static str {
    TaskState::from_code(s.task_state).map_or("unknown", TaskState::as_str)
}

/// One progress line: task state, distance and yaw error to the goal, cycle.
fn line(s: &ControllerStatus) -> String {
    format!(
        "{:<8} dist {:>6.3} m  yaw {:>6.1}°  cycle {}",
        task(s),
        s.distance_to_goal,
        s.yaw_error.to_degrees(),
        s.cycle
    )
}

/// Progress on the terminal: an indicatif bar on a TTY, a plain line a second otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    start_dist: Option<f64>,
    last_line: Option<Instant>,
}

impl Progress {
    fn new() -> Self {
        let bar = std::io::stdout().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(1000);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:20}] {msg}")
            {
                b.set_style(style.progress_chars("=> "));
            }
            b
        });
        Self {
            bar,
            start_dist: None,
            last_line: None,
        }
    }

    fn show(&mut self, s: &ControllerStatus) {
        let msg = line(s);
        match &self.bar {
            Some(b) => {
                if s.distance_to_goal.is_finite() {
                    let d0 = *self.start_dist.get_or_insert(s.distance_to_goal.max(1e-6));
                    b.set_position(
                        (1000.0 * (1.0 - s.distance_to_goal / d0)).clamp(0.0, 1000.0) as u64,
                    );
                }
                b.set_message(msg);
            }
            None => {
                if self
                    .last_line
                    .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
                {
                    println!("{msg}");
                    self.last_line = Some(Instant::now());
                }
            }
        }
    }

    /// Clears the bar and leaves the last status as a plain line.
    fn finish(&self, last: Option<&ControllerStatus>) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
            if let Some(s) = last {
                println!("{}", line(s));
            }
        }
    }
}

/// How the wait for the goal ended.
enum Outcome {
    Done {
        stamp_ns: u64,
        taken_ns: u64,
    },
    /// Why, in one line, and a longer detail (log tails) for the terminal only.
    Failed(String, String),
}

fn drain(sub: &IpcSubscriber<ControllerStatus>, mut f: impl FnMut(ControllerStatus)) -> Result<()> {
    while let Some(s) = sub
        .receive()
        .map_err(|e| anyhow!("reading the controller status: {e:?}"))?
    {
        f(*s.payload());
    }
    Ok(())
}

/// Runs `basepush demo`.
pub fn run(a: Args) -> Result<ExitCode> {
    let plan = match check(&a) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("basepush demo: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let sim_bin = sibling("basepush-sim", "basepush-hal")?;
    let daemon_bin = sibling("basepushd", "basepush-daemon")?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let truth_path = a.out.join("truth.csv");
    let _ = std::fs::remove_file(&truth_path);

    let names = ServiceNames::new(plan.prefix.clone());
    // Signal handling on: Ctrl-C makes `node.wait` fail, and the children are stopped.
    let link = GoalLink::open(&format!("basepush-demo-{}", std::process::id()), &names)?;
    let (node, goal_pub, status_sub) = (&link.node, &link.goal, &link.status);

    let period = format!("{}", a.period);
    let mut daemon_args = vec![
        "--prefix".to_owned(),
        plan.prefix.clone(),
        "--period".to_owned(),
        period.clone(),
        match a.mode {
            Mode::Lockstep => "--lockstep".to_owned(),
            Mode::Realtime => "--realtime".to_owned(),
        },
    ];
    if let Some(c) = &a.config {
        daemon_args.extend(["--config".to_owned(), c.display().to_string()]);
    }
    let sim_args = vec![
        "--mode".to_owned(),
        a.mode.as_str().to_owned(),
        "--scenario".to_owned(),
        a.scenario.display().to_string(),
        "--seed".to_owned(),
        a.seed.to_string(),
        "--period".to_owned(),
        period,
        "--robot-pose".to_owned(),
        format!("{}", plan.robot[0]),
        format!("{}", plan.robot[1]),
        format!("{}", plan.robot[2]),
        "--prefix".to_owned(),
        plan.prefix.clone(),
        "--truth-out".to_owned(),
        truth_path.display().to_string(),
        "--report-every".to_owned(),
        "0".to_owned(),
    ];
    println!(
        "basepush demo: {} mode, prefix {}, goal ({}, {}, {}); logs in {}",
        a.mode.as_str(),
        plan.prefix,
        plan.goal.x,
        plan.goal.y,
        plan.goal.theta,
        a.out.display()
    );
    // The daemon first: in lockstep the simulator's first tick must find it listening.
    let mut daemon = Child::spawn(
        "basepushd",
        &daemon_bin,
        &daemon_args,
        &a.out.join("basepushd.log"),
    )?;
    std::thread::sleep(Duration::from_millis(500));
    let mut sim = Child::spawn(
        "basepush-sim",
        &sim_bin,
        &sim_args,
        &a.out.join("basepush-sim.log"),
    )?;

    let goal_id = monotonic_ns();
    let mut last: Option<ControllerStatus> = None;
    let mut progress = Progress::new();
    let start = Instant::now();
    let mut last_sent: Option<Instant> = None;
    let mut taken_ns: Option<u64> = None;
    let mut safe_since: Option<u64> = None;
    let outcome = loop {
        // The goal is stamped on the daemon's clock (the simulator's tick in lockstep),
        // read from its newest status: a stamp from our clock would be rejected as in
        // the future in lockstep.
        let daemon_now = last.map(|s| s.stamp_ns);
        if let Some(stamp_ns) = daemon_now.filter(|_| {
            taken_ns.is_none()
                && last_sent.is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        }) {
            let goal = PushGoal {
                stamp_ns,
                seq: monotonic_ns(),
                id: goal_id,
                pose: plan.goal,
                pos_tolerance: a.pos_tol,
                yaw_tolerance: a.yaw_tol_deg.to_radians(),
            };
            ipc::send(goal_pub, goal).map_err(|e| anyhow!("sending the goal: {e:?}"))?;
            last_sent = Some(Instant::now());
        }
        let mut verdict = None;
        drain(status_sub, |s| {
            last = Some(s);
            if s.goal_id != goal_id {
                return;
            }
            taken_ns.get_or_insert(s.stamp_ns);
            progress.show(&s);
            match TaskState::from_code(s.task_state) {
                Some(TaskState::Done) if verdict.is_none() => {
                    verdict = Some(Outcome::Done {
                        stamp_ns: s.stamp_ns,
                        taken_ns: taken_ns.unwrap_or(s.stamp_ns),
                    });
                }
                Some(TaskState::Failed) if verdict.is_none() => {
                    let why = SafeStopReason::from_code(s.safe_stop_reason)
                        .map_or("unknown", SafeStopReason::as_str);
                    verdict = Some(Outcome::Failed(
                        format!("the controller gave the goal up ({why})"),
                        String::new(),
                    ));
                }
                // The daemon leaves a safe stop by itself once its inputs are healthy
                // again (a dropout, a late sample): only a lasting one ends the demo.
                Some(TaskState::SafeStop) if verdict.is_none() => {
                    let since = *safe_since.get_or_insert(s.stamp_ns);
                    if s.stamp_ns.saturating_sub(since) < SAFE_STOP_PATIENCE_NS {
                        return;
                    }
                    let why = SafeStopReason::from_code(s.safe_stop_reason)
                        .map_or("unknown", SafeStopReason::as_str);
                    verdict = Some(Outcome::Failed(
                        format!("the controller stayed in a safe stop ({why}) for 2 s"),
                        String::new(),
                    ));
                }
                _ => safe_since = None,
            }
        })?;
        if let Some(v) = verdict {
            break v;
        }
        if let Some(s) = daemon.exited() {
            break Outcome::Failed(format!("basepushd exited early ({s})"), daemon.log_tail(15));
        }
        if let Some(s) = sim.exited() {
            break Outcome::Failed(format!("basepush-sim exited early ({s})"), sim.log_tail(15));
        }
        if start.elapsed() > plan.timeout {
            let why = match (taken_ns, &last) {
                (None, None) => format!(
                    "no ControllerStatus from basepushd within {:.0} s",
                    plan.timeout.as_secs_f64()
                ),
                (None, Some(_)) => format!(
                    "basepushd did not take the goal within {:.0} s",
                    plan.timeout.as_secs_f64()
                ),
                (Some(_), Some(s)) => format!(
                    "timeout after {:.0} s in task state {} at {:.3} m from the goal",
                    plan.timeout.as_secs_f64(),
                    task(s),
                    s.distance_to_goal
                ),
                (Some(_), None) => "timeout".to_owned(),
            };
            break Outcome::Failed(why, daemon.log_tail(15));
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            break Outcome::Failed("interrupted (Ctrl-C)".to_owned(), String::new());
        }
    };
    progress.finish(last.as_ref().filter(|s| s.goal_id == goal_id));

    // The daemon first: it commands zero velocity and publishes its final status;
    // then the simulator, which closes the truth file.
    let daemon_status = daemon.stop(GRACE);
    let sim_status = sim.stop(GRACE);
    drain(status_sub, |s| last = Some(s))?;
    for (name, st, child) in [
        ("basepushd", daemon_status, &daemon),
        ("basepush-sim", sim_status, &sim),
    ] {
        if !st.is_some_and(|s| s.success()) {
            eprintln!(
                "basepush demo: warning: {name} ended with {}\n{}",
                st.map_or("no status".to_owned(), |s| s.to_string()),
                child.log_tail(10)
            );
        }
    }
    drop((daemon, sim));

    finish(&a, &plan, outcome, last, &truth_path)
}

/// Reads the truth, writes the plot and `summary.json`, prints the summary.
fn finish(
    a: &Args,
    plan: &Plan,
    outcome: Outcome,
    last: Option<ControllerStatus>,
    truth_path: &Path,
) -> Result<ExitCode> {
    let rows = truth::read(truth_path)?;
    let end = rows
        .last()
        .ok_or_else(|| anyhow!("{}: no truth rows", truth_path.display()))?;
    let g = plan.goal;
    let pos_err = (end.object.x - g.x).hypot(end.object.y - g.y);
    let yaw_err = basepush_dynamics::wrap_angle(end.object.theta - g.theta)
        .abs()
        .to_degrees();
    let (mut success, mut failure, time_to_goal_s) = match outcome {
        Outcome::Done { stamp_ns, taken_ns } => (
            true,
            None,
            Some(stamp_ns.saturating_sub(taken_ns) as f64 * 1e-9),
        ),
        Outcome::Failed(why, detail) => {
            if !detail.is_empty() {
                eprintln!("{detail}");
            }
            (false, Some(why), None)
        }
    };
    if success && (pos_err > a.pos_tol || yaw_err > a.yaw_tol_deg) {
        success = false;
        failure = Some(format!(
            "the controller reported done, but the simulator's truth puts the box \
             {:.1} mm / {yaw_err:.2}° from the goal (tolerances {:.1} mm / {}°)",
            pos_err * 1e3,
            a.pos_tol * 1e3,
            a.yaw_tol_deg
        ));
    }
    let summary = Summary {
        success,
        failure,
        mode: a.mode.as_str(),
        goal: g,
        time_to_goal_s,
        final_pos_err_m: pos_err,
        final_yaw_err_deg: yaw_err,
        sim_time_s: end.t,
        status: last,
    };

    // Every 20th world step is plenty for the paths (and keeps the SVG small).
    let thin = |f: fn(&truth::TruthRow) -> Pose2| {
        rows.iter()
            .step_by(20)
            .chain(rows.last())
            .map(f)
            .collect::<Vec<_>>()
    };
    let trajectories = Trajectories {
        title: format!(
            "basepush demo ({}): {}",
            a.mode.as_str(),
            if success {
                "goal reached"
            } else {
                "goal not reached"
            }
        ),
        robot: thin(|r| r.robot),
        object: thin(|r| r.object),
        footprints: Footprints {
            robot_radius: plan.scenario.robot.radius,
            box_depth: plan.scenario.body.depth,
            box_width: plan.scenario.body.width,
        },
        goal: Some(g),
        plans: Vec::new(),
        snapshots: 8,
    };
    let [svg, png] = write_trajectory_plot(&trajectories, &a.out.join("trajectory"))
        .context("writing the trajectory plot")?;
    let json_path = a.out.join("summary.json");
    let json = serde_json::to_string_pretty(&summary.to_json())?;
    std::fs::write(&json_path, json + "\n")
        .with_context(|| format!("writing {}", json_path.display()))?;

    print!("{}", summary.to_text());
    println!(
        "wrote {}, {}, {}",
        svg.display(),
        png.display(),
        json_path.display()
    );
    Ok(if summary.success {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
