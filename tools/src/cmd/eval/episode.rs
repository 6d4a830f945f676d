//! One closed-loop episode: the simulator's truth (patch friction, isotropic law,
//! sensor noise on) against the controller, both in-process, in lockstep.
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
//! Success: at the end of the episode (the controller reports done and the box has come
//! to rest, or the time limit) the true box lies within 5 cm and 5° of the goal, and the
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

use anyhow::{Context, Result};
use basepush_daemon::controller::{Controller, ControllerConfig, CycleInput, CycleOutput};
use basepush_daemon::mpc::{MpcRequest, ocp::wrap};
use basepush_dynamics::BoxParams;
use basepush_dynamics::geometry::{Footprint, disk_contact};
use basepush_dynamics::scenario::Scenario;
use basepush_dynamics::{FrictionLaw, FrictionModel};
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::{
    CommandMode, ObjectState, Pose2, PushGoal, RobotState, TaskState, WheelCommand,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Control period, ns.
pub const PERIOD_NS: u64 = 100_000_000;
/// Success tolerances.
pub const POS_TOL: f64 = 0.05;
/// Success heading tolerance, rad.
pub const YAW_TOL: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Samples older than this are stale, ns.
const STALE_NS: u64 = 300_000_000;

/// How episodes are drawn and run.
#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    /// The base scenario (box, robot, sensors, sim step).
    pub scenario: Scenario,
    /// Draw the box parameters too.
    pub randomize: bool,
    /// Simulated time limit, s.
    pub time_limit_s: f64,
    /// The controller's configuration (box parameters are overwritten per task).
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
        wrap(b0[2] + dyaw),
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

/// Newest sample of a burst, if any.
fn newest<T: Copy>(v: &[T]) -> Option<T> {
    v.last().copied()
}

/// Runs one episode. `record` receives every MPC request (for the benchmark).
pub fn run_episode(
    spec: &EpisodeSpec,
    task: &Task,
    mut record: Option<&mut Vec<(MpcRequest, f64)>>,
) -> Result<EpisodeResult> {
    let scenario = task_scenario(spec, task)?;
    let mut cfg = spec.controller.clone();
    cfg.body = task.body;
    cfg.robot = scenario.robot;
    let a_max = cfg
        .robot
        .a_max
        .min(cfg.mpc.accel_friction_fraction * task.body.friction_deceleration());
    let mut ctrl = Controller::new(cfg).context("building the controller")?;
    let mut sim = SimCore::new(&scenario, SimOptions::lockstep(task.seed, PERIOD_NS))
        .context("building the simulator")?;
    let footprint = scenario.footprint.clone();
    let radius = scenario.robot.radius;
    let goal = PushGoal {
        stamp_ns: 0,
        seq: 1,
        id: 1,
        pose: Pose2::new(task.goal[0], task.goal[1], task.goal[2]),
        pos_tolerance: 0.03,
        yaw_tolerance: 3f64.to_radians(),
    };
    let mut res = EpisodeResult {
        seed: task.seed,
        ..Default::default()
    };
    let mut robot: Option<RobotState> = None;
    let mut object: Option<ObjectState> = None;
    let mut out = CycleOutput::default();
    let ticks = (spec.time_limit_s * 1e9 / PERIOD_NS as f64).ceil() as u64;
    let mut prev_contact = false;
    let mut prev_v = sim.output().truth.v;
    let mut rest_ticks = 0u32;
    let dt = scenario.dt;
    for tick in 0..ticks {
        let o = sim.output();
        let now = o.stamp_ns;
        if let Some(r) = newest(&o.robot_mocap) {
            robot = Some(r);
        }
        if let Some(b) = newest(&o.object_mocap) {
            object = Some(b);
        }
        let input = CycleInput {
            now_ns: now,
            robot,
            object,
            goal: Some(goal),
            robot_stale: robot.is_none_or(|r| now.saturating_sub(r.stamp_ns) > STALE_NS),
            object_stale: object.is_none_or(|b| now.saturating_sub(b.stamp_ns) > STALE_NS),
            hal_fault: false,
            rejected_input: false,
            shutdown: false,
            solve_budget_ns: None,
        };
        let state_before = out.task.0;
        ctrl.cycle(&input, &mut out);
        if out.solve_ns > 0 {
            res.solve_ns.push(out.solve_ns);
            if !out.mpc_ok {
                res.fallbacks += 1;
            }
            if out.solve_ns > PERIOD_NS {
                res.deadline_misses += 1;
            }
            if let Some(rec) = record.as_deref_mut()
                && let Some((req, _)) = ctrl.last_mpc()
            {
                rec.push((*req, now as f64 * 1e-9));
            }
        }
        if out.task.0 == TaskState::Done && res.time_to_goal_s.is_none() {
            res.time_to_goal_s = Some(now as f64 * 1e-9);
        }
        let (left, right) = scenario.robot.wheels_from_body(out.v, out.omega);
        let cmd = WheelCommand {
            stamp_ns: now,
            seq: tick,
            left,
            right,
            mode: out.mode.0.code(),
            reserved: 0,
        };
        let state = out.task.0;
        let o = sim.tick(Some(&cmd));
        let pushing = matches!(state, TaskState::Engage | TaskState::Push | TaskState::Done);
        for s in &o.steps {
            if s.in_contact {
                let c = disk_contact(&footprint, s.object, [s.robot[0], s.robot[1]], radius);
                let push_dir = (-c.normal[1]).atan2(-c.normal[0]);
                let bad = u64::from(s.v < -1e-3)
                    + u64::from(wrap(s.robot[2] - push_dir).abs() >= std::f64::consts::FRAC_PI_2)
                    + u64::from(((s.v - prev_v) / dt).abs() > a_max + 1e-6);
                if pushing {
                    res.violations += bad;
                } else {
                    res.release_violations += bad;
                }
                if !prev_contact
                    && matches!(state, TaskState::Approach | TaskState::Idle)
                    && matches!(state_before, TaskState::Approach | TaskState::Idle)
                {
                    res.approach_touches += 1;
                }
            }
            prev_contact = s.in_contact;
            prev_v = s.v;
        }
        let t = o.truth;
        let speed = t.object_twist.vx.hypot(t.object_twist.vy) + t.object_twist.omega.abs();
        if state == TaskState::Done && speed < 1e-3 && t.v.abs() < 1e-3 {
            rest_ticks += 1;
            if rest_ticks >= 3 {
                break;
            }
        } else {
            rest_ticks = 0;
        }
    }
    let t = sim.output().truth;
    res.duration_s = sim.now_ns() as f64 * 1e-9;
    res.final_pos_err = (t.object.x - task.goal[0]).hypot(t.object.y - task.goal[1]);
    res.final_yaw_err_deg = wrap(t.object.theta - task.goal[2]).abs().to_degrees();
    res.contact_losses = ctrl.task().contact_losses();
    res.final_state = Some(out.task.0);
    res.success = res.final_pos_err <= POS_TOL
        && res.final_yaw_err_deg.to_radians() <= YAW_TOL
        && res.violations == 0
        && res.approach_touches == 0;
    let _ = CommandMode::Drive;
    Ok(res)
}
