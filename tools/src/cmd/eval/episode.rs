//! One closed-loop episode: the simulator's truth (patch friction, isotropic law,
//! sensor noise on) against the controller, both in-process, in lockstep.
//!
//! The controller side is the daemon's own loop body,
//! [`SimHarness`](basepush_daemon::runtime::harness::SimHarness): `basepushd`'s
//! configuration (the defaults, with the task's box and the scenario's base) gives the
//! loop settings and the control law, each cycle validates the samples, checks their
//! age, runs the task machine and the MPC, applies the runtime's own stop ramps, and
//! writes the command through the `sim` HAL's limiter. The goal arrives before tick 0.
//! So the episode's command stream is, bit for bit, that of `basepush-sim --mode
//! lockstep` + `basepushd --lockstep` started with [`process_args`]'s flags
//! (`basepush eval --print-task`; checked by `tests/tests/lockstep_equals_eval.rs`).
//!
//! # Task distribution
//!
//! From the scenario's box pose: the robot starts 1–2 m from the box centre at a
//! uniform bearing with a uniform heading; the goal lies 1–4 m from the box's start at
//! a uniform bearing, its heading the box's ± up to 90°. `randomize` also draws the box
//! mass 1–10 kg, μ 0.2–0.6 and both sides 0.3–0.9 m. The controller is configured with
//! the box's parameters (a known object).
//!
//! # Success and violations
//!
//! Success: at the end of the episode (the controller reports done, or failed, and
//! the box has come to rest, or the time limit) the true box lies within 5 cm and 5° of the goal, and the
//! executed trajectory violated no Eq. 1 constraint while in contact and never touched
//! the box during the approach. The checks run on every simulator step (1 ms) while the
//! truth reports contact:
//!
//! * `v < −1 mm/s`: the robot moves backwards in contact;
//! * `|φ| ≥ 90°`, φ the angle between the robot's heading and the push direction
//!   (−normal of the touched face or corner, from the box's closest point to the robot);
//! * `|a| > a_max + 1e-6`, a the robot's forward acceleration between steps and a_max
//!   the controller's Eq. 1 bound (min(base limit, 0.5 μ g));
//!
//! counted while the controller engages, pushes or is done (the same checks while it
//! is in approach with the robot still touching, i.e. leaving a contact after a
//! re-approach, are reported apart as `release_violations`); a touch (truth contact
//! rising edge) while the controller is in approach or idle counts as an
//! `approach_touch`.

mod checks;

use anyhow::{Context, Result, bail};
use basepush_daemon::config::{BaseConfig, BoxConfig, Config};
use basepush_daemon::controller::{Controller, ControllerConfig};
use basepush_daemon::mpc::MpcRequest;
use basepush_daemon::mpc::push_solver::PushSolver;
use basepush_daemon::runtime::harness::SimHarness;
use basepush_daemon::runtime::law;
use basepush_dynamics::BoxParams;
use basepush_dynamics::geometry::Footprint;
use basepush_dynamics::scenario::Scenario;
use basepush_dynamics::wrap_angle;
use basepush_dynamics::{FrictionLaw, FrictionModel};
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::{Pose2, PushGoal, SimTruth, TaskState, WheelCommand};
use rand::{Rng, SeedableRng};

use super::phases::PhaseLog;
use checks::ContactChecks;
use rand_chacha::ChaCha8Rng;

/// Success tolerances.
pub const POS_TOL: f64 = 0.05;
/// Success heading tolerance, rad.
pub const YAW_TOL: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// The goal's own position tolerance (when the controller reports done), m.
pub const GOAL_POS_TOL: f64 = 0.03;
/// The goal's own heading tolerance, degrees.
pub const GOAL_YAW_TOL_DEG: f64 = 3.0;

/// How episodes are drawn and run.
#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    /// The base scenario (box, robot, sensors, sim step).
    pub scenario: Scenario,
    /// Draw the box parameters too.
    pub randomize: bool,
    /// Simulated time limit, s.
    pub time_limit_s: f64,
    /// The controller's configuration: its `dt` becomes the daemon's period, its MPC
    /// and task tables the daemon's `[mpc]` and `[controller]`; the box comes from the
    /// task and the base (wheels, accelerations) from the scenario, all through the
    /// daemon's configuration ([`daemon_config`]).
    pub controller: ControllerConfig,
}

