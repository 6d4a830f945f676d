//! The fixed-iteration SQP-MPC (docs/design.md §5).
//!
//! Each cycle:
//!
//! 1. the previous accepted plan's inputs, shifted by the time elapsed since that plan
//!    started, rounded to whole prediction steps (last input repeated), are the initial
//!    guess ū (on the first cycle of a push: the push-start template, [`push_start`]; zeros when
//!    a push lost its plan). At a control period equal to the
//!    prediction step that is one node per cycle; at a 10 ms period with 0.1 s steps
//!    the guess moves one node every ten cycles, as the plan's own clock does;
//! 2. for each of `sqp_iterations` (default 2) iterations: roll the prediction model
//!    out from the measured state x_0 under ū, linearising every period (Jacobians and
//!    push forces on the sub-step grid with gradients), refill the fixed-pattern QP of
//!    [`ocp`] in place, solve it with the persistent QP solver (`qp_solver`: the
//!    Riccati interior point of [`riccati`] by default, or Clarabel), take the full step
//!    ū ← u*. The cost Hessian is Gauss–Newton (cost residuals only), so the QP is
//!    convex; the soft constraints make it feasible whatever the linearisation;
//! 3. the first input u_0 is the command (the runtime integrates it into v, ω).
//!
//! # Budget and fallback
//!
//! With a wall-clock budget, an SQP iteration starts only if the time used so far plus
//! the last iteration's time fits; inside the QP solver the deadline stops the
//! interior-point loop (the Riccati solver's `stop` callback; in Clarabel a
//! termination callback, since Clarabel's own `time_limit` counts its setup time too). A QP whose iterate is unusable (numerical error,
//! infeasibility certificate, non-finite) ends the SQP loop; the last accepted iterate
//! of this cycle is used if there is one. If none: the **fallback** is the previous
//! plan shifted by the elapsed time (its input for this moment), for at most N − 1
//! prediction steps after it was solved, whatever the control period; after that a
//! **braking** command, a = −min(a_max, v/dt),
//! α = −clamp(ω/dt, ±α_max), which brings the base to rest within its limits.
//!
//! A push's first cycle starts from the push-start template ([`push_start`]).

mod clarabel_qp;
pub mod condensed;
pub mod linearisation;
pub mod ocp;
mod pattern;
pub mod push_solver;
pub mod push_start;
pub mod reference;
mod request;
pub mod riccati;
pub mod riccati_qp;
pub mod sparse;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use basepush_dynamics::contact::Baumgarte;
use basepush_dynamics::geometry::Footprint;
use basepush_dynamics::prediction::{self, PredictionConfig, PredictionModel, Scheme};
use basepush_dynamics::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, RobotParams};
/// The status of a QP solve (Clarabel's statuses; the Riccati backend maps its own onto them).
pub use clarabel::solver::SolverStatus;

use basepush_dynamics::wrap_angle;
pub use clarabel_qp::QpTiming;
use condensed::Qp;
pub use linearisation::{Horizon, Input, NU, NX, State};
use ocp::ix;
pub use ocp::{Formulation, MpcConfig, OcpLimits, PredictionFriction, QpSolver, Target};
use reference::References;
use request::CAP_FLAG;
pub(crate) use request::stop_now;
pub use request::{CommandSource, MpcError, MpcRequest, MpcResult, QpOutcome, SolveStops};
use sparse::QpData;

/// The MPC, built once at start-up; [`Mpc::solve`] does not allocate.
pub struct Mpc {
    cfg: MpcConfig,
    models: [PredictionModel; 2],
    limits: [OcpLimits; 2],
    hz: Horizon,
    refs: References,
    step_lin: prediction::Linearisation,
    qp: Qp,
    u_plan: Vec<Input>,
    u_work: Vec<Input>,
    /// The first guess of a push's first cycle: the plan of a canonical push start
    /// solved at construction (module docs, push-start template).
    u_template: Vec<Input>,
    /// The next call is a push's first cycle after [`Mpc::reset`]: its first guess is
    /// `u_template`.
    from_template: bool,
    have_plan: bool,
    /// Prediction steps the plan was shifted by since it was solved.
    plan_age: usize,
    /// When the plan's first input (`u_plan[0]`) starts, on the requests' clock, ns.
    plan_start_ns: u64,
    deadline: Arc<AtomicU64>,
    epoch: Instant,
    last_iter_ns: u64,
}

