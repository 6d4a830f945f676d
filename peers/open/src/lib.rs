//! The OpEn peer of the basepush MPC: the optimal control problem of
//! `basepush_daemon::mpc::ocp` solved by `optimization_engine` 0.12 (PANOC inside an
//! augmented-Lagrangian loop), for `basepush bench peers`.
//!
//! # Formulation (OpEn's own recommended one for MPC: single shooting)
//!
//! Decision vector z = [u_0 … u_{N−1}, s_1 … s_N] ∈ ℝ^{3N}. The states are not variables:
//! x_{k+1} = f(x_k, u_k) is the prediction model itself (`PredictionModel::step`, the
//! same Rust code as our MPC, so the model is identical by construction, and the test
//! checks it). The set U (projected on by PANOC) holds the hard input bounds
//! |a| ≤ a_max, |α| ≤ α_max and s ≥ 0. Every soft row of [`ocp`](basepush_daemon::mpc::ocp)
//! is an ALM constraint F₁(z) ∈ C, C = {y ≤ 0}, written exactly (not linearised):
//!
//! ```text
//!   v_min,k − v_k − s_k,  ±φ_k − φ_max − s_k,  ±ω_k − ω_max − s_k,
//!   ±(v_k ± ω_k b/2) − r_w ω_wheel − s_k,  ±y_c,k − y_max − s_k,  v_k − v_push − s_k,
//!   λ_min − λ_{k−1,j} − s_k   (j over the sub-step grid of interval k − 1)
//! ```
//!
//! The cost f(z) is the OCP's cost (Gauss–Newton residuals, L1 + L2 slack penalty)
//! with the exact nonlinear y_c. Gradients are exact: one linearised rollout
//! (`PredictionModel::linearise`: Jacobians and push-force gradients) and one adjoint
//! sweep p_k = ∂Φ/∂x_k + A_kᵀ p_{k+1}, ∇_{u_k} = ∂Φ/∂u_k + B_kᵀ p_{k+1}, for the cost
//! and for every JF₁(z)ᵀ d OpEn asks for.

use std::cell::RefCell;
use std::time::Instant;

use basepush_daemon::mpc::MpcRequest;
use basepush_daemon::mpc::ocp::{self, MpcConfig, NodeWeights, OcpLimits, contact_coordinate, ix};
use basepush_daemon::mpc::reference::References;
use basepush_dynamics::prediction::{Input, Linearisation, NU, NX, PredictionModel, State};
use optimization_engine::alm::{AlmCache, AlmOptimizer, AlmProblem};
use optimization_engine::constraints::Rectangle;
use optimization_engine::core::ExitStatus;
use optimization_engine::core::panoc::PANOCCache;
use optimization_engine::{FunctionCallResult, SolverError};

/// Soft rows per node besides the push-force samples.
pub const SOFT_ROWS: usize = 12;

/// One OCP instance: everything that changes from solve to solve, preprocessed exactly
/// as `Mpc::solve` does (heading unwrapped, the path references, v_min per node from
/// the linearisation trajectory of the warm start).
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// The measured state.
    pub x0: State,
    /// The cost's pose references of nodes 0 … N and the goal, headings unwrapped
    /// near x0's.
    pub refs: References,
    /// The input applied last cycle.
    pub u_prev: Input,
    /// v_min at nodes 1..=N.
    pub v_min: Vec<f64>,
    /// The resolved limits.
    pub limits: OcpLimits,
}