/// One drawn task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// The task's seed (also the sensor-noise seed).
    pub seed: u64,
    /// The box.
    pub body: BoxParams,
    /// Robot start.
    pub robot: [f64; 3],
    /// Box start.
    pub box_pose: [f64; 3],
    /// Goal of the box.
    pub goal: [f64; 3],
}

/// What one episode gave.
#[derive(Debug, Clone, Default)]
pub struct EpisodeResult {
    /// The task's seed.
    pub seed: u64,
    /// Success as defined in the module docs.
    pub success: bool,
    /// Time the controller first reported done, s.
    pub time_to_goal_s: Option<f64>,
    /// Final position error of the true box, m.
    pub final_pos_err: f64,
    /// Final heading error, deg.
    pub final_yaw_err_deg: f64,
    /// Contact losses the controller counted.
    pub contact_losses: u64,
    /// Eq. 1 violations in contact while the controller engages, pushes or is done.
    pub violations: u64,
    /// The same checks failing while the controller is in approach/idle/safe-stop with
    /// the robot still touching the box (leaving a contact after a re-approach): reported
    /// apart, not counted as Eq. 1 violations of a push.
    pub release_violations: u64,
    /// Touches during approach/idle (from the truth).
    pub approach_touches: u64,
    /// MPC solve times, ns.
    pub solve_ns: Vec<u64>,
    /// MPC cycles that fell back (shifted plan or braking).
    pub fallbacks: u64,
    /// Cycles whose compute exceeded the period.
    pub deadline_misses: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Final task state.
    pub final_state: Option<TaskState>,
    /// Where the time went: per phase, pushes, push speeds, the lower bound.
    pub phases: PhaseLog,
}

/// splitmix64: the per-task seed from the run's seed and the task index.
pub fn task_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed
        .wrapping_add(index.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Draws the task with `seed`.
pub fn draw_task(spec: &EpisodeSpec, seed: u64) -> Task {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b0 = spec.scenario.box_pose;
    let pi = std::f64::consts::PI;
    let d = rng.random_range(1.0..2.0);
    let bearing = rng.random_range(-pi..pi);
    let heading = rng.random_range(-pi..pi);
    let robot = [
        b0[0] + d * bearing.cos(),
        b0[1] + d * bearing.sin(),
        heading,
    ];
    let gd = rng.random_range(1.0..4.0);
    let gb = rng.random_range(-pi..pi);
    let dyaw = rng.random_range(-pi / 2.0..pi / 2.0);
    let goal = [
        b0[0] + gd * gb.cos(),
        b0[1] + gd * gb.sin(),
        wrap_angle(b0[2] + dyaw),
    ];
    let body = if spec.randomize {
        let mass = rng.random_range(1.0..10.0);
        let mu = rng.random_range(0.2..0.6);
        let depth = rng.random_range(0.3..0.9);
        let width = rng.random_range(0.3..0.9);
        BoxParams::uniform(mass, depth, width, mu)
    } else {
        spec.scenario.body
    };
    Task {
        seed,
        body,
        robot,
        box_pose: b0,
        goal,
    }
}

/// The scenario of a task: the simulator truth is the patch model with the isotropic law.
fn task_scenario(spec: &EpisodeSpec, task: &Task) -> Result<Scenario> {
    let mut s = spec.scenario.clone();
    s.body = task.body;
    s.footprint = Footprint::rectangle(task.body.depth, task.body.width)
        .context("box footprint of the drawn task")?;
    s.friction.law = FrictionLaw::Isotropic;
    if !matches!(s.friction.model, FrictionModel::Patch { .. }) {
        s.friction.model = FrictionModel::Patch { resolution: 16 };
    }
    s.robot_pose = task.robot;
    s.box_pose = task.box_pose;
    Ok(s)
}

/// The configuration `basepushd` runs an episode with: the defaults, in lockstep,
/// with the spec's period and controller tables, the task's box and the scenario's
/// base (kinematics and limits).
pub fn daemon_config(spec: &EpisodeSpec, task: &Task) -> Result<Config> {
    let mut c = Config::default();
    c.runtime.lockstep = true;
    c.runtime.period_s = spec.controller.dt;
    c.mpc = spec.controller.mpc.clone();
    c.controller = spec.controller.task;
    let b: &mut BoxConfig = &mut c.body;
    b.mass_kg = task.body.mass;
    b.depth_m = task.body.depth;
    b.width_m = task.body.width;
    b.mu = task.body.mu;
    c.base = BaseConfig::of(&spec.scenario.robot);
    c.validate()
        .context("the daemon configuration of the drawn task")?;
    Ok(c)
}

/// The goal of a task, as the episode (and `basepush-sim --goal`) publishes it
/// before tick 0.
pub fn task_goal(task: &Task) -> PushGoal {
    PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(task.goal[0], task.goal[1], task.goal[2]),
        pos_tolerance: GOAL_POS_TOL,
        yaw_tolerance: GOAL_YAW_TOL_DEG.to_radians(),
    }
}