impl std::fmt::Debug for Mpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc")
            .field("cfg", &self.cfg)
            .field("qp", &self.qp)
            .finish()
    }
}

fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), MpcError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(MpcError::Config {
            name,
            value,
            allowed,
        })
    }
}

/// The prediction model for `body` pushed on its −x face (`swap`: depth and width
/// exchanged, i.e. one of its ±y faces re-labelled as −x).
pub fn prediction_model(
    cfg: &MpcConfig,
    body: &BoxParams,
    robot: &RobotParams,
    swap: bool,
) -> Result<PredictionModel, MpcError> {
    let mut b = *body;
    if swap {
        std::mem::swap(&mut b.depth, &mut b.width);
    }
    let footprint = Footprint::rectangle(b.depth, b.width)?;
    let default = PredictionConfig::paper_default();
    let config = PredictionConfig {
        body: b,
        footprint,
        robot_radius: robot.radius,
        friction: FrictionParams {
            law: FrictionLaw::Isotropic,
            k: cfg.prediction_k.unwrap_or(default.friction.k),
            model: match cfg.prediction_friction {
                PredictionFriction::Gauss => FrictionModel::Gauss2,
                PredictionFriction::Corners => FrictionModel::Corners,
                PredictionFriction::Patch => FrictionModel::Patch {
                    resolution: cfg.prediction_patch as usize,
                },
            },
        },
        dt: default.dt,
        substeps: cfg.prediction_substeps.unwrap_or(default.substeps),
        baumgarte: Baumgarte::default(),
        scheme: Scheme::ImplicitEuler,
    };
    Ok(PredictionModel::new(config)?)
}

impl Mpc {
    /// Builds the prediction models (both orientations of `body`), records the QP
    /// pattern and sets up the QP solver on a representative push.
    pub fn new(cfg: MpcConfig, body: BoxParams, robot: RobotParams) -> Result<Self, MpcError> {
        check(
            "horizon",
            cfg.horizon as f64,
            (2..=prediction::MAX_SUBSTEPS * 4).contains(&cfg.horizon),
            "2..=256",
        )?;
        check(
            "sqp_iterations",
            cfg.sqp_iterations as f64,
            cfg.sqp_iterations >= 1,
            ">= 1",
        )?;
        check(
            "phi_max",
            cfg.phi_max,
            cfg.phi_max > 0.0 && cfg.phi_max < std::f64::consts::FRAC_PI_2,
            "0 < phi_max < pi/2",
        )?;
        check("v_min", cfg.v_min, cfg.v_min >= 0.0, ">= 0 m/s")?;
        check("rho_l1", cfg.rho_l1, cfg.rho_l1 > 0.0, "> 0")?;
        check(
            "accel_friction_fraction",
            cfg.accel_friction_fraction,
            cfg.accel_friction_fraction > 0.0 && cfg.accel_friction_fraction < 1.0,
            "0 < f < 1 (Eq. 1: a_max below mu g)",
        )?;
        let models = [
            prediction_model(&cfg, &body, &robot, false)?,
            prediction_model(&cfg, &body, &robot, true)?,
        ];
        let mu_g = body.friction_deceleration();
        let limits = [
            OcpLimits::resolve(&cfg, &robot, body.width, mu_g),
            OcpLimits::resolve(&cfg, &robot, body.depth, mu_g),
        ];
        let n = cfg.horizon;
        let n_lambda = models[0].push_force_points();
        let mut hz = Horizon::new(n, n_lambda);
        let mut step_lin = prediction::Linearisation::default();
        let x0 = models[0].pushing_state([0.0, 0.0, 0.0], 0.2, 0.0, 0.0, 0.0);
        let u = vec![Input::zeros(); n];
        rollout(&models[0], &x0, &u, &mut hz, &mut step_lin);
        let deadline = Arc::new(AtomicU64::new(u64::MAX));
        let epoch = Instant::now();
        let mut refs = References::new(n);
        let goal = Target {
            x: 2.0,
            y: 0.3,
            theta: 0.2,
        };
        refs.fill(&cfg, &goal, None, &x0, models[0].config().dt);
        let data = QpData {
            lin: &hz,
            refs: &refs,
            u_prev: Input::zeros(),
            limits: limits[0],
            early: false,
        };
        let qp = Qp::new(&cfg, &data, deadline.clone(), epoch)?;
        let mut mpc = Self {
            cfg,
            models,
            limits,
            hz,
            refs,
            step_lin,
            qp,
            u_plan: vec![Input::zeros(); n],
            u_work: vec![Input::zeros(); n],
            u_template: vec![Input::zeros(); n],
            from_template: false,
            have_plan: false,
            plan_age: 0,
            plan_start_ns: 0,
            deadline,
            epoch,
            last_iter_ns: 0,
        };
        mpc.solve_template();
        Ok(mpc)
    }