impl Instance {
    /// Builds the instance of `req` (its state, goal, path start and last input) from
    /// the warm start `u_guess` (length N; its rollout fixes v_min,k as our MPC's first
    /// SQP iteration does).
    pub fn new(
        cfg: &MpcConfig,
        model: &PredictionModel,
        limits: OcpLimits,
        req: &MpcRequest,
        u_guess: &[Input],
    ) -> Self {
        let (x0, u_prev) = (&req.x0, &req.u_prev);
        let mut t = req.target;
        t.theta = x0[ix::TO] + basepush_dynamics::wrap_angle(t.theta - x0[ix::TO]);
        let mut refs = References::new(u_guess.len());
        refs.fill(cfg, &t, req.path_start, x0, model.config().dt);
        refs.yc = req.yc_ref;
        let mut x = *x0;
        let mut v_min = Vec::with_capacity(u_guess.len());
        for u in u_guess {
            x = model.step(&x, u);
            v_min.push(ocp::v_min_at(cfg, x.as_slice(), &refs.goal));
        }
        Self {
            x0: *x0,
            refs,
            u_prev: *u_prev,
            v_min,
            limits,
        }
    }
}

/// The OCP's cost at the states x_1..x_N, inputs and slacks (what every peer minimises).
pub fn cost(cfg: &MpcConfig, inst: &Instance, xs: &[State], us: &[Input], s: &[f64]) -> f64 {
    let n = us.len();
    let mut j = 0.0;
    for (k, x) in xs.iter().enumerate() {
        let t = inst.refs.at(k + 1);
        let terminal = k + 1 == n;
        let w = NodeWeights::new(cfg, terminal, t);
        let (yc, _) = contact_coordinate(x.as_slice());
        let phi = x[ix::TR] - x[ix::TO];
        j += position_cost(&w, t, [x[ix::XO], x[ix::YO]]).0;
        j += 0.5
            * (w.yaw * (x[ix::TO] - t.theta).powi(2)
                + cfg.w_yc * (yc - inst.refs.yc).powi(2)
                + cfg.w_phi * phi * phi
                + cfg.w_v * x[ix::V] * x[ix::V]
                + cfg.w_omega * x[ix::W] * x[ix::W]);
        if terminal {
            j += 0.5
                * cfg.w_twist_terminal
                * (x[ix::VXO].powi(2) + x[ix::VYO].powi(2) + x[ix::WO].powi(2));
        }
    }
    let mut prev = inst.u_prev;
    for u in us {
        j += 0.5
            * (cfg.w_a * u[0] * u[0]
                + cfg.w_alpha * u[1] * u[1]
                + cfg.w_da * (u[0] - prev[0]).powi(2)
                + cfg.w_dalpha * (u[1] - prev[1]).powi(2));
        prev = *u;
    }
    for &sk in s {
        j += cfg.rho_l1 * sk + 0.5 * cfg.rho_l2 * sk * sk;
    }
    j
}

/// ½ (p − r)ᵀ W (p − r) of the box position `p` at reference `t` (the OCP's lag and
/// contour terms) and its gradient W (p − r).
fn position_cost(w: &NodeWeights, t: &ocp::Target, p: [f64; 2]) -> (f64, [f64; 2]) {
    let [wxx, wxy, wyy] = w.position();
    let (ex, ey) = (p[0] - t.x, p[1] - t.y);
    let g = [wxx * ex + wxy * ey, wxy * ex + wyy * ey];
    (0.5 * (ex * g[0] + ey * g[1]), g)
}

/// The soft rows of node k (state x_k, slack s_k, push forces λ of interval k − 1),
/// each ≤ 0 when satisfied; `out` has `SOFT_ROWS + lambdas.len()` entries.
pub fn node_rows(
    cfg: &MpcConfig,
    lim: &OcpLimits,
    v_min: f64,
    x: &State,
    s: f64,
    lambdas: &[f64],
    out: &mut [f64],
) {
    let (v, w) = (x[ix::V], x[ix::W]);
    let phi = x[ix::TR] - x[ix::TO];
    let h = lim.half_track;
    let (yc, _) = contact_coordinate(x.as_slice());
    let rows = [
        v_min - v,
        phi - cfg.phi_max,
        -phi - cfg.phi_max,
        w - lim.omega_max,
        -w - lim.omega_max,
        v + h * w - lim.wheel_speed,
        -v - h * w - lim.wheel_speed,
        v - h * w - lim.wheel_speed,
        -v + h * w - lim.wheel_speed,
        yc - lim.yc_max,
        -yc - lim.yc_max,
        v - cfg.v_push_max,
    ];
    for (o, r) in out.iter_mut().zip(rows) {
        *o = r - s;
    }
    for (o, l) in out[SOFT_ROWS..].iter_mut().zip(lambdas) {
        *o = cfg.lambda_min - l - s;
    }
}

