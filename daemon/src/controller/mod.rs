//! The interface between the real-time runtime and the control law.
//!
//! The runtime validates every input (docs/design.md §8) before it gets here, decides
//! freshness, and converts the body command to wheel speeds through the HAL. The
//! controller owns the task state machine and the MPC. [`Controller::cycle`] must not
//! allocate, lock, log or block.

mod output;

use basepush_dynamics::{BoxParams, RobotParams, wrap_angle};
use basepush_ipc_types::{CommandMode, TaskState};
use thiserror::Error;

pub use self::output::{
    CommandModeCode, ContactStateCode, CycleOutput, SafeStopReasonCode, TaskStateCode,
};
pub use crate::cycle_input::CycleInput;
use crate::mpc::push_solver::PushSolver;
use crate::mpc::{
    CommandSource, Input, Mpc, MpcConfig, MpcError, MpcRequest, MpcResult, SolveStops, State,
    Target,
};
use crate::task::{Action, Face, TaskConfig, TaskMachine};

/// Everything the controller is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The MPC.
    pub mpc: MpcConfig,
    /// The task state machine.
    pub task: TaskConfig,
    /// The box the controller expects (its model parameters).
    pub body: BoxParams,
    /// The base.
    pub robot: RobotParams,
    /// Control period, s.
    pub dt: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            mpc: MpcConfig::default(),
            task: TaskConfig::default(),
            body: BoxParams::paper(),
            robot: RobotParams::pmb2(),
            dt: 0.1,
        }
    }
}

/// Why a controller could not be built.
#[derive(Debug, Error)]
pub enum ControllerError {
    /// The MPC could not be built.
    #[error(transparent)]
    Mpc(#[from] MpcError),
    /// The box geometry is invalid.
    #[error("box footprint: {0}")]
    Geometry(#[from] basepush_dynamics::geometry::GeometryError),
    /// The control period is not a positive finite number.
    #[error("control period dt = {0} s is invalid; allowed: > 0 s")]
    BadPeriod(f64),
}

/// A push solver that replaces [`Mpc::solve`] (see [`Controller::with_push_solver`]).
struct External(Box<dyn PushSolver>);

impl std::fmt::Debug for External {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("External(dyn PushSolver)")
    }
}

/// The control law: the task state machine and the SQP-MPC. Built once; [`Controller::cycle`]
/// does not allocate, lock, log or block.
#[derive(Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    mpc: Mpc,
    external: Option<External>,
    task: TaskMachine,
    last_v: f64,
    last_omega: f64,
    last_u: Input,
    last_state: TaskState,
    /// The re-labelled box pose at the push's first cycle: where its path starts.
    push_start: Option<[f64; 3]>,
    plan_seq: u64,
    last_mpc: Option<(MpcRequest, MpcResult)>,
}