    /// The configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.cfg
    }

    /// The prediction model of an orientation (0 or 1).
    pub fn model(&self, orientation: usize) -> &PredictionModel {
        &self.models[orientation.min(1)]
    }

    /// The resolved limits of an orientation.
    pub fn limits(&self, orientation: usize) -> &OcpLimits {
        &self.limits[orientation.min(1)]
    }

    /// QP size (variables, rows) and non-zeros (P upper, A).
    pub fn qp_size(&self) -> ((usize, usize), (usize, usize)) {
        (self.qp.size(), self.qp.nnz())
    }

    /// Where the QP solves' time went since start-up (see [`QpTiming`]).
    pub fn qp_timing(&self) -> QpTiming {
        self.qp.timing()
    }

    /// The states of the last linearisation (x̄_0 … x̄_N): after a successful call, the
    /// rollout of the accepted plan's inputs of the last SQP iteration's start.
    pub fn predicted_states(&self) -> &[State] {
        &self.hz.x
    }

    /// The accepted plan's inputs (shifted on fallback).
    pub fn plan_inputs(&self) -> &[Input] {
        &self.u_plan
    }

    /// A state on the contact manifold of `orientation` from measured parts.
    pub fn contact_state(
        &self,
        orientation: usize,
        robot_pose: [f64; 3],
        v: f64,
        omega: f64,
        box_pose: [f64; 3],
        box_twist: [f64; 3],
    ) -> State {
        self.model(orientation)
            .contact_state(robot_pose, v, omega, box_pose, box_twist)
    }

    fn braking(&self, x0: &State, lim: &OcpLimits) -> Input {
        let dt = self.models[0].config().dt;
        let v = x0[ix::V];
        let a = if v > 0.0 {
            -(v / dt).min(lim.a_max)
        } else {
            (-v / dt).min(lim.a_max)
        };
        let alpha = (-x0[ix::W] / dt).clamp(-lim.alpha_max, lim.alpha_max);
        Input::new(a, alpha)
    }

    /// The cost's references for `req` into `self.refs`: the goal's heading unwrapped
    /// to within ±π of the box's, then the box's path to it ([`reference`]).
    fn fill_references(&mut self, req: &MpcRequest) {
        let mut goal = req.target;
        goal.theta = req.x0[ix::TO] + wrap_angle(goal.theta - req.x0[ix::TO]);
        let dt = self.step_s();
        self.refs
            .fill(&self.cfg, &goal, req.path_start, &req.x0, dt);
        self.refs.yc = req.yc_ref;
    }

    /// The pose references of the last solve (nodes 0 … N; see [`reference`]).
    pub fn references(&self) -> &References {
        &self.refs
    }

    /// The QP an SQP iteration of `req` would solve when linearised about the inputs
    /// `u` (clamped to the limits; length N): for comparing QP solvers on the MPC's own
    /// problems (tests, benchmarks). The plan and warm start are not touched.
    pub fn linearise(&mut self, req: &MpcRequest, u: &[Input]) -> QpData<'_> {
        let o = req.orientation.min(1);
        let lim = self.limits[o];
        for (w, p) in self.u_work.iter_mut().zip(u) {
            *w = *p;
            clamp_input(w, &lim);
        }
        self.fill_references(req);
        self.linearise_work(o, &req.x0);
        QpData {
            lin: &self.hz,
            refs: &self.refs,
            u_prev: req.u_prev,
            limits: lim,
            early: false,
        }
    }

    /// One MPC cycle. Never allocates; never fails (see the module's fallback rules).
    pub fn solve(&mut self, req: &MpcRequest) -> MpcResult {
        let t0 = Instant::now();
        let o = req.orientation.min(1);
        let lim = self.limits[o];
        let budget = self.arm_deadline(req, t0);
        self.warm_start(req.now_ns, &lim);
        self.fill_references(req);
        let mut result = MpcResult::default();
        let finite = req.x0.iter().all(|v| v.is_finite());
        for i in 0..self.cfg.sqp_iterations {
            if !finite {
                break;
            }
            let it0 = Instant::now();
            if let Some(budget) = budget {
                let used = it0.duration_since(t0).as_nanos() as u64;
                if used + self.last_iter_ns > budget {
                    result.out_of_time = true;
                    break;
                }
            }
            if let Some(st) = req.stops {
                // a recorded solve that started fewer QPs stopped at the budget check
                if i as u32 >= st.qps {
                    result.out_of_time = true;
                    break;
                }
                self.replay_cut(st, i as u32);
            }
            if !self.sqp_iteration(req, o, &lim, it0, &mut result) || result.out_of_time {
                break;
            }
        }
        self.conclude(req, &lim, &mut result);
        self.deadline.store(u64::MAX, Ordering::Relaxed);
        result.solve_ns = t0.elapsed().as_nanos() as u64;
        result
    }

    /// Stores the QP solver's deadline word for this solve and returns the time
    /// budget the SQP loop checks (none when a recording's stops are replayed: those
    /// say where to stop instead).
    fn arm_deadline(&self, req: &MpcRequest, t0: Instant) -> Option<u64> {
        let start_ns = t0.duration_since(self.epoch).as_nanos() as u64;
        let budget = if req.stops.is_some() {
            None
        } else {
            req.budget_ns
        };
        let deadline = budget.map(|b| start_ns.saturating_add(b));
        let word = deadline.unwrap_or(u64::MAX);
        self.deadline.store(word, Ordering::Relaxed);
        budget
    }

    /// The prediction step (the node spacing of the plan), s.
    pub fn step_s(&self) -> f64 {
        self.models[0].config().dt
    }

    /// The first guess: the last plan shifted by the time elapsed since it started, in
    /// whole prediction steps rounded to the nearest (its last input repeated), or
    /// zeros, within the limits.
    fn warm_start(&mut self, now_ns: u64, lim: &OcpLimits) {
        if self.have_plan {
            let k = self.steps_elapsed(now_ns);
            let n = self.u_plan.len();
            let last = self.u_plan[n - 1];
            self.u_plan.rotate_left(k.min(n));
            for u in &mut self.u_plan[n - k.min(n)..] {
                *u = last;
            }
            self.plan_age = self.plan_age.saturating_add(k);
        }
        let from_template = std::mem::take(&mut self.from_template);
        for ((w, p), t) in self
            .u_work
            .iter_mut()
            .zip(&self.u_plan)
            .zip(&self.u_template)
        {
            *w = if self.have_plan {
                *p
            } else if from_template {
                *t
            } else {
                Input::zeros()
            };
            clamp_input(w, lim);
        }
    }

    /// Whole prediction steps (rounded to the nearest) from the plan's start to
    /// `now_ns`; moves the plan's start by them. A clock that went back counts 0.
    fn steps_elapsed(&mut self, now_ns: u64) -> usize {
        let step_ns = ((self.step_s() * 1e9).round() as u64).max(1);
        let elapsed = now_ns.saturating_sub(self.plan_start_ns);
        let k = elapsed.saturating_add(step_ns / 2) / step_ns;
        self.plan_start_ns = self.plan_start_ns.saturating_add(k.saturating_mul(step_ns));
        usize::try_from(k).unwrap_or(usize::MAX)
    }

    /// Replaying a recording: the last QP it started is cut where it was cut.
    fn replay_cut(&self, st: SolveStops, i: u32) {
        let last = i + 1 == st.qps;
        let w = if last && st.cut {
            CAP_FLAG | u64::from(st.cut_at)
        } else {
            u64::MAX
        };
        self.deadline.store(w, Ordering::Relaxed);
    }

    /// The rollout of `u_work` from `x0` with model `o`, linearised along it, into
    /// `hz`.
    fn linearise_work(&mut self, o: usize, x0: &State) {
        rollout(
            &self.models[o],
            x0,
            &self.u_work,
            &mut self.hz,
            &mut self.step_lin,
        );
    }

    /// One SQP iteration: linearise along the current inputs, solve the QP, accept
    /// its inputs. False when the iteration failed (the loop stops, the last
    /// accepted plan stands).
    fn sqp_iteration(
        &mut self,
        req: &MpcRequest,
        o: usize,
        lim: &OcpLimits,
        it0: Instant,
        result: &mut MpcResult,
    ) -> bool {
        result.stops.qps += 1;
        self.linearise_work(o, &req.x0);
        let lin_done = Instant::now();
        result.linearise_ns += lin_done.duration_since(it0).as_nanos() as u64;
        if !self.hz.x.iter().all(|x| x.iter().all(|v| v.is_finite())) {
            return false;
        }
        let data = QpData {
            lin: &self.hz,
            refs: &self.refs,
            u_prev: req.u_prev,
            limits: *lim,
            // the last QP's plan is the command; the ones before only move the
            // linearisation point (see `MpcConfig::early_qp_tol_gap`)
            early: (result.stops.qps as usize) < self.cfg.sqp_iterations,
        };
        let outcome = match self.qp.solve(&data, &mut self.u_work) {
            Ok(out) => out,
            Err(_) => return false,
        };
        result.qp_iterations += outcome.iterations;
        result.qp_ns += lin_done.elapsed().as_nanos() as u64;
        self.last_iter_ns = it0.elapsed().as_nanos() as u64;
        if matches!(
            outcome.status,
            SolverStatus::CallbackTerminated | SolverStatus::MaxTime
        ) {
            result.out_of_time = true;
            result.stops.cut = true;
            result.stops.cut_at = outcome.iterations;
        }
        if !outcome.ok {
            return false;
        }
        for u in self.u_work.iter_mut() {
            clamp_input(u, lim);
        }
        result.sqp_accepted += 1;
        result.cost = outcome.cost;
        result.max_slack = outcome.max_slack;
        self.u_plan.copy_from_slice(&self.u_work);
        true
    }

    /// The command of this cycle: the solved plan, else the shifted last plan while
    /// it lasts (at most N − 1 prediction steps after it was solved), else braking.
    fn conclude(&mut self, req: &MpcRequest, lim: &OcpLimits, result: &mut MpcResult) {
        if result.sqp_accepted > 0 {
            self.have_plan = true;
            self.plan_age = 0;
            self.plan_start_ns = req.now_ns;
            result.source = CommandSource::Solved;
            result.input = self.u_plan[0];
        } else if self.have_plan && self.plan_age < self.cfg.horizon {
            result.source = CommandSource::ShiftedPlan;
            result.input = self.u_plan[0];
        } else {
            self.have_plan = false;
            result.source = CommandSource::Braking;
            result.input = self.braking(&req.x0, lim);
        }
    }
}