/// How to run a task through the real processes.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessArgs {
    /// `basepush-sim` flags (add `--prefix`, `--duration`, outputs).
    pub sim: Vec<String>,
    /// `basepushd` flags (add `--prefix` and `--config FILE` with [`Self::config_toml`]).
    pub daemon: Vec<String>,
    /// The `basepushd` configuration file of the task.
    pub config_toml: String,
}

/// The flags that make `basepush-sim --mode lockstep` + `basepushd --lockstep` run
/// the episode of `task` from `scenario_path` (the spec's scenario file). Every
/// number is printed so that it parses back to the same bits.
pub fn process_args(
    spec: &EpisodeSpec,
    task: &Task,
    scenario_path: &std::path::Path,
) -> Result<ProcessArgs> {
    let f = &spec.scenario.friction;
    if f.law != FrictionLaw::Isotropic || !matches!(f.model, FrictionModel::Patch { .. }) {
        bail!(
            "the scenario {} does not use the episode's truth model (isotropic law, patch              friction): basepush-sim would simulate another world",
            spec.scenario.origin
        );
    }
    let config = daemon_config(spec, task)?;
    let n = |x: f64| format!("{x}");
    let [rx, ry, rt] = task.robot;
    let [gx, gy, gt] = task.goal;
    let mut sim: Vec<String> = vec![
        "--mode".into(),
        "lockstep".into(),
        "--scenario".into(),
        scenario_path.display().to_string(),
        "--seed".into(),
        task.seed.to_string(),
        "--period".into(),
        n(spec.controller.dt),
        "--robot-pose".into(),
        n(rx),
        n(ry),
        n(rt),
        "--goal".into(),
        n(gx),
        n(gy),
        n(gt),
        "--goal-tolerance".into(),
        n(GOAL_POS_TOL),
        n(GOAL_YAW_TOL_DEG),
    ];
    if task.body != spec.scenario.body {
        let b = task.body;
        sim.extend(["--box".into(), n(b.mass), n(b.depth), n(b.width), n(b.mu)]);
    }
    if spec.scenario.box_pose != task.box_pose {
        bail!("the task moves the box's start, which basepush-sim cannot take on its command line");
    }
    let config_toml = format!(
        "# basepushd configuration of eval task seed {} (basepush eval --print-task)\n{}",
        task.seed,
        config
            .to_toml()
            .context("writing the daemon configuration of the task")?
    );
    Ok(ProcessArgs {
        sim,
        daemon: vec!["--lockstep".into()],
        config_toml,
    })
}

/// Runs one episode. `record` receives every MPC request (for the benchmark),
/// `commands` every wheel command written to the simulator, in order.
pub fn run_episode(
    spec: &EpisodeSpec,
    task: &Task,
    record: Option<&mut Vec<(MpcRequest, f64)>>,
) -> Result<EpisodeResult> {
    run_episode_logged(spec, task, record, None)
}

/// [`run_episode`], also logging the wheel commands into `commands`.
pub fn run_episode_logged(
    spec: &EpisodeSpec,
    task: &Task,
    record: Option<&mut Vec<(MpcRequest, f64)>>,
    commands: Option<&mut Vec<WheelCommand>>,
) -> Result<EpisodeResult> {
    run_episode_with(spec, task, record, commands, None)
}

