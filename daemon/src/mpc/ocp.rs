//! The optimal control problem the MPC solves, in one place (cost, constraints,
//! weights, limits), so that a peer solver can be set up on exactly the same problem.
//!
//! # Model
//!
//! `dynamics::prediction::PredictionModel`: contact kept closed on the box's −x face,
//! corner friction, state x ∈ ℝ¹¹ = [x_r, y_r, θ_r, v, ω, x_o, y_o, θ_o, ẋ_o, ẏ_o, θ̇_o],
//! input u = [a, α] (body accelerations held over one period dt), discrete map
//! x_{k+1} = f(x_k, u_k), push force λ(x, u) at every integrator sub-step. The box the
//! MPC sees is always pushed on its −x face: to push another face the controller
//! re-labels the box (heading offset, depth and width swapped) before calling it.
//!
//! # Cost (Gauss–Newton: every term is ½ w r² of a residual r)
//!
//! ```text
//!  J = Σ_{k=1..N} ½ [ w_pos e_c,k² + w_lag e_l,k² + w_yaw (θ_o,k − r_θ,k)² + w_yc (y_c,k − y_ref)² + w_phi φ_k²
//!                    + w_v v_k² + w_omega ω_k² ]
//!    + ½ [ w_pos_N |p_o,N − r_N|² + w_yaw_N (θ_o,N − r_θ,N)² + w_twist_N |q̇_o,N|² ]
//!    + Σ_{k=0..N−1} ½ [ w_a a_k² + w_alpha α_k² + w_da (a_k − a_{k−1})² + w_dalpha (α_k − α_{k−1})² ]
//!    + Σ_{k=1..N} ( rho_l1 s_k + ½ rho_l2 s_k² )
//! ```
//!
//! with e_l,k + i e_c,k = e^{−i r_θ,k} (p_o,k − r_k) the position error along and
//! across the reference's heading (lag and contour error, as in contouring control: a
//! box that lags its reference in a curve may stay behind it, not cut the curve's
//! inside to get nearer to it), y_c = −sin θ_o (x_r − x_o) + cos θ_o (y_r − y_o) (the contact point on the face,
//! linearised), φ = θ_r − θ_o, and a_{−1}, α_{−1} the inputs applied last cycle.
//! (r_k, r_θ,k) is node k's pose reference: the point of the box's path to the goal
//! that a speed profile along it reaches at node k, and the path's heading there
//! ([`super::reference`]); the goal's heading is unwrapped to within ±π of the box's.
//! y_ref is the request's contact reference: 0 (the face's centre), or off the centre
//! for a push that is to turn the box.
//!
//! # Constraints
//!
//! Hard (always satisfiable, they bound only the inputs): |a_k| ≤ a_max, |α_k| ≤ α_max,
//! with a_max ≤ min(base limit, `accel_friction_fraction` · μ g) — Eq. 1's bound: the
//! robot never decelerates faster than friction alone decelerates the box, so the box
//! never runs away from it.
//!
//! Soft, one slack s_k ≥ 0 per node shared by all rows of the node (an exact L1
//! penalty, `rho_l1` larger than any multiplier), so every linearised QP is feasible:
//!
//! | row | meaning |
//! |---|---|
//! | v_k ≥ v_min,k − s_k | Eq. 1, forward motion; v_min,k fades to 0 near the goal |
//! | v_k ≤ v_push + s_k | pushing speed cap (the box must be stoppable within a_max) |
//! | \|φ_k\| ≤ φ_max + s_k | Eq. 1, φ_max < 90° |
//! | \|ω_k\| ≤ ω_max + s_k | base yaw-rate limit |
//! | \|v_k ± ω_k b/2\| ≤ r_w ω_wheel,max + s_k | wheel-speed limits (ω_wheel,max = v_max / r_w) |
//! | \|y_c,k\| ≤ L_o/2 − margin + s_k | contact stays on the face (linearised) |
//! | λ_{k,j} ≥ λ_min − s_{k+1} | push force at every sub-step j of interval k (linearised) |
//!
//! v_min,k = v_min · clamp((d̄_k − d_stop) / d_fade, 0, 1), with d̄_k the box's distance
//! to the goal at node k of the linearisation trajectory, and 0 when the box has
//! overshot: the goal is not ahead of the box and the box is level with or past it
//! along the goal's approach line (see [`v_min_at`]; the task logic then
//! re-approaches). Far from the goal the robot
//! must keep pushing forward (Eq. 1, v > 0), near it it may brake to rest within a_max
//! and the box stops with it.