impl Controller {
    /// Builds the MPC (both box orientations) and the state machine.
    pub fn new(cfg: ControllerConfig) -> Result<Self, ControllerError> {
        if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
            return Err(ControllerError::BadPeriod(cfg.dt));
        }
        let mpc = Mpc::new(cfg.mpc.clone(), cfg.body, cfg.robot)?;
        let task = TaskMachine::new(cfg.task, cfg.body.depth, cfg.body.width, cfg.robot.radius)?;
        Ok(Self {
            cfg,
            mpc,
            external: None,
            task,
            last_v: 0.0,
            last_omega: 0.0,
            last_u: Input::zeros(),
            last_state: TaskState::Idle,
            push_start: None,
            plan_seq: 0,
            last_mpc: None,
        })
    }

    /// The controller of [`Controller::new`] whose push cycles are solved by `solver`
    /// instead of its own MPC: the task logic, the contact state (from [`Mpc`]'s
    /// prediction models, still built for that), the command limits and the plan
    /// come from the controller as before. Whether a push cycle then allocates or
    /// blocks is up to the solver (see [`PushSolver`]).
    pub fn with_push_solver(
        cfg: ControllerConfig,
        solver: Box<dyn PushSolver>,
    ) -> Result<Self, ControllerError> {
        let mut c = Self::new(cfg)?;
        c.external = Some(External(solver));
        Ok(c)
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The state machine.
    pub fn task(&self) -> &TaskMachine {
        &self.task
    }

    /// The MPC (with an external push solver: only its models serve, for the contact
    /// state).
    pub fn mpc(&self) -> &Mpc {
        &self.mpc
    }

    /// The MPC request and result of the last cycle that ran the MPC (or the external
    /// push solver), for benchmarks and recordings.
    pub fn last_mpc(&self) -> Option<&(MpcRequest, MpcResult)> {
        self.last_mpc.as_ref()
    }

    /// Velocity commands limited to the base: v to [v_min, v_max], the wheel speeds, |ω|, and the
    /// change per period within the acceleration limits.
    fn limit(&self, v: f64, omega: f64) -> (f64, f64) {
        let r = &self.cfg.robot;
        let dt = self.cfg.dt;
        let dv = r.a_max * dt;
        let dw = r.alpha_max * dt;
        // reverse within the base's limit: the approach backs away from the box
        let mut v = v
            .clamp(self.last_v - dv, self.last_v + dv)
            .clamp(r.v_min, r.v_max);
        let omega = omega
            .clamp(self.last_omega - dw, self.last_omega + dw)
            .clamp(-r.omega_max, r.omega_max);
        let wheel = v.abs() + omega.abs() * r.wheel_separation / 2.0;
        if wheel > r.v_max {
            v = v.signum() * (r.v_max - omega.abs() * r.wheel_separation / 2.0).max(0.0);
        }
        (v, omega)
    }

    /// One control cycle; writes every field of `out`.
    pub fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        let action = self.task.update(input);
        let state = self.task.state();
        out.solve_ns = 0;
        out.qp_iterations = 0;
        out.cost = f64::NAN;
        out.mpc_ok = false;
        out.solve_stops = SolveStops::default();
        out.plan.len = 0;
        match action {
            Action::Stop => self.stop(input, out),
            Action::Drive { v, omega } => self.drive(v, omega, out),
            Action::Push { face, contact } => self.push(input, face, contact, out),
        }
        self.finish(state, out);
    }

    /// A stop: zero command, and the limiter's memory follows what the base reports
    /// (it brakes on its own).
    fn stop(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        out.mode = CommandModeCode(CommandMode::Stop);
        out.v = 0.0;
        out.omega = 0.0;
        self.last_v = input.robot.map_or(0.0, |r| r.v.max(0.0));
        self.last_omega = input.robot.map_or(0.0, |r| r.omega);
        self.last_u = Input::zeros();
    }

    /// A drive command of the approach, limited to the base.
    fn drive(&mut self, v: f64, omega: f64, out: &mut CycleOutput) {
        let (v, omega) = self.limit(v, omega);
        out.mode = CommandModeCode(CommandMode::Drive);
        out.v = v;
        out.omega = omega;
        self.last_v = v;
        self.last_omega = omega;
        self.last_u = Input::zeros();
    }

    /// A push cycle: the MPC (or the external push solver) from the contact state.
    fn push(&mut self, input: &CycleInput, face: Face, contact: f64, out: &mut CycleOutput) {
        if self.last_state != TaskState::Push {
            match &mut self.external {
                Some(e) => e.0.reset(),
                None => self.mpc.reset(),
            }
            self.last_u = Input::zeros();
            self.push_start = None;
        }
        // the task machine only answers Push with both states present
        let (Some(r), Some(o), Some(g)) = (input.robot, input.object, input.goal) else {
            out.mode = CommandModeCode(CommandMode::Stop);
            out.v = 0.0;
            out.omega = 0.0;
            self.last_u = Input::zeros();
            return;
        };
        let orientation = face.orientation();
        let box_pose = [o.pose.x, o.pose.y, face.heading(o.pose.theta)];
        let path_start = *self.push_start.get_or_insert(box_pose);
        // Headings arrive unwrapped (odometry and motion capture may count
        // turns): φ = θ_r − θ_o must be the angle between the two, not that
        // plus whole turns, or the MPC spins the robot to "undo" them.
        let robot_heading = box_pose[2] + wrap_angle(r.pose.theta - box_pose[2]);
        let x0: State = self.mpc.contact_state(
            orientation,
            [r.pose.x, r.pose.y, robot_heading],
            self.last_v,
            self.last_omega,
            box_pose,
            [o.twist.vx, o.twist.vy, o.twist.omega],
        );
        let req = MpcRequest {
            orientation,
            x0,
            target: Target {
                x: g.pose.x,
                y: g.pose.y,
                theta: face.heading(g.pose.theta),
            },
            path_start: Some(path_start),
            yc_ref: contact,
            u_prev: self.last_u,
            budget_ns: input.solve_budget_ns,
            stops: input.solve_stops,
            now_ns: input.now_ns,
        };
        let res = match &mut self.external {
            Some(e) => e.0.solve(&req),
            None => self.mpc.solve(&req),
        };
        let dt = self.cfg.dt;
        let rp = &self.cfg.robot;
        // Eq. 1: never reverse into (or away from) the box while pushing
        let v = (x0[3] + res.input[0] * dt).clamp(0.0, rp.v_max);
        let omega = (x0[4] + res.input[1] * dt).clamp(-rp.omega_max, rp.omega_max);
        self.task
            .report_mpc(res.source != CommandSource::Braking, v);
        out.mode = CommandModeCode(CommandMode::Drive);
        out.v = v;
        out.omega = omega;
        out.solve_ns = res.solve_ns;
        out.qp_iterations = res.qp_iterations;
        out.cost = res.cost;
        out.mpc_ok = res.source == CommandSource::Solved;
        out.solve_stops = res.stops;
        self.last_v = v;
        self.last_omega = omega;
        self.last_u = res.input;
        self.fill_plan(input.now_ns, face.heading_offset(), out);
        self.last_mpc = Some((req, res));
    }

    fn finish(&mut self, state: TaskState, out: &mut CycleOutput) {
        out.task = TaskStateCode(state);
        out.contact = ContactStateCode(self.task.contact());
        out.safe_stop_reason = SafeStopReasonCode(self.task.safe_stop_reason());
        out.distance_to_goal = self.task.distance_to_goal();
        out.yaw_error = self.task.yaw_error();
        out.contact_losses = self.task.contact_losses();
        out.approach_touches = self.task.approach_touches();
        self.last_state = state;
    }

    fn fill_plan(&mut self, now_ns: u64, heading_offset: f64, out: &mut CycleOutput) {
        use basepush_ipc_types::{PLAN_MAX_LEN, Pose2};
        let xs = match &self.external {
            Some(e) => e.0.predicted_states(),
            None => self.mpc.predicted_states(),
        };
        let len = xs.len().min(PLAN_MAX_LEN);
        self.plan_seq += 1;
        out.plan.stamp_ns = now_ns;
        out.plan.seq = self.plan_seq;
        // the plan's nodes are the MPC's prediction steps, whatever the control period
        out.plan.node_dt_ns = (self.mpc.step_s() * 1e9).round() as u64;
        out.plan.len = len as u32;
        for (i, x) in xs.iter().take(len).enumerate() {
            out.plan.robot[i] = Pose2::new(x[0], x[1], x[2]);
            out.plan.object[i] = Pose2::new(x[5], x[6], x[7] - heading_offset);
        }
        for i in len..PLAN_MAX_LEN {
            out.plan.robot[i] = Pose2::default();
            out.plan.object[i] = Pose2::default();
        }
    }
}