/// Builds the push solver of an episode's controller from the controller's
/// configuration (the task's box, the scenario's base, the MPC's settings).
pub type PushSolverFactory<'a> = &'a dyn Fn(&ControllerConfig) -> Result<Box<dyn PushSolver>>;

/// [`run_episode_logged`] with the controller's push cycles solved by the solver that
/// `push_solver` builds (`None`: our MPC, as `basepushd` runs it); the simulator, the
/// task logic, the noise and the time limit are the same. The MPC statistics of the
/// result (`solve_ns`, `fallbacks`, `deadline_misses`) are then the solver's.
pub fn run_episode_with(
    spec: &EpisodeSpec,
    task: &Task,
    mut record: Option<&mut Vec<(MpcRequest, f64)>>,
    mut commands: Option<&mut Vec<WheelCommand>>,
    push_solver: Option<PushSolverFactory<'_>>,
) -> Result<EpisodeResult> {
    let scenario = task_scenario(spec, task)?;
    let config = daemon_config(spec, task)?;
    let cfg = config.controller_config();
    let a_max = cfg
        .robot
        .a_max
        .min(cfg.mpc.accel_friction_fraction * task.body.friction_deceleration());
    let ctrl = build_controller(&config, cfg, push_solver)?;
    let mut harness = SimHarness::new(&config, ctrl).context("building the control loop")?;
    let period_ns = config.period_ns();
    let mut sim = SimCore::new(&scenario, SimOptions::lockstep(task.seed, period_ns))
        .context("building the simulator")?;
    let goal = task_goal(task);
    let mut res = EpisodeResult {
        seed: task.seed,
        phases: PhaseLog::new(spec, task),
        ..Default::default()
    };
    let period_s = period_ns as f64 * 1e-9;
    let ticks = (spec.time_limit_s * 1e9 / period_ns as f64).ceil() as u64;
    let mut checks = ContactChecks::new(&scenario, a_max, sim.output().truth.v);
    let mut rest_ticks = 0u32;
    let mut final_state = TaskState::Idle;
    for tick in 0..ticks {
        let now = sim.output().stamp_ns;
        let c = harness.cycle(sim.output(), (tick == 0).then_some(&goal));
        let out = c.telemetry.output;
        if out.solve_ns > 0 {
            count_solve(&mut res, out.solve_ns, out.mpc_ok, period_ns);
            if let Some(rec) = record.as_deref_mut()
                && let Some((req, _)) = harness.law().last_mpc()
            {
                rec.push((*req, now as f64 * 1e-9));
            }
        }
        let state = out.task.0;
        final_state = state;
        if state == TaskState::Done && res.time_to_goal_s.is_none() {
            res.time_to_goal_s = Some(now as f64 * 1e-9);
        }
        if let (Some(log), Some(cmd)) = (commands.as_deref_mut(), c.command) {
            log.push(cmd);
        }
        let o = sim.tick(c.command.as_ref());
        checks.tick(&o.steps, state, &mut res);
        let t = o.truth;
        res.phases.tick(
            state,
            period_s,
            (t.v, t.omega),
            t.object_twist.vx.hypot(t.object_twist.vy),
            (out.distance_to_goal, out.yaw_error),
        );
        if settled(state, &t, &mut rest_ticks) {
            break;
        }
    }
    let losses = harness.law().task().contact_losses();
    Ok(conclude(res, &sim, task, losses, final_state))
}

/// The episode's controller: `basepushd`'s law, or the same with the push cycles
/// solved by `push_solver`'s solver.
fn build_controller(
    config: &Config,
    cfg: ControllerConfig,
    push_solver: Option<PushSolverFactory<'_>>,
) -> Result<Controller> {
    Ok(match push_solver {
        None => law::build(config)?,
        Some(make) => {
            let solver = make(&cfg).context("building the push solver")?;
            Controller::with_push_solver(cfg, solver).context("building the controller")?
        }
    })
}

/// Counts one MPC solve of `solve_ns`: its time, a fallback, a missed deadline.
fn count_solve(res: &mut EpisodeResult, solve_ns: u64, mpc_ok: bool, period_ns: u64) {
    res.solve_ns.push(solve_ns);
    if !mpc_ok {
        res.fallbacks += 1;
    }
    if solve_ns > period_ns {
        res.deadline_misses += 1;
    }
}