/// ∂(Σ_r d_r row_r)/∂x_k of [`node_rows`] (the slack and λ parts are handled apart).
fn node_rows_dx(lim: &OcpLimits, x: &State, d: &[f64], gx: &mut State) {
    let h = lim.half_track;
    gx[ix::V] += -d[0] + d[5] - d[6] + d[7] - d[8] + d[11];
    gx[ix::TR] += d[1] - d[2];
    gx[ix::TO] += -d[1] + d[2];
    gx[ix::W] += d[3] - d[4] + h * (d[5] - d[6] - d[7] + d[8]);
    let (_, g) = contact_coordinate(x.as_slice());
    for (i, gi) in g {
        gx[i] += (d[9] - d[10]) * gi;
    }
}

/// The rollout of one z with everything the gradients need.
#[derive(Debug)]
struct Rollout {
    z: Vec<f64>,
    valid: bool,
    xs: Vec<State>,
    lin: Vec<Linearisation>,
}

/// The problem as OpEn sees it, with a linearisation cache shared by the cost, the
/// gradient and JF₁ᵀ calls at the same z.
struct Oracle<'a> {
    cfg: &'a MpcConfig,
    model: &'a PredictionModel,
    inst: &'a Instance,
    n: usize,
    n_lambda: usize,
    cache: RefCell<Rollout>,
}