/// Indices into the prediction model's state vector.
pub mod ix {
    /// Robot x, m.
    pub const XR: usize = 0;
    /// Robot y, m.
    pub const YR: usize = 1;
    /// Robot heading, rad.
    pub const TR: usize = 2;
    /// Robot forward velocity, m/s.
    pub const V: usize = 3;
    /// Robot yaw rate, rad/s.
    pub const W: usize = 4;
    /// Box x, m.
    pub const XO: usize = 5;
    /// Box y, m.
    pub const YO: usize = 6;
    /// Box heading, rad.
    pub const TO: usize = 7;
    /// Box ẋ, m/s.
    pub const VXO: usize = 8;
    /// Box ẏ, m/s.
    pub const VYO: usize = 9;
    /// Box θ̇, rad/s.
    pub const WO: usize = 10;
    /// Input: forward acceleration, m/s².
    pub const A: usize = 0;
    /// Input: yaw acceleration, rad/s².
    pub const ALPHA: usize = 1;
}

/// Which QP the SQP iteration builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// States and inputs are variables, the linearised dynamics equality rows: large
    /// but very sparse (banded) KKT system.
    MultipleShooting,
    /// Inputs (and slacks) only: states eliminated through the linearised dynamics,
    /// small but dense.
    Condensed,
}

/// Which QP solver the SQP iteration uses (`mpc.qp_solver`, and the benches'
/// `--qp` / `--qp-solver`: the same names, `clarabel` and `riccati`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolver {
    /// Clarabel on the QP of `formulation` (the reference solver).
    Clarabel,
    /// The stage-structured Riccati interior-point solver (`mpc::riccati`); it solves
    /// the multiple-shooting QP in stage form and ignores `formulation`. The default.
    #[default]
    Riccati,
}

/// Where the prediction model evaluates the floor's friction (`mpc.prediction_friction`).
///
/// Pushed at y_c off its centre, a box turns quasi-statically where the push's moment
/// −y_c F balances the floor's friction moment; for small curvature κ that gives
/// κ ≈ y_c / E[x²], E[x²] the load-weighted second moment of the support along the
/// push: D²/12 for a uniform load (the simulator's), D²/4 at the corners. A corner
/// model's box turns three times slower per y_c than the true one (for the paper's
/// box: κ = 1 m⁻¹ needs y_c = 0.106 m at the corners, 0.029 m under uniform load), so
/// the MPC over-turned the box on every bend of its path, and pushes ended beside the
/// goal with the heading right. `basepush eval --tasks 200 --seed 1` (Clarabel):
/// corners 37.3 s median time to goal, 2 pushes per task (p50), 36 of 200 tasks in one
/// push; a 2 × 2 patch (E[x²] = D²/16) 32.3 s, 71; a 3 × 3 patch (D²/13.5) 22.6 s, 1
/// push, 144; with the Riccati backend, the Gauss points 21.9 s, 1 push, p95 49.6 s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PredictionFriction {
    /// The 2 × 2 Gauss–Legendre points of the footprint
    /// ([`basepush_dynamics::params::FrictionModel::Gauss2`]): four points like the
    /// corners, at the same cost, with a uniform load's second moments exactly.
    #[default]
    Gauss,
    /// The four corners (the paper's real-time simplification).
    Corners,
    /// The centres of a `prediction_patch` × `prediction_patch` grid of equal loads
    /// (the solve's cost grows with the n² points).
    Patch,
}

/// The termination tolerances of one QP solve (the same forms in both QP solvers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpTolerances {
    /// Absolute duality gap.
    pub gap_abs: f64,
    /// Duality gap relative to |objective|.
    pub gap_rel: f64,
    /// Primal and dual feasibility (relative to 1 + the data's scale).
    pub feas: f64,
}

impl QpTolerances {
    /// The MPC's last QP of every SQP step (its plan is the command): gap 1e-4,
    /// feasibility 1e-5 (see [`super::clarabel_qp`] and [`super::riccati_qp`]).
    pub const LAST: Self = Self {
        gap_abs: 1e-4,
        gap_rel: 1e-4,
        feas: 1e-5,
    };
}