/// Counts ticks in a row with the controller finished (done or given up) and box and
/// robot at rest; true at the third: nothing more happens.
fn settled(state: TaskState, t: &SimTruth, rest_ticks: &mut u32) -> bool {
    let speed = t.object_twist.vx.hypot(t.object_twist.vy) + t.object_twist.omega.abs();
    let finished = matches!(state, TaskState::Done | TaskState::Failed);
    if finished && speed < 1e-3 && t.v.abs() < 1e-3 {
        *rest_ticks += 1;
        *rest_ticks >= 3
    } else {
        *rest_ticks = 0;
        false
    }
}

/// The final errors of the true box and the verdict (module docs), once the loop ended.
fn conclude(
    mut res: EpisodeResult,
    sim: &SimCore,
    task: &Task,
    contact_losses: u64,
    final_state: TaskState,
) -> EpisodeResult {
    res.phases.close();
    let t = sim.output().truth;
    res.duration_s = sim.now_ns() as f64 * 1e-9;
    res.final_pos_err = (t.object.x - task.goal[0]).hypot(t.object.y - task.goal[1]);
    res.final_yaw_err_deg = wrap_angle(t.object.theta - task.goal[2]).abs().to_degrees();
    res.contact_losses = contact_losses;
    res.final_state = Some(final_state);
    res.success = res.final_pos_err <= POS_TOL
        && res.final_yaw_err_deg.to_radians() <= YAW_TOL
        && res.violations == 0
        && res.approach_touches == 0;
    res
}

/// The specification the eval's unit tests share: the default scenario and
/// controller, a 1 s time limit.
#[cfg(test)]
pub fn test_spec() -> EpisodeSpec {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/tiago-box.toml"
    );
    EpisodeSpec {
        scenario: Scenario::load(path).unwrap(),
        randomize: false,
        time_limit_s: 1.0,
        controller: ControllerConfig::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_daemon_configuration_gives_the_controller_eval_ran_before() {
        let spec = test_spec();
        let task = draw_task(&spec, task_seed(1, 0));
        let config = daemon_config(&spec, &task).unwrap();
        let mut old = spec.controller.clone();
        old.body = task.body;
        old.robot = spec.scenario.robot;
        assert_eq!(config.controller_config(), old);
        assert_eq!(config.period_ns(), 100_000_000);
    }

    #[test]
    fn process_flags_parse_back_to_the_same_bits() {
        let mut spec = test_spec();
        spec.randomize = true;
        let task = draw_task(&spec, task_seed(3, 5));
        let p = process_args(&spec, &task, std::path::Path::new("s.toml")).unwrap();
        let after = |flag: &str, n: usize| -> Vec<f64> {
            let i = p.sim.iter().position(|a| a == flag).unwrap();
            p.sim[i + 1..=i + n]
                .iter()
                .map(|s| s.parse().unwrap())
                .collect()
        };
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&after("--robot-pose", 3)), bits(&task.robot));
        assert_eq!(bits(&after("--goal", 3)), bits(&task.goal));
        let b = task.body;
        assert_eq!(
            bits(&after("--box", 4)),
            bits(&[b.mass, b.depth, b.width, b.mu])
        );
        let c = Config::from_toml_str(&p.config_toml, "test").unwrap();
        assert_eq!(c, daemon_config(&spec, &task).unwrap());
    }

    #[test]
    fn an_episode_starts_with_the_runtimes_stop_and_repeats_bit_for_bit() {
        let spec = test_spec();
        let task = draw_task(&spec, task_seed(1, 22));
        let run = || {
            let mut log = Vec::new();
            run_episode_logged(&spec, &task, None, Some(&mut log)).unwrap();
            log
        };
        let a = run();
        assert_eq!(a.len(), 10);
        // Nothing has arrived at tick 0: the runtime, not the law, stops the base.
        assert_eq!(a[0].mode, basepush_ipc_types::CommandMode::Stop.code());
        assert!(a.iter().enumerate().all(|(k, c)| c.seq == k as u64));
        let bits = |v: &[WheelCommand]| -> Vec<(u64, u64)> {
            v.iter()
                .map(|c| (c.left.to_bits(), c.right.to_bits()))
                .collect()
        };
        assert_eq!(bits(&a), bits(&run()));
    }
}
