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
mod drive;
mod progress;
mod summary;
mod truth;

use std::path::{Path, PathBuf};
use std::process::{ExitCode, ExitStatus};
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use basepush_dynamics::scenario::Scenario;
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::IpcSubscriber;
use basepush_ipc_types::{ControllerStatus, Pose2, ServiceNames};
use basepush_recording::plot::{Footprints, Trajectories, write_trajectory_plot};
use children::Child;
use drive::{Outcome, drain, drive};
use summary::Summary;

use super::goal::GoalLink;

/// Grace period between SIGTERM and SIGKILL for a child.
const GRACE: Duration = Duration::from_secs(5);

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
    let (daemon_args, sim_args) = child_args(&a, &plan, &truth_path);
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

    let (outcome, mut last) = drive(&a, &plan, &link, &mut daemon, &mut sim)?;
    stop_children(daemon, sim, &link.status, &mut last)?;
    finish(&a, &plan, outcome, last, &truth_path)
}

/// The command lines of basepushd and basepush-sim for this run.
fn child_args(a: &Args, plan: &Plan, truth_path: &Path) -> (Vec<String>, Vec<String>) {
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
    (daemon_args, sim_args)
}

/// Stops both children, keeps the daemon's final status in `last`, and warns about
/// a child that did not end cleanly.
fn stop_children(
    mut daemon: Child,
    mut sim: Child,
    status_sub: &IpcSubscriber<ControllerStatus>,
    last: &mut Option<ControllerStatus>,
) -> Result<()> {
    // The daemon first: it commands zero velocity and publishes its final status;
    // then the simulator, which closes the truth file.
    let daemon_status = daemon.stop(GRACE);
    let sim_status = sim.stop(GRACE);
    drain(status_sub, |s| *last = Some(s))?;
    warn_unclean("basepushd", daemon_status, &daemon);
    warn_unclean("basepush-sim", sim_status, &sim);
    Ok(())
}

/// Warns, with the tail of its log, when a child did not exit successfully.
fn warn_unclean(name: &str, status: Option<ExitStatus>, child: &Child) {
    if !status.is_some_and(|s| s.success()) {
        eprintln!(
            "basepush demo: warning: {name} ended with {}\n{}",
            status.map_or("no status".to_owned(), |s| s.to_string()),
            child.log_tail(10)
        );
    }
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
    let summary = judge(a, plan, outcome, end, last);
    let [svg, png] = write_plot(a, plan, &rows, summary.success)?;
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

/// The verdict of the run: the controller's word, checked against the simulator's
/// truth at the end (a `done` the truth contradicts is a failure).
fn judge(
    a: &Args,
    plan: &Plan,
    outcome: Outcome,
    end: &truth::TruthRow,
    last: Option<ControllerStatus>,
) -> Summary {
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
    Summary {
        success,
        failure,
        mode: a.mode.as_str(),
        goal: g,
        time_to_goal_s,
        final_pos_err_m: pos_err,
        final_yaw_err_deg: yaw_err,
        sim_time_s: end.t,
        status: last,
    }
}

/// Writes `trajectory.svg` and `trajectory.png` from the truth; returns their paths.
fn write_plot(
    a: &Args,
    plan: &Plan,
    rows: &[truth::TruthRow],
    success: bool,
) -> Result<[PathBuf; 2]> {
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
        goal: Some(plan.goal),
        plans: Vec::new(),
        snapshots: 8,
    };
    write_trajectory_plot(&trajectories, &a.out.join("trajectory"))
        .context("writing the trajectory plot")
}