impl MpcConfig {
    /// The tolerances of an SQP step's QPs before its last (`early_qp_tol_*`).
    pub fn early_qp_tolerances(&self) -> QpTolerances {
        QpTolerances {
            gap_abs: self.early_qp_tol_gap,
            gap_rel: self.early_qp_tol_gap,
            feas: self.early_qp_tol_feas,
        }
    }
}

/// The MPC's configuration: horizon, solver caps, the OCP's weights and limits.
/// `Default` gives the documented defaults (like Clarabel's settings structs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcConfig {
    /// Horizon N (nodes after the initial state). Default 30.
    pub horizon: usize,
    /// SQP iterations per cycle. Default 2.
    pub sqp_iterations: usize,
    /// Interior-point iteration cap per QP. Default 20.
    pub qp_max_iter: u32,
    /// Duality-gap tolerance (absolute, and relative to |objective|) of an SQP step's
    /// QPs before its last, for both QP solvers; the last QP keeps the solvers' 1e-4.
    /// Default 1e-2. An early QP only sets the next linearisation point, which is
    /// off the answer by the linearisation's error anyway, so its solution need not be
    /// tight (an inexact SQP; the command comes from the last QP, solved as before).
    /// `basepush bench mpc --qp riccati --formulation sparse --episodes 20` (2107
    /// steps): interior-point iterations per step p99 14 → 11, steps taking 12 or more
    /// 31 → 19, mean 3.25 → 2.92 (with `early_qp_tol_feas` 1e-4); 3e-3 gave p99 13.
    /// `basepush eval --tasks 200` (riccati): the same successes, times to goal and
    /// time ratios. 1e-4: every QP to the same tolerances.
    pub early_qp_tol_gap: f64,
    /// Primal and dual feasibility tolerance (relative, as the solvers' own) of those
    /// early QPs; the last QP keeps 1e-5. Default 1e-4: the next linearisation point
    /// stays feasible to ten times the last QP's tolerance. 1e-3 cut the iterations
    /// further in the same bench (per step p50 3 → 2, p99 8 with the gap at 1e-1) and
    /// was not tried in closed loop.
    pub early_qp_tol_feas: f64,
    /// QP formulation (Clarabel only). Default multiple shooting.
    pub formulation: Formulation,
    /// QP solver. Default Riccati: on the same recorded states (`basepush bench mpc
    /// --qp riccati,clarabel`) 5–8× faster than Clarabel at p50, with the same eval
    /// successes; Clarabel stays the reference it is checked against
    /// (`tools/src/cmd/qp_agreement.rs`) and a configured alternative.
    pub qp_solver: QpSolver,
    /// Friction steepness k inside the prediction model, s/m (`None`: the prediction
    /// model's default, 50). Default 15: with the stiff k of the truth the
    /// linearisation about a box at rest is a near-rigid viscous damper, and the QP
    /// sees almost no motion for a push (the robot stalls short of the goal); the
    /// simulator keeps the stiff truth. `basepush eval --tasks 20 --seed 1`: 75 % with
    /// k = 50, 95 % with 15 (both with the heading weights below).
    pub prediction_k: Option<f64>,
    /// Integrator sub-steps of the prediction model (`None`: its default).
    pub prediction_substeps: Option<usize>,
    /// Where the prediction model evaluates the floor's friction. Default `gauss`.
    pub prediction_friction: PredictionFriction,
    /// Cells per side of the `patch` friction model (1..=8). Default 3.
    pub prediction_patch: u32,

    /// Cruise speed of the reference along the box's path to the goal, m/s (see
    /// [`super::reference`]; at most `v_push_max`). Default 0.35, `v_push_max`'s
    /// default: on the straight the box is pushed at the cap, and `path_turn_rate`
    /// slows the bends. (0.3 before, with no bend limit; 0.35 without it made more
    /// first pushes overshoot their bend: `basepush eval --tasks 80 --seed 1`, 51
    /// single-push tasks against 64.)
    pub path_speed: f64,
    /// Acceleration and deceleration of the reference along the path, m/s². Default
    /// 0.25 (the base's 0.5 halved: the robot first closes the contact's slack).
    pub path_accel: f64,
    /// Largest yaw rate of the box the reference asks for, rad/s: along the path the
    /// reference's speed is at most `path_turn_rate / |κ|` at curvature κ, braking at
    /// `path_accel` ahead of a bend (see [`super::reference`]). Default 0.3: a box
    /// pushed round a bend faster than it turns leaves the path on the outside and
    /// ends beside the goal (`basepush eval --tasks 80 --seed 1` at `path_speed`
    /// 0.35 and `path_tangent` 1: 0.15 rad/s 66 single-push tasks, time to goal
    /// p50/p95 20.9/34.5 s; 0.25: 68, 19.3/32.0 s; 0.4: 55, 20.1/58.0 s; with
    /// `path_tangent` 1.6 on 200 tasks: 0.25 rad/s 18.8/24.8 s and time_ratio p50
    /// 1.89, 0.3 18.4/26.2 s and 1.83, 0.35 18.5/32.6 s and 1.80).
    pub path_turn_rate: f64,
    /// The bend limit never slows the reference below this speed, m/s (nor above
    /// `path_speed`). Default 0.05: near the goal a short path from a box a few
    /// centimetres off it is a tight S, and the bend limit alone held its reference at
    /// 1–2 cm/s, so that the push crawled and ran into the time limit
    /// (`basepush eval --tasks 200 --randomize`, riccati, task 99: six pushes, 90 s);
    /// at a few centimetres per second a bend is followed anyway. With 0.05
    /// (`basepush eval --tasks 200`, riccati): `--seed 1` time to goal p95 26.2 →
    /// 24.7 s, max 58.2 → 56.1 s; `--randomize` 199/200 → 200/200, p95 30.4 → 28.8 s;
    /// pushes max 5–6 → 4; the median unchanged. 0.03, 0.07 and 0.1 measured alike or
    /// worse (p95 25.5, 24.7 and 25.5 s on `--seed 1`). 0: the bend limit alone.
    pub path_min_speed: f64,
    /// Length of the path's end tangents as a multiple of the box's distance to the
    /// goal at the push's start (a goal on the box's line, on its heading, gives the
    /// straight segment whatever it is). Default 1.6: longer tangents keep the box on
    /// its start's and the goal's headings longer and put the turn between them in
    /// the middle, where the box has room to follow it (`basepush eval --tasks 200
    /// --seed 1`, riccati, `path_turn_rate` 0.3: time to goal p50/p95 18.7/33.1 s
    /// with 1 and 0.25 rad/s, 18.4/26.2 s with 1.6, single-push tasks 169 → 173,
    /// pushes p95 3 → 2; 0.7: 104 single-push tasks; 2.0: p50 19.8 s).
    pub path_tangent: f64,
    /// Weight on the box position error across the path (its contour error: the
    /// component normal to the reference's heading) along the horizon, 1/m². Default 4.
    pub w_pos: f64,
    /// Weight on the box position error along the path (its lag behind the node's
    /// reference point, the component along the reference's heading), 1/m². Default 4,
    /// as `w_pos` (an isotropic position weight). A lower lag weight lets a box that
    /// falls behind its speed profile in a curve stay behind on the path instead of
    /// cutting the curve's inside; measured on `basepush eval --tasks 200 --seed 1`
    /// (`--randomize`), w_lag 1 gave median 37.8 s (38.8 s) against 38.7 s (39.5 s), but
    /// 197/200 randomized successes against 200/200: the slower turning pushes that
    /// follow ran into the time limit.
    pub w_lag: f64,
    /// Weight on the box heading error along the horizon, 1/rad². Default 0.5, low
    /// against `w_pos`: a box that has fallen beside its path gets back onto it only by
    /// heading off the path's heading for a while (it cannot move sideways), and a
    /// heading weight above the position weight made it stay beside the path and end
    /// the push beside the goal (`basepush eval --tasks 60 --seed 1`, w_pos 2 / w_yaw
    /// 5 / 20 / 50: median 53.6 s, 3 pushes per task; 4 / 0.5 / 40 / 30: 43.1 s, 2).
    pub w_yaw: f64,
    /// Extra weight on the box position error at the horizon's end. Default 40.
    pub w_pos_terminal: f64,
    /// Extra weight on the box heading error at the horizon's end. Default 30: the
    /// heading at the path's end is the goal's, and the goal's 3° tolerance is what a
    /// push most often misses.
    pub w_yaw_terminal: f64,
    /// Weight on the box twist at the horizon's end (ask it to come to rest).
    pub w_twist_terminal: f64,
    /// Weight on the contact coordinate y_c (contact near the middle of the face), 1/m².
    pub w_yc: f64,
    /// Weight on φ = θ_r − θ_o.
    pub w_phi: f64,
    /// Weight on the robot's forward velocity (regularisation).
    pub w_v: f64,
    /// Weight on the robot's yaw rate (regularisation).
    pub w_omega: f64,
    /// Weight on a.
    pub w_a: f64,
    /// Weight on α.
    pub w_alpha: f64,
    /// Weight on the rate of a (a_k − a_{k−1}).
    pub w_da: f64,
    /// Weight on the rate of α.
    pub w_dalpha: f64,
    /// Linear (exact) penalty on the slacks of the soft constraints.
    pub rho_l1: f64,
    /// Quadratic penalty on the slacks (keeps the QP strictly convex in s).
    pub rho_l2: f64,

    /// Smallest forward velocity far from the goal, m/s (Eq. 1: v > 0).
    pub v_min: f64,
    /// Distance to the goal below which v_min is 0, m.
    pub d_stop: f64,
    /// Distance over which v_min fades from v_min to 0, m.
    pub d_fade: f64,
    /// Pushing speed cap, m/s.
    pub v_push_max: f64,
    /// |φ| bound, rad (< π/2, Eq. 1).
    pub phi_max: f64,
    /// a_max as a fraction of the box's friction deceleration μ g (Eq. 1); the base's
    /// own limit applies too, the smaller one wins.
    pub accel_friction_fraction: f64,
    /// Margin kept between the contact point and the face's ends, m.
    pub yc_margin: f64,
    /// Smallest push force the linearised λ ≥ λ_min rows ask for, N.
    pub lambda_min: f64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            horizon: 30,
            sqp_iterations: 2,
            qp_max_iter: 20,
            early_qp_tol_gap: 1e-2,
            early_qp_tol_feas: 1e-4,
            formulation: Formulation::MultipleShooting,
            qp_solver: QpSolver::Riccati,
            prediction_k: Some(15.0),
            prediction_substeps: None,
            prediction_friction: PredictionFriction::Gauss,
            prediction_patch: 3,
            path_speed: 0.35,
            path_accel: 0.25,
            path_turn_rate: 0.3,
            path_min_speed: 0.05,
            path_tangent: 1.6,
            w_pos: 4.0,
            w_lag: 4.0,
            w_yaw: 0.5,
            w_pos_terminal: 40.0,
            w_yaw_terminal: 30.0,
            w_twist_terminal: 2.0,
            w_yc: 0.5,
            w_phi: 0.05,
            w_v: 0.05,
            w_omega: 0.05,
            w_a: 0.05,
            w_alpha: 0.05,
            w_da: 0.5,
            w_dalpha: 0.5,
            rho_l1: 1000.0,
            rho_l2: 10.0,
            v_min: 0.03,
            d_stop: 0.02,
            d_fade: 0.25,
            v_push_max: 0.35,
            phi_max: 70f64.to_radians(),
            accel_friction_fraction: 0.5,
            yc_margin: 0.05,
            lambda_min: 0.0,
        }
    }
}