impl Oracle<'_> {
    fn split(&self, z: &[f64]) -> (Vec<Input>, Vec<f64>) {
        let us = (0..self.n)
            .map(|k| Input::new(z[2 * k], z[2 * k + 1]))
            .collect();
        (us, z[2 * self.n..].to_vec())
    }

    fn states(&self, us: &[Input]) -> Vec<State> {
        let mut x = self.inst.x0;
        us.iter()
            .map(|u| {
                x = self.model.step(&x, u);
                x
            })
            .collect()
    }

    fn linearise(&self, z: &[f64]) {
        let mut c = self.cache.borrow_mut();
        if c.valid && c.z == z {
            return;
        }
        let (us, _) = self.split(z);
        let mut x = self.inst.x0;
        let r = &mut *c;
        for ((u, lin), xk) in us.iter().zip(r.lin.iter_mut()).zip(r.xs.iter_mut()) {
            self.model.linearise(&x, u, lin);
            x = lin.x_next;
            *xk = x;
        }
        c.z.clear();
        c.z.extend_from_slice(z);
        c.valid = true;
    }

    fn f(&self, z: &[f64], out: &mut f64) -> FunctionCallResult {
        let (us, s) = self.split(z);
        let xs = self.states(&us);
        *out = cost(self.cfg, self.inst, &xs, &us, &s);
        finite(*out)
    }

    fn f1(&self, z: &[f64], out: &mut [f64]) -> FunctionCallResult {
        let (us, s) = self.split(z);
        let rows = SOFT_ROWS + self.n_lambda;
        let mut x = self.inst.x0;
        let mut lam = vec![0.0; self.n_lambda];
        for k in 0..self.n {
            self.model.push_forces(&x, &us[k], &mut lam);
            x = self.model.step(&x, &us[k]);
            let o = &mut out[k * rows..(k + 1) * rows];
            node_rows(
                self.cfg,
                &self.inst.limits,
                self.inst.v_min[k],
                &x,
                s[k],
                &lam,
                o,
            );
        }
        if out.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolverError::NotFiniteComputation("F1"))
        }
    }

    /// Adjoint sweep: given ∂Φ/∂x_k (k = 1..N, in `gx[k-1]`) and direct ∂Φ/∂u_k in `gu`,
    /// accumulates the total ∂Φ/∂u into `gu`.
    fn adjoint(&self, c: &Rollout, gx: &[State], gu: &mut [Input]) {
        let mut p = State::zeros();
        for k in (0..self.n).rev() {
            p += gx[k];
            gu[k] += c.lin[k].b.transpose() * p;
            p = c.lin[k].a.transpose() * p;
        }
    }

    fn df(&self, z: &[f64], grad: &mut [f64]) -> FunctionCallResult {
        self.linearise(z);
        let c = self.cache.borrow();
        let (us, s) = self.split(z);
        let cfg = self.cfg;
        let mut gx = vec![State::zeros(); self.n];
        for (k, x) in c.xs.iter().enumerate() {
            let t = self.inst.refs.at(k + 1);
            let terminal = k + 1 == self.n;
            let w = NodeWeights::new(cfg, terminal, t);
            let g = &mut gx[k];
            let (_, gp) = position_cost(&w, t, [x[ix::XO], x[ix::YO]]);
            g[ix::XO] += gp[0];
            g[ix::YO] += gp[1];
            g[ix::TO] += w.yaw * (x[ix::TO] - t.theta);
            let (yc, gyc) = contact_coordinate(x.as_slice());
            for (i, gi) in gyc {
                g[i] += cfg.w_yc * (yc - self.inst.refs.yc) * gi;
            }
            let phi = x[ix::TR] - x[ix::TO];
            g[ix::TR] += cfg.w_phi * phi;
            g[ix::TO] -= cfg.w_phi * phi;
            g[ix::V] += cfg.w_v * x[ix::V];
            g[ix::W] += cfg.w_omega * x[ix::W];
            if terminal {
                for i in [ix::VXO, ix::VYO, ix::WO] {
                    g[i] += cfg.w_twist_terminal * x[i];
                }
            }
        }
        let mut gu = vec![Input::zeros(); self.n];
        let mut prev = self.inst.u_prev;
        for k in 0..self.n {
            let u = us[k];
            gu[k][0] += cfg.w_a * u[0] + cfg.w_da * (u[0] - prev[0]);
            gu[k][1] += cfg.w_alpha * u[1] + cfg.w_dalpha * (u[1] - prev[1]);
            if k > 0 {
                gu[k - 1][0] -= cfg.w_da * (u[0] - prev[0]);
                gu[k - 1][1] -= cfg.w_dalpha * (u[1] - prev[1]);
            }
            prev = u;
        }
        self.adjoint(&c, &gx, &mut gu);
        for k in 0..self.n {
            grad[2 * k] = gu[k][0];
            grad[2 * k + 1] = gu[k][1];
            grad[2 * self.n + k] = cfg.rho_l1 + cfg.rho_l2 * s[k];
        }
        finite_all(grad)
    }

    fn jf1t(&self, z: &[f64], d: &[f64], out: &mut [f64]) -> FunctionCallResult {
        self.linearise(z);
        let c = self.cache.borrow();
        let rows = SOFT_ROWS + self.n_lambda;
        let mut gx = vec![State::zeros(); self.n];
        let mut gu = vec![Input::zeros(); self.n];
        for k in 0..self.n {
            let dk = &d[k * rows..(k + 1) * rows];
            node_rows_dx(&self.inst.limits, &c.xs[k], dk, &mut gx[k]);
            // λ rows of node k + 1 depend on (x_k, u_k), the start of interval k
            let lin = &c.lin[k];
            for j in 0..self.n_lambda.min(lin.points) {
                let dj = -dk[SOFT_ROWS + j];
                let g = &lin.lambda_grad[j];
                if k >= 1 {
                    for i in 0..NX {
                        gx[k - 1][i] += dj * g[i];
                    }
                }
                for l in 0..NU {
                    gu[k][l] += dj * g[NX + l];
                }
            }
            out[2 * self.n + k] = -dk.iter().sum::<f64>();
        }
        self.adjoint(&c, &gx, &mut gu);
        for k in 0..self.n {
            out[2 * k] = gu[k][0];
            out[2 * k + 1] = gu[k][1];
        }
        finite_all(out)
    }
}