fn clamp_input(u: &mut Input, lim: &OcpLimits) {
    u[ix::A] = u[ix::A].clamp(-lim.a_max, lim.a_max);
    u[ix::ALPHA] = u[ix::ALPHA].clamp(-lim.alpha_max, lim.alpha_max);
    if !u.iter().all(|v| v.is_finite()) {
        *u = Input::zeros();
    }
}

/// Rolls `model` out from `x0` under `u`, linearising every period into `hz`.
fn rollout(
    model: &PredictionModel,
    x0: &State,
    u: &[Input],
    hz: &mut Horizon,
    lin: &mut prediction::Linearisation,
) {
    hz.x[0] = *x0;
    let nl = hz.n_lambda;
    for (k, uk) in u.iter().enumerate().take(hz.n) {
        model.linearise(&hz.x[k], uk, lin);
        hz.u[k] = *uk;
        hz.f[k] = lin.x_next;
        hz.x[k + 1] = lin.x_next;
        hz.a[k] = lin.a;
        hz.b[k] = lin.b;
        for j in 0..nl {
            let e = k * nl + j;
            let valid = j < lin.points;
            hz.lambda[e] = if valid { lin.lambda[j] } else { 0.0 };
            let g = &lin.lambda_grad[j];
            for i in 0..NX {
                hz.lambda_dx[e][i] = if valid { g[i] } else { 0.0 };
            }
            for l in 0..NU {
                hz.lambda_du[e][l] = if valid { g[NX + l] } else { 0.0 };
            }
        }
    }
}
