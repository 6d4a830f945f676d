//! `basepush-sim`: the simulated robot and motion capture, over iceoryx2.
//!
//! It owns a [`SimCore`] (world, sensor model, the base's command rules) and moves its
//! values over shared memory: RobotState from motion capture and odometry, ObjectState,
//! SimTruth and, in lockstep, LockstepTick out; WheelCommand in; with `--goal` also
//! the PushGoal, issued at the run's start on the simulated clock. See `--help`.
//!
//! `--robot-pose`, `--box`, `--goal` and `--seed` make it run one task of
//! `basepush eval` (`basepush eval --task I --print-task` prints the flags); with
//! `basepushd --lockstep` the command stream is then bit-identical to the in-process
//! episode's (`--commands-out` writes it in the format eval writes).
//!
//! `--no-object-state` / `--no-robot-state` leave the box's (robot's) state to an
//! external perception process, which reads the truth on `sim/truth` (docs/perception.md).
//!
//! Exit codes: 0 after the run's duration or SIGINT/SIGTERM; 1 on a run-time failure
//! (for instance a lockstep timeout); 2 on a configuration error, before anything
//! moves.

mod lockstep;
mod ports;
mod realtime;
mod report;
mod signals;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use basepush_dynamics::BoxParams;
use basepush_dynamics::geometry::Footprint;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{CommandRules, SimCore, SimOptions};
use basepush_ipc_types::{DEFAULT_PREFIX, InputBounds, Pose2, PushGoal};
use clap::{Parser, ValueEnum};

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// By ticks of the control period, each answered by the controller's command.
    Lockstep,
    /// Paced on the monotonic clock (times `--speed`).
    Realtime,
}

/// basepush-sim: a deterministic simulator of the Tiago base pushing a box, speaking
/// iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "basepush-sim", version, about, long_about = None)]
struct Args {
    /// The scenario file (the rollout's format, plus an optional `[sensors]` table).
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    scenario: PathBuf,
    /// lockstep: tick by tick with the controller; realtime: paced on the clock.
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// Realtime pace as a multiple of real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Control period, s: the lockstep tick, and the command interval expected in realtime.
    #[arg(long, default_value_t = 0.1)]
    period: f64,
    /// Seed of the sensor noise and dropout.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Simulated seconds to run (a whole number of periods); default: until SIGINT/SIGTERM.
    #[arg(long)]
    duration: Option<f64>,
    /// Writes the truth, one row per world step, in the columns of `basepush rollout`.
    #[arg(long)]
    truth_out: Option<PathBuf>,
    /// Service-name prefix.
    #[arg(long, default_value = DEFAULT_PREFIX)]
    prefix: String,
    /// Sensors deliver the truth: no noise, no dropout (latency stays).
    #[arg(long)]
    no_noise: bool,
    /// Lockstep: wall-clock seconds to wait for a tick's command before giving up.
    #[arg(long, default_value_t = 10.0)]
    lockstep_timeout: f64,
    /// Seconds the base holds its last good command when no good one follows, before
    /// it brakes to rest.
    #[arg(long, default_value_t = 0.25)]
    hold: f64,
    /// Realtime: seconds between progress lines on stderr (0: none).
    #[arg(long, default_value_t = 5.0)]
    report_every: f64,
    /// The robot's start pose x y θ (m, m, rad) instead of the scenario's.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "THETA"], allow_negative_numbers = true)]
    robot_pose: Option<Vec<f64>>,
    /// A uniform box instead of the scenario's: mass (kg), depth and width (m), μ.
    #[arg(
        long = "box",
        num_args = 4,
        value_names = ["MASS", "DEPTH", "WIDTH", "MU"],
        allow_negative_numbers = true
    )]
    box_params: Option<Vec<f64>>,
    /// Issues a goal for the box, x y θ (m, m, rad), as `basepush goal` would, but at
    /// the run's start on the simulated clock: in lockstep it is published (stamp 0,
    /// id 1) with tick 0's samples, so the controller starts on it at tick 0 whenever
    /// it was started; the service keeps it for a controller that connects later.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "THETA"], allow_negative_numbers = true)]
    goal: Option<Vec<f64>>,
    /// Tolerances of --goal: position (m) and heading (degrees).
    #[arg(long, num_args = 2, value_names = ["M", "DEG"], default_values_t = [0.03, 3.0])]
    goal_tolerance: Vec<f64>,
    /// Writes every wheel command received, one line each: `seq stamp_ns mode
    /// left_bits right_bits left right` (bits: the doubles' 16 hex digits).
    #[arg(long, value_name = "FILE")]
    commands_out: Option<PathBuf>,
    /// Leaves the box's ObjectState unpublished: an external perception process
    /// publishes it on `<prefix>/object_state`, from the truth on `<prefix>/sim/truth`
    /// (published as always) or from its own sensors.
    #[arg(long)]
    no_object_state: bool,
    /// Leaves the robot's motion-capture RobotState (`<prefix>/robot_state`)
    /// unpublished, likewise; wheel odometry is still published.
    #[arg(long)]
    no_robot_state: bool,
    /// Lockstep with --no-object-state / --no-robot-state: wall-clock seconds each
    /// tick waits for the external process to publish after the tick's truth before
    /// the tick goes out without it (0: no waiting).
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    perception_wait: f64,
}