/// A node's pose weights: the position weight as lag and contour weights about the
/// reference's heading, W = w_lag t tᵀ + w_pos n nᵀ (t = (cos r_θ, sin r_θ),
/// n = (−sin r_θ, cos r_θ)), so that ½ (p − r)ᵀ W (p − r) = ½ (w_lag e_l² + w_pos e_c²),
/// and the heading weight. At the terminal node `w_pos_terminal` adds to both
/// (t tᵀ + n nᵀ = I: an isotropic extra weight) and `w_yaw_terminal` to the heading's.
pub struct NodeWeights {
    /// Weight along the reference's heading.
    pub lag: f64,
    /// Weight across it.
    pub contour: f64,
    /// cos r_θ, sin r_θ.
    pub t: [f64; 2],
    /// Heading weight.
    pub yaw: f64,
}

impl NodeWeights {
    /// The weights of node k (`terminal`: k = N) with pose reference `target`.
    pub fn new(cfg: &MpcConfig, terminal: bool, target: &Target) -> Self {
        let (wt, wy) = if terminal {
            (cfg.w_pos_terminal, cfg.w_yaw + cfg.w_yaw_terminal)
        } else {
            (0.0, cfg.w_yaw)
        };
        let (s, c) = target.theta.sin_cos();
        Self {
            lag: cfg.w_lag + wt,
            contour: cfg.w_pos + wt,
            t: [c, s],
            yaw: wy,
        }
    }