fn finite(v: f64) -> FunctionCallResult {
    if v.is_finite() {
        Ok(())
    } else {
        Err(SolverError::NotFiniteComputation("cost"))
    }
}

fn finite_all(v: &[f64]) -> FunctionCallResult {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SolverError::NotFiniteComputation("gradient"))
    }
}

/// OpEn's settings for this peer (see `peers/README.md` for the choice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenSettings {
    /// PANOC tolerance on the fixed-point residual.
    pub tolerance: f64,
    /// ALM tolerance on the constraint violation (delta).
    pub delta_tolerance: f64,
    /// L-BFGS memory.
    pub lbfgs_memory: usize,
    /// ALM outer iterations.
    pub max_outer: usize,
    /// PANOC iterations per outer iteration.
    pub max_inner: usize,
    /// Initial penalty c₀.
    pub initial_penalty: f64,
    /// Penalty update factor.
    pub penalty_factor: f64,
}

impl Default for OpenSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-4,
            delta_tolerance: 1e-3,
            lbfgs_memory: 10,
            max_outer: 20,
            max_inner: 500,
            initial_penalty: 10.0,
            penalty_factor: 5.0,
        }
    }
}

/// One peer solve.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenResult {
    /// The optimal inputs u_0..u_{N−1}.
    pub inputs: Vec<Input>,
    /// The slacks s_1..s_N.
    pub slacks: Vec<f64>,
    /// OCP cost at the solution.
    pub cost: f64,
    /// Whether OpEn reported convergence.
    pub converged: bool,
    /// PANOC iterations, summed over the outer loop.
    pub inner_iterations: usize,
    /// ALM outer iterations.
    pub outer_iterations: usize,
    /// Wall time of the solve, ns (OpEn's own solve, no set-up of the instance).
    pub solve_ns: u64,
}

/// Why the peer could not solve.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// OpEn returned an error.
    #[error("OpEn: {0:?}")]
    Solver(SolverError),
    /// A warm start of the wrong length.
    #[error("warm start has {got} inputs, the horizon is {want}")]
    WarmStart {
        /// Given.
        got: usize,
        /// Expected.
        want: usize,
    },
}

/// The OpEn peer: caches kept across solves, warm-started from the shifted previous
/// solution and multipliers.
pub struct OpenPeer {
    cfg: MpcConfig,
    model: PredictionModel,
    settings: OpenSettings,
    n: usize,
    n_lambda: usize,
    cache: AlmCache,
    y: Vec<f64>,
}

impl std::fmt::Debug for OpenPeer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenPeer")
            .field("n", &self.n)
            .field("settings", &self.settings)
            .finish()
    }
}

impl OpenPeer {
    /// A peer for horizon `cfg.horizon` on `model`.
    pub fn new(cfg: MpcConfig, model: PredictionModel, settings: OpenSettings) -> Self {
        let n = cfg.horizon;
        let n_lambda = model.push_force_points();
        let n1 = n * (SOFT_ROWS + n_lambda);
        let panoc = PANOCCache::new(3 * n, settings.tolerance, settings.lbfgs_memory);
        Self {
            cfg,
            model,
            settings,
            n,
            n_lambda,
            cache: AlmCache::new(panoc, n1, 0),
            y: vec![0.0; n1],
        }
    }

    /// The number of ALM constraints n₁.
    pub fn n1(&self) -> usize {
        self.y.len()
    }

    /// The peer's f(x, u): the model it rolls out (the test compares it with ours).
    pub fn model(&self) -> &PredictionModel {
        &self.model
    }

    /// Forgets the multipliers (start of a new task).
    pub fn reset(&mut self) {
        self.y.iter_mut().for_each(|y| *y = 0.0);
    }