/// A checked configuration: everything `run` needs, nothing left to fail on input.
#[derive(Debug)]
pub(crate) struct Config {
    pub scenario: Scenario,
    pub realtime: bool,
    pub speed: f64,
    pub period_ns: u64,
    pub seed: u64,
    pub noise: bool,
    pub ticks: Option<u64>,
    pub truth_out: Option<PathBuf>,
    pub prefix: String,
    pub lockstep_timeout: std::time::Duration,
    pub hold_ns: u64,
    pub report_every: f64,
    pub goal: Option<PushGoal>,
    pub commands_out: Option<PathBuf>,
    pub external: ports::External,
    pub perception_wait: std::time::Duration,
}

impl Config {
    /// Options of a [`basepush_hal::sim::SimCore`] ticking every `tick_ns`.
    pub(crate) fn sim_options(&self, tick_ns: u64) -> SimOptions {
        SimOptions {
            seed: self.seed,
            period_ns: tick_ns,
            noise: self.noise,
            rules: CommandRules {
                hold_ns: self.hold_ns,
                late_ns: self.period_ns + self.period_ns / 2,
                limits: InputBounds::default(),
            },
        }
    }
}

/// A configuration error: names the key, the value and what is allowed.
struct ConfigError(String);

/// The longest `--lockstep-timeout`, s (a day): a larger value is refused rather
/// than overflowing a `Duration`.
const MAX_LOCKSTEP_TIMEOUT_S: u64 = 86_400;

fn positive(key: &str, value: f64, unit: &str) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError(format!(
            "{key} = {value}: must be a finite number > 0{unit}"
        )))
    }
}

/// The simulator's tick in realtime mode: about 1 ms, a whole number of world steps,
/// so samples leave within a millisecond of becoming available.
pub(crate) fn realtime_tick_ns(dt_ns: u64) -> u64 {
    dt_ns * (1_000_000 / dt_ns).max(1)
}

fn finite(key: &str, values: &[f64]) -> Result<(), ConfigError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(ConfigError(format!("{key}: {v} is not a finite number"))),
        None => Ok(()),
    }
}

/// The goal of `--goal` / `--goal-tolerance`.
fn goal(args: &Args) -> Result<Option<PushGoal>, ConfigError> {
    let Some(g) = &args.goal else {
        return Ok(None);
    };
    finite("--goal", g)?;
    let (pos, deg) = match args.goal_tolerance[..] {
        [p, d] => (
            positive("--goal-tolerance (position)", p, " m")?,
            positive("--goal-tolerance (heading)", d, " degrees")?,
        ),
        _ => {
            return Err(ConfigError(
                "--goal-tolerance takes two values: M DEG".into(),
            ));
        }
    };
    Ok(Some(PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(g[0], g[1], g[2]),
        pos_tolerance: pos,
        yaw_tolerance: deg.to_radians(),
    }))
}

/// Applies `--robot-pose` and `--box` to the scenario.
fn adjust(scenario: &mut Scenario, args: &Args) -> Result<(), ConfigError> {
    if let Some(p) = &args.robot_pose {
        finite("--robot-pose", p)?;
        scenario.robot_pose = [p[0], p[1], p[2]];
    }
    if let Some(b) = &args.box_params {
        let mass = positive("--box MASS", b[0], " kg")?;
        let depth = positive("--box DEPTH", b[1], " m")?;
        let width = positive("--box WIDTH", b[2], " m")?;
        let mu = positive("--box MU", b[3], "")?;
        scenario.body = BoxParams::uniform(mass, depth, width, mu);
        scenario.footprint =
            Footprint::rectangle(depth, width).map_err(|e| ConfigError(format!("--box: {e}")))?;
    }
    Ok(())
}