    /// The 2×2 position block W (row-major: xx, xy, yy).
    pub fn position(&self) -> [f64; 3] {
        let [c, s] = self.t;
        [
            self.lag * c * c + self.contour * s * s,
            (self.lag - self.contour) * c * s,
            self.lag * s * s + self.contour * c * c,
        ]
    }
}

/// The limits the OCP uses, resolved from the configuration, the box and the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OcpLimits {
    /// |a| bound, m/s².
    pub a_max: f64,
    /// |α| bound, rad/s².
    pub alpha_max: f64,
    /// |ω| bound, rad/s.
    pub omega_max: f64,
    /// Wheel rim speed bound r_w ω_wheel,max, m/s.
    pub wheel_speed: f64,
    /// Half the wheel separation, m.
    pub half_track: f64,
    /// |y_c| bound, m.
    pub yc_max: f64,
}

impl OcpLimits {
    /// Resolves the limits for a box of `width` (L_o of the pushed face) and friction
    /// deceleration `mu_g` (μ g).
    pub fn resolve(
        config: &MpcConfig,
        robot: &basepush_dynamics::RobotParams,
        width: f64,
        mu_g: f64,
    ) -> Self {
        Self {
            a_max: robot.a_max.min(config.accel_friction_fraction * mu_g),
            alpha_max: robot.alpha_max,
            omega_max: robot.omega_max,
            wheel_speed: robot.v_max,
            half_track: robot.wheel_separation / 2.0,
            yc_max: (width / 2.0 - config.yc_margin).max(0.01),
        }
    }
}