    /// Solves `inst` from the warm start `warm` (N inputs; slacks start at 0).
    pub fn solve(&mut self, inst: &Instance, warm: &[Input]) -> Result<OpenResult, OpenError> {
        if warm.len() != self.n {
            return Err(OpenError::WarmStart {
                got: warm.len(),
                want: self.n,
            });
        }
        let n = self.n;
        let lim = inst.limits;
        let mut lo = vec![0.0; 3 * n];
        let mut hi = vec![f64::INFINITY; 3 * n];
        for k in 0..n {
            lo[2 * k] = -lim.a_max;
            hi[2 * k] = lim.a_max;
            lo[2 * k + 1] = -lim.alpha_max;
            hi[2 * k + 1] = lim.alpha_max;
        }
        let zero = vec![0.0; self.n1()];
        let y_hi = vec![1e12; self.n1()];
        let mut z = vec![0.0; 3 * n];
        for k in 0..n {
            z[2 * k] = warm[k][0].clamp(-lim.a_max, lim.a_max);
            z[2 * k + 1] = warm[k][1].clamp(-lim.alpha_max, lim.alpha_max);
        }
        let oracle = Oracle {
            cfg: &self.cfg,
            model: &self.model,
            inst,
            n,
            n_lambda: self.n_lambda,
            cache: RefCell::new(Rollout {
                z: Vec::with_capacity(3 * n),
                valid: false,
                xs: vec![State::zeros(); n],
                lin: vec![Linearisation::default(); n],
            }),
        };
        let t0 = Instant::now();
        let status = {
            let factory = optimization_engine::alm::AlmFactory::new(
                |u: &[f64], c: &mut f64| oracle.f(u, c),
                |u: &[f64], g: &mut [f64]| oracle.df(u, g),
                Some(|u: &[f64], o: &mut [f64]| oracle.f1(u, o)),
                Some(|u: &[f64], d: &[f64], o: &mut [f64]| oracle.jf1t(u, d, o)),
                optimization_engine::alm::NO_MAPPING,
                optimization_engine::alm::NO_JACOBIAN_MAPPING,
                Some(Rectangle::new(None, Some(&zero))),
                0,
            );
            let problem = AlmProblem::new(
                Rectangle::new(Some(&lo), Some(&hi)),
                Some(Rectangle::new(None, Some(&zero))),
                Some(Rectangle::new(Some(&zero), Some(&y_hi))),
                |u: &[f64], xi: &[f64], c: &mut f64| factory.psi(u, xi, c),
                |u: &[f64], xi: &[f64], g: &mut [f64]| factory.d_psi(u, xi, g),
                Some(|u: &[f64], o: &mut [f64]| oracle.f1(u, o)),
                optimization_engine::alm::NO_MAPPING,
                self.y.len(),
                0,
            );
            self.cache.reset();
            let s = &self.settings;
            let mut opt = AlmOptimizer::new(&mut self.cache, problem)
                .with_delta_tolerance(s.delta_tolerance)
                .with_epsilon_tolerance(s.tolerance)
                .with_max_outer_iterations(s.max_outer)
                .with_max_inner_iterations(s.max_inner)
                .with_initial_penalty(s.initial_penalty)
                .with_penalty_update_factor(s.penalty_factor)
                .with_initial_lagrange_multipliers(&self.y);
            opt.solve(&mut z).map_err(OpenError::Solver)?
        };
        let solve_ns = t0.elapsed().as_nanos() as u64;
        if let Some(y) = status.lagrange_multipliers() {
            self.y.copy_from_slice(y);
        }
        let (inputs, slacks) = oracle.split(&z);
        let xs = oracle.states(&inputs);
        Ok(OpenResult {
            cost: cost(&self.cfg, inst, &xs, &inputs, &slacks),
            inputs,
            slacks,
            converged: status.exit_status() == ExitStatus::Converged,
            inner_iterations: status.num_inner_iterations(),
            outer_iterations: status.num_outer_iterations(),
            solve_ns,
        })
    }
}

#[cfg(test)]
mod tests;