fn check(args: Args) -> Result<(Config, SimCore), ConfigError> {
    let mut scenario = Scenario::load(&args.scenario).map_err(|e| ConfigError(e.to_string()))?;
    adjust(&mut scenario, &args)?;
    let goal = goal(&args)?;
    let speed = positive("--speed", args.speed, "")?;
    let period = positive("--period", args.period, " s")?;
    let period_ns = (period * 1e9).round() as u64;
    let dt_ns = (scenario.dt * 1e9).round() as u64;
    if dt_ns == 0 || !period_ns.is_multiple_of(dt_ns) {
        return Err(ConfigError(format!(
            "--period = {period}: must be a whole multiple of sim.dt = {} s of {}",
            scenario.dt, scenario.origin
        )));
    }
    let ticks = match args.duration {
        None => None,
        Some(d) => {
            let d = positive("--duration", d, " s")?;
            let n = (d / period).round();
            if ((n * period) - d).abs() > 1e-9 * d.max(1.0) || n < 1.0 {
                return Err(ConfigError(format!(
                    "--duration = {d}: must be a whole number (≥ 1) of periods of {period} s"
                )));
            }
            Some(n as u64)
        }
    };
    let timeout = positive("--lockstep-timeout", args.lockstep_timeout, " s")?;
    let timeout = std::time::Duration::try_from_secs_f64(timeout)
        .ok()
        .filter(|t| t.as_secs() <= MAX_LOCKSTEP_TIMEOUT_S)
        .ok_or_else(|| {
            ConfigError(format!(
                "--lockstep-timeout = {timeout}: must be at most {MAX_LOCKSTEP_TIMEOUT_S} s"
            ))
        })?;
    let hold = args.hold;
    if !(hold.is_finite() && hold >= 0.0) {
        return Err(ConfigError(format!(
            "--hold = {hold}: must be a finite number ≥ 0 s"
        )));
    }
    if !(args.report_every.is_finite() && args.report_every >= 0.0) {
        return Err(ConfigError(format!(
            "--report-every = {}: must be a finite number ≥ 0 s",
            args.report_every
        )));
    }
    let wait = args.perception_wait;
    if !(wait.is_finite() && (0.0..=3600.0).contains(&wait)) {
        return Err(ConfigError(format!(
            "--perception-wait = {wait}: must be a finite number in [0, 3600] s"
        )));
    }
    if args.prefix.is_empty() || args.prefix.contains(char::is_whitespace) {
        return Err(ConfigError(format!(
            "--prefix = {:?}: must be a non-empty name without white space",
            args.prefix
        )));
    }
    let config = Config {
        scenario,
        realtime: args.mode == Mode::Realtime,
        speed,
        period_ns,
        seed: args.seed,
        noise: !args.no_noise,
        ticks,
        truth_out: args.truth_out,
        prefix: args.prefix,
        lockstep_timeout: timeout,
        hold_ns: (hold * 1e9).round() as u64,
        report_every: args.report_every,
        goal,
        commands_out: args.commands_out,
        external: ports::External {
            object: args.no_object_state,
            robot: args.no_robot_state,
        },
        perception_wait: std::time::Duration::from_secs_f64(wait),
    };
    let tick_ns = if config.realtime {
        realtime_tick_ns(dt_ns)
    } else {
        period_ns
    };
    let core = SimCore::new(&config.scenario, config.sim_options(tick_ns))
        .map_err(|e| ConfigError(format!("{}: {e}", config.scenario.origin)))?;
    Ok((config, core))
}

fn run(config: &Config, core: SimCore) -> anyhow::Result<()> {
    signals::install().context("installing the SIGINT/SIGTERM handlers")?;
    let cleaned = basepush_ipc_types::ipc::cleanup_dead_nodes();
    if cleaned.removed > 0 || cleaned.failed > 0 {
        eprintln!(
            "basepush-sim: removed the resources of {} dead iceoryx2 node(s) ({} could not be removed)",
            cleaned.removed, cleaned.failed
        );
    }
    let ports = ports::Ports::open(&config.prefix, config.goal.is_some(), config.external)
        .context("setting up iceoryx2")?;
    let truth = match &config.truth_out {
        Some(p) => Some(report::TruthFile::create(p)?),
        None => None,
    };
    let commands = match &config.commands_out {
        Some(p) => Some(report::CommandLog::create(p)?),
        None => None,
    };
    if config.realtime {
        realtime::run(config, core, &ports, truth, commands)
    } else {
        lockstep::run(config, core, &ports, truth, commands)
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (config, core) = match check(args) {
        Ok(c) => c,
        Err(ConfigError(msg)) => {
            eprintln!("basepush-sim: configuration error: {msg}");
            return ExitCode::from(2);
        }
    };
    match run(&config, core) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("basepush-sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