/// Where the box should go, in the MPC's (re-labelled) frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Target {
    /// Goal x of the box centroid, m.
    pub x: f64,
    /// Goal y, m.
    pub y: f64,
    /// Goal heading of the re-labelled box, rad (unwrapped by the MPC).
    pub theta: f64,
}

/// y_c = the robot centre's y in the box frame, and its gradient over the state.
pub fn contact_coordinate(x: &[f64]) -> (f64, [(usize, f64); 5]) {
    let (s, c) = x[ix::TO].sin_cos();
    let dx = x[ix::XR] - x[ix::XO];
    let dy = x[ix::YR] - x[ix::YO];
    let yc = -s * dx + c * dy;
    let grad = [
        (ix::XR, -s),
        (ix::YR, c),
        (ix::XO, s),
        (ix::YO, -c),
        (ix::TO, -c * dx - s * dy),
    ];
    (yc, grad)
}

/// v_min at a node with (linearisation) state `x`, `goal` the goal (heading unwrapped):
/// v_min faded by the box's distance to it, and 0 once the box has overshot (an
/// overshoot is not pushed further away).
///
/// Overshot means both: the goal is no longer ahead of the box, and the box is level
/// with or past it along the goal's approach line (the goal's normal line). A box
/// beside the goal, heading past it, has not overshot: releasing v_min there lets the
/// QP, linearised about a box at rest, settle on not pushing at all (a local minimum
/// at zero speed), and the push stalls (eval task 47 of seed 1, with the carrot
/// reference of before).
pub fn v_min_at(config: &MpcConfig, x: &[f64], goal: &Target) -> f64 {
    let dx = goal.x - x[ix::XO];
    let dy = goal.y - x[ix::YO];
    let (s, c) = x[ix::TO].sin_cos();
    let (sg, cg) = goal.theta.sin_cos();
    let ahead = dx * c + dy * s > 0.0;
    let passed = dx * cg + dy * sg <= 0.0;
    if !ahead && passed {
        return 0.0;
    }
    let f = ((dx.hypot(dy) - config.d_stop) / config.d_fade).clamp(0.0, 1.0);
    config.v_min * f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_coordinate_gradient_matches_finite_differences() {
        let x = [0.3, -0.2, 0.4, 0.2, 0.1, 0.9, 0.1, 0.7, 0.0, 0.0, 0.0];
        let (y0, g) = contact_coordinate(&x);
        for (i, gi) in g {
            let mut xp = x;
            let mut xm = x;
            xp[i] += 1e-6;
            xm[i] -= 1e-6;
            let fd = (contact_coordinate(&xp).0 - contact_coordinate(&xm).0) / 2e-6;
            assert!((fd - gi).abs() < 1e-8, "{i}: {fd} vs {gi}");
        }
        // a robot straight behind the box's −x face has y_c = 0
        let th: f64 = 0.7;
        let x2 = [
            1.0 - 0.5 * th.cos(),
            2.0 - 0.5 * th.sin(),
            th,
            0.0,
            0.0,
            1.0,
            2.0,
            th,
            0.0,
            0.0,
            0.0,
        ];
        assert!(contact_coordinate(&x2).0.abs() < 1e-12);
        assert!(y0.is_finite());
    }

    /// ½ (p − r)ᵀ W (p − r) for the weights of `w`.
    fn quadratic(w: &NodeWeights, e: [f64; 2]) -> f64 {
        let [xx, xy, yy] = w.position();
        0.5 * (xx * e[0] * e[0] + 2.0 * xy * e[0] * e[1] + yy * e[1] * e[1])
    }

    #[test]
    fn the_position_weight_splits_into_lag_along_and_contour_across_the_heading() {
        let c = MpcConfig {
            w_pos: 4.0,
            w_lag: 1.0,
            ..MpcConfig::default()
        };
        for theta in [0.0, 0.4, -2.0, 3.0] {
            let t = Target {
                x: 0.5,
                y: -0.2,
                theta,
            };
            let w = NodeWeights::new(&c, false, &t);
            let (s, co) = theta.sin_cos();
            // 0.1 m behind the reference along its heading, 0.03 m to its left
            let e = [-0.1 * co - 0.03 * s, -0.1 * s + 0.03 * co];
            let want = 0.5 * (1.0 * 0.1 * 0.1 + 4.0 * 0.03 * 0.03);
            assert!((quadratic(&w, e) - want).abs() < 1e-15, "θ = {theta}");
            // the terminal weight adds isotropically
            let wn = NodeWeights::new(&c, true, &t);
            let iso = 0.5 * c.w_pos_terminal * (e[0] * e[0] + e[1] * e[1]);
            assert!(
                (quadratic(&wn, e) - want - iso).abs() < 1e-13,
                "θ = {theta}"
            );
            assert_eq!(wn.yaw, c.w_yaw + c.w_yaw_terminal);
        }
        // equal weights: the isotropic w_pos |p − r|² whatever the heading
        let iso = MpcConfig { w_lag: 4.0, ..c };
        let w = NodeWeights::new(
            &iso,
            false,
            &Target {
                x: 0.0,
                y: 0.0,
                theta: 1.1,
            },
        );
        let [xx, xy, yy] = w.position();
        assert!((xx - 4.0).abs() < 1e-14 && xy.abs() < 1e-14 && (yy - 4.0).abs() < 1e-14);
    }

    #[test]
    fn v_min_fades_to_zero_near_the_goal_and_behind_it() {
        let c = MpcConfig::default();
        let at = |d: f64| {
            let t = Target {
                x: d,
                y: 0.0,
                theta: 0.0,
            };
            v_min_at(&c, &[0.0; 11], &t)
        };
        assert_eq!(at(10.0), c.v_min);
        assert_eq!(at(c.d_stop), 0.0);
        assert_eq!(at(-1.0), 0.0, "goal behind the box");
        let mid = at(c.d_stop + c.d_fade / 2.0);
        assert!((mid - c.v_min / 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_box_beside_the_goal_has_not_overshot_one_past_its_line_has() {
        let c = MpcConfig::default();
        // the goal 1 m ahead-left of a box heading along +x, approached along +y: the
        // box is beside the goal's line, not past it
        let goal = Target {
            x: 1.0,
            y: 1.0,
            theta: std::f64::consts::FRAC_PI_2,
        };
        assert_eq!(v_min_at(&c, &[0.0; 11], &goal), c.v_min);
        // heading away from a goal it has not reached along the goal's line: beside
        let mut away = [0.0; 11];
        away[ix::TO] = std::f64::consts::PI;
        assert_eq!(v_min_at(&c, &away, &goal), c.v_min);
        // past the goal along its approach line, heading along it: overshoot
        let mut past = [0.0; 11];
        past[ix::XO] = 1.0;
        past[ix::YO] = 1.3;
        past[ix::TO] = goal.theta;
        assert_eq!(v_min_at(&c, &past, &goal), 0.0);
    }
}
