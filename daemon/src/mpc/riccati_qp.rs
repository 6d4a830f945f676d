//! The MPC's QP (see [`super::ocp`], the same problem as [`super::sparse`]) in the
//! stage form of [`super::riccati`], solved by its Riccati interior-point method.
//!
//! # Stage form
//!
//! The multiple-shooting QP couples neighbouring stages in two places: the input-rate
//! cost ½ w_da (a_k − a_{k−1})², and the push-force rows of interval k, which act on
//! x_k, u_k and the slack s_{k+1} of node k + 1. Both become stage-local by carrying
//! the previous input and the slacks in the state, and the slacks as inputs:
//!
//! ```text
//!   x̃_k = [x_k (11), u_{k−1} (2), s_k (NS)],   ũ_k = [u_k (2), σ_k (NS)],   s_{k+1} = σ_k
//!   x̃_{k+1} = [A_k x_k + B_k u_k + c_k;  u_k;  σ_k],   c_k = f̄_k − A_k x̄_k − B_k ū_k
//!   x̃_0 = [x_0, u_prev, 0] (fixed)
//! ```
//!
//! Stage k's cost is node k's state cost on x_k (k ≥ 1), the rate terms on
//! (u_{k−1}, u_k) through S_k, the input weights, and the slack's ½ ρ₂ σ² + ρ₁ σ on σ_k;
//! its rows are node k's soft rows on x̃_k (k ≥ 1: they read s_k from the state) and the
//! push-force rows of interval k on (x_k, u_k, σ_k) (k < N). The bounds are the hard
//! input bounds and σ ≥ 0: the "s ≥ 0" row of the multiple-shooting QP becomes a bound.
//! The objective differs from the multiple-shooting one by the constant
//! ½ (w_da a_prev² + w_dα α_prev²), which is subtracted from the reported cost.
//!
//! NS, the number of slack variables per node, is a const parameter of the layout; with
//! the OCP of today every soft row uses slack 0 ([`slack_of_row`]).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clarabel::solver::SolverStatus;
use nalgebra::SVector;

use super::clarabel_qp::QpTiming;
use super::linearisation::{Input, NU, NX};
use super::ocp::{MpcConfig, QpTolerances, contact_coordinate, ix, v_min_at};
use super::riccati::{Problem, Settings, SolveError, Solver, Status};
use super::sparse::{QpData, node_gradient, node_hessian};
use super::{MpcError, QpOutcome};

/// Slack variables per node.
pub const NS: usize = 1;
/// Stage state dimension: x, the previous input, the slacks.
pub const NXA: usize = NX + NU + NS;
/// Stage input dimension: u and the slacks of the next node.
pub const NUA: usize = NU + NS;
/// Soft rows per node besides the push-force samples (the multiple-shooting QP's 13
/// less its s ≥ 0 row, a bound here).
const NODE_ROWS: usize = 12;
/// Index of u_{k−1} in x̃.
const UP: usize = NX;
/// Index of the slacks in x̃, and of σ in ũ.
const SX: usize = NX + NU;
const SU: usize = NU;

/// The robot's states x_r … ω, the first of x̃: their dynamics do not depend on the
/// box's (A_k[..NR, NR..NX] = 0), which the solver's factorisation exploits.
const NR: usize = 5;

/// The stage-form QP's data: x̃ of which the first NX states are propagated.
pub type StageProblem = Problem<NXA, NUA, NX>;

/// Which slack a soft row of a node uses (rows 0..12: the node rows in the order of
/// [`fill`]; 12..: the push-force rows).
pub const fn slack_of_row(_row: usize) -> usize {
    0
}

/// The stage-form QP and its solver.
#[derive(Debug, Clone)]
pub struct RiccatiQp {
    cfg: MpcConfig,
    n: usize,
    n_lambda: usize,
    p: StageProblem,
    solver: Solver<NXA, NUA, NX, NR>,
    u_init: Vec<SVector<f64, NUA>>,
    deadline: Arc<AtomicU64>,
    epoch: Instant,
    timing: QpTiming,
    /// The tolerances of a last QP (the settings') and of an early one (`cfg`'s).
    tol_last: QpTolerances,
    tol_early: QpTolerances,
}

/// The interior-point settings for the MPC's QPs: the Clarabel backend's tolerances,
/// multipliers that start at 0.3 ρ₁, and warm starts from the last QP.
///
/// Why that start: the multipliers of active soft rows and of the slacks' σ ≥ 0 bounds
/// are of the order of the exact penalty ρ₁ at the optimum (stationarity in σ reads
/// ρ₁ + ρ₂ σ = λ_σ + Σ λ_rows). Started at 1 they have three orders of magnitude to
/// climb, and the first half of the iterations took steps of a few percent:
/// `basepush bench mpc --qp riccati --episodes 1` measured 16.5 iterations per QP at
/// p50 with λ₀ = 1, 8 at λ₀ = 100, 7 at 300 (0.3 ρ₁) and 1000, 9 at 3000.
///
/// The warm start (see [`super::riccati`]) took that to 3 iterations per QP at p50 and
/// 8.5 at p99 (`--episodes 3`, all floors 3e-3 and multipliers ≥ 3e-3 λ₀). Those
/// multiplier floors lifted the gap of every inactive row; floors of the product
/// instead (`warm_mu` 1e-4, bound slacks ≥ `warm_bound_floor` 1e-5), with the restart
/// from the cautious floors when the first step is short (`warm_restart_step` 0.2),
/// took it to 1.5 per QP at p50 and 9.5 at p99 (iterations per step: 3 and 19, from 6
/// and 17; in total over the 551 steps 2,129 from 3,660). Without the restart the p99
/// was 15 per QP; the p99 comes from stretches where v ≤ v_push_max holds at 25 of
/// the 30 nodes, which take 8–11 iterations per QP from any start, cold included.
pub fn settings(cfg: &MpcConfig) -> Settings {
    Settings {
        max_iter: cfg.qp_max_iter,
        tol_feas: QpTolerances::LAST.feas,
        tol_gap_abs: QpTolerances::LAST.gap_abs,
        tol_gap_rel: QpTolerances::LAST.gap_rel,
        lambda0: (0.3 * cfg.rho_l1).max(1.0),
        warm_start: true,
        ..Settings::default()
    }
}

impl RiccatiQp {
    /// Sizes the QP for the horizon and push-force samples of `d` (the data are not
    /// kept: every solve refills them).
    pub fn new(cfg: &MpcConfig, d: &QpData<'_>, deadline: Arc<AtomicU64>, epoch: Instant) -> Self {
        Self::with_settings(cfg, d, settings(cfg), deadline, epoch)
    }

    /// [`Self::new`] with other settings (tests: tight tolerances).
    pub fn with_settings(
        cfg: &MpcConfig,
        d: &QpData<'_>,
        settings: Settings,
        deadline: Arc<AtomicU64>,
        epoch: Instant,
    ) -> Self {
        let n = d.lin.n;
        let nl = d.lin.n_lambda;
        let rows: Vec<usize> = (0..=n)
            .map(|k| {
                let node = if k >= 1 { NODE_ROWS } else { 0 };
                let lam = if k < n { nl } else { 0 };
                node + lam
            })
            .collect();
        let p = Problem::new(&rows);
        let tol_last = QpTolerances {
            gap_abs: settings.tol_gap_abs,
            gap_rel: settings.tol_gap_rel,
            feas: settings.tol_feas,
        };
        let solver = Solver::decoupled(&p, settings);
        Self {
            cfg: cfg.clone(),
            n,
            n_lambda: nl,
            p,
            solver,
            u_init: vec![SVector::zeros(); n],
            deadline,
            epoch,
            timing: QpTiming::default(),
            tol_last,
            tol_early: cfg.early_qp_tolerances(),
        }
    }

    /// Variables (x_1 … x_N, u, slacks) and constraint rows (dynamics, soft rows, bound
    /// sides), counted as in the multiple-shooting QP.
    pub fn size(&self) -> (usize, usize) {
        let vars = self.n * (NX + NU + NS);
        let rows = self.n * NX + self.p.d.len() + self.n * (2 * NU + NS);
        (vars, rows)
    }

    /// Where the solves' time went since start-up (`clarabel_ns`: the Riccati solver's
    /// own time; no factor/solve split).
    pub fn timing(&self) -> QpTiming {
        self.timing
    }

    /// The stage-form problem of the last refill, its rows scaled to unit ∞-norm
    /// ([`Problem::scale_rows`]).
    pub fn problem(&self) -> &StageProblem {
        &self.p
    }

    /// The next solve starts from the template's multipliers
    /// ([`RiccatiQp::keep_template`]), or cold without one; never from the last
    /// solve's.
    pub fn reset(&mut self) {
        self.solver.start_from_template();
    }

    /// The next solve starts cold (no warm start from the last one, no template).
    pub fn reset_cold(&mut self) {
        self.solver.forget_warm_start();
    }

    /// Keeps the last solve's multipliers as the template a [`RiccatiQp::reset`]
    /// restores.
    pub fn keep_template(&mut self) {
        self.solver.keep_template();
    }

    /// Refills the QP for `d` and solves it; the inputs land in `u_out`.
    pub fn solve(&mut self, d: &QpData<'_>, u_out: &mut [Input]) -> Result<QpOutcome, MpcError> {
        let t0 = Instant::now();
        fill(&mut self.p, &self.cfg, d, self.n_lambda);
        // unit rows: see `Problem::scale_rows`
        self.p.scale_rows();
        for (k, w) in self.u_init.iter_mut().enumerate() {
            let u = d.lin.u[k];
            *w = SVector::from_fn(|i, _| if i < NU { u[i] } else { 0.0 });
        }
        let t = if d.early {
            self.tol_early
        } else {
            self.tol_last
        };
        let s = self.solver.settings_mut();
        (s.tol_gap_abs, s.tol_gap_rel, s.tol_feas) = (t.gap_abs, t.gap_rel, t.feas);
        let t1 = Instant::now();
        let (deadline, epoch) = (&self.deadline, self.epoch);
        let res = self.solver.solve(&self.p, &self.u_init, |it| {
            super::stop_now(deadline.load(Ordering::Relaxed), epoch, it)
        });
        self.timing.solves += 1;
        self.timing.refill_ns += t1.duration_since(t0).as_nanos() as u64;
        self.timing.clarabel_ns += t1.elapsed().as_nanos() as u64;
        let info = match res {
            Ok(info) => info,
            Err(e) => return Ok(failed(e)),
        };
        self.timing.iterations += u64::from(info.iterations);
        let u = self.solver.u();
        let finite = u.iter().all(|v| v.iter().all(|x| x.is_finite()));
        let status = match info.status {
            Status::Solved => SolverStatus::Solved,
            Status::MaxIterations => SolverStatus::MaxIterations,
            Status::Stopped => SolverStatus::CallbackTerminated,
            Status::AlmostSolved => SolverStatus::AlmostSolved,
        };
        let mut slack = 0.0f64;
        if finite {
            for (k, out) in u_out.iter_mut().enumerate().take(self.n) {
                *out = Input::new(u[k][ix::A], u[k][ix::ALPHA]);
                for g in 0..NS {
                    slack = slack.max(u[k][SU + g]);
                }
            }
        }
        let up = d.u_prev;
        let constant =
            0.5 * (self.cfg.w_da * up[ix::A].powi(2) + self.cfg.w_dalpha * up[ix::ALPHA].powi(2));
        Ok(QpOutcome {
            ok: finite,
            status,
            iterations: info.iterations,
            cost: info.objective - constant,
            max_slack: slack,
        })
    }
}

/// The outcome of a solve that returned no iterate.
fn failed(e: SolveError) -> QpOutcome {
    let (status, iterations) = match e {
        SolveError::InfeasibleBound { .. } => (SolverStatus::PrimalInfeasible, 0),
        SolveError::Breakdown { iteration } => (SolverStatus::NumericalError, iteration),
        SolveError::NonFinite { .. } | SolveError::Singular(_) => (SolverStatus::NumericalError, 0),
    };
    QpOutcome {
        ok: false,
        status,
        iterations,
        cost: f64::NAN,
        max_slack: f64::NAN,
    }
}

/// Writes row `i` of `p`: state coefficients `cx` (on x̃), input `cu` (on ũ), bound `d`.
fn put_row(p: &mut StageProblem, i: usize, cx: &[(usize, f64)], cu: &[(usize, f64)], d: f64) {
    let mut x = SVector::<f64, NXA>::zeros();
    for &(j, v) in cx {
        x[j] += v;
    }
    let mut u = SVector::<f64, NUA>::zeros();
    for &(j, v) in cu {
        u[j] += v;
    }
    p.cx[i] = x;
    p.cu[i] = u;
    p.d[i] = d;
}

/// Fills the stage-form data of `d` (see the module documentation).
pub fn fill(p: &mut StageProblem, cfg: &MpcConfig, d: &QpData<'_>, n_lambda: usize) {
    let lin = d.lin;
    let n = lin.n;
    p.x0 = SVector::zeros();
    for i in 0..NX {
        p.x0[i] = lin.x[0][i];
    }
    p.x0[UP + ix::A] = d.u_prev[ix::A];
    p.x0[UP + ix::ALPHA] = d.u_prev[ix::ALPHA];
    for k in 0..=n {
        fill_node_cost(p, cfg, d, k);
        if k < n {
            fill_interval(p, cfg, d, k);
        }
        let mut i = p.rows(k).start;
        if k >= 1 {
            fill_node_rows(p, cfg, d, k, i);
            i += NODE_ROWS;
        }
        if k < n {
            fill_lambda_rows(p, cfg, d, k, i, n_lambda);
            i += n_lambda;
        }
        debug_assert_eq!(i, p.rows(k).end);
    }
}

/// The state cost of node `k` (none at the fixed initial node).
fn fill_node_cost(p: &mut StageProblem, cfg: &MpcConfig, d: &QpData<'_>, k: usize) {
    let lin = d.lin;
    let q = &mut p.q[k];
    q.fill(0.0);
    p.qv[k].fill(0.0);
    if k >= 1 {
        let (_, g) = contact_coordinate(lin.x[k].as_slice());
        let qk = node_hessian(cfg, k == lin.n, d.refs.at(k), &g);
        q.fixed_view_mut::<NX, NX>(0, 0).copy_from(&qk);
        let gk = node_gradient(cfg, k == lin.n, d.refs.at(k), d.refs.yc, &lin.x[k]);
        p.qv[k].fixed_rows_mut::<NX>(0).copy_from(&gk);
    }
}

/// Interval `k`: the input cost (rates through u_{k−1} in the state, slack
/// penalties), the linearised dynamics and the input bounds.
fn fill_interval(p: &mut StageProblem, cfg: &MpcConfig, d: &QpData<'_>, k: usize) {
    let lin = d.lin;
    let lim = &d.limits;
    // ½ w_d (u_k − u_{k−1})², u_{k−1} in the state
    let q = &mut p.q[k];
    q[(UP + ix::A, UP + ix::A)] = cfg.w_da;
    q[(UP + ix::ALPHA, UP + ix::ALPHA)] = cfg.w_dalpha;
    let s = &mut p.s[k];
    s.fill(0.0);
    s[(ix::A, UP + ix::A)] = -cfg.w_da;
    s[(ix::ALPHA, UP + ix::ALPHA)] = -cfg.w_dalpha;
    let r = &mut p.r[k];
    r.fill(0.0);
    r[(ix::A, ix::A)] = cfg.w_a + cfg.w_da;
    r[(ix::ALPHA, ix::ALPHA)] = cfg.w_alpha + cfg.w_dalpha;
    p.rv[k].fill(0.0);
    for g in 0..NS {
        r[(SU + g, SU + g)] = cfg.rho_l2;
        p.rv[k][SU + g] = cfg.rho_l1;
    }
    // dynamics
    // x_{k+1} depends on x_k only (not on u_{k−1} or s_k): A's leading block
    p.a[k] = lin.a[k];
    let b = &mut p.b[k];
    b.fill(0.0);
    b.fixed_view_mut::<NX, NU>(0, 0).copy_from(&lin.b[k]);
    for l in 0..NU {
        b[(UP + l, l)] = 1.0;
    }
    for g in 0..NS {
        b[(SX + g, SU + g)] = 1.0;
    }
    let c = lin.f[k] - lin.a[k] * lin.x[k] - lin.b[k] * lin.u[k];
    p.c[k].fill(0.0);
    p.c[k].fixed_rows_mut::<NX>(0).copy_from(&c);
    p.lb[k] = SVector::from_fn(|i, _| match i {
        ix::A => -lim.a_max,
        ix::ALPHA => -lim.alpha_max,
        _ => 0.0,
    });
    p.ub[k] = SVector::from_fn(|i, _| match i {
        ix::A => lim.a_max,
        ix::ALPHA => lim.alpha_max,
        _ => f64::INFINITY,
    });
}

/// The state constraints of node `k` (v ≥ v_min, |φ|, |ω|, the wheel speeds, |y_c|,
/// v ≤ v_push_max), from row `i` on.
fn fill_node_rows(p: &mut StageProblem, cfg: &MpcConfig, d: &QpData<'_>, k: usize, i: usize) {
    let lim = &d.limits;
    let xb = &d.lin.x[k];
    let s = |row: usize| (SX + slack_of_row(row), -1.0);
    let h = lim.half_track;
    let vmin = v_min_at(cfg, xb.as_slice(), &d.refs.goal);
    put_row(p, i, &[(ix::V, -1.0), s(0)], &[], -vmin);
    put_row(
        p,
        i + 1,
        &[(ix::TR, 1.0), (ix::TO, -1.0), s(1)],
        &[],
        cfg.phi_max,
    );
    put_row(
        p,
        i + 2,
        &[(ix::TR, -1.0), (ix::TO, 1.0), s(2)],
        &[],
        cfg.phi_max,
    );
    put_row(p, i + 3, &[(ix::W, 1.0), s(3)], &[], lim.omega_max);
    put_row(p, i + 4, &[(ix::W, -1.0), s(4)], &[], lim.omega_max);
    for (r, sv, sw) in [(5, 1.0, h), (6, -1.0, -h), (7, 1.0, -h), (8, -1.0, h)] {
        put_row(
            p,
            i + r,
            &[(ix::V, sv), (ix::W, sw), s(r)],
            &[],
            lim.wheel_speed,
        );
    }
    let (yc, g) = contact_coordinate(xb.as_slice());
    let c0 = yc - g.iter().map(|&(j, gj)| gj * xb[j]).sum::<f64>();
    let gm = g.map(|(j, v)| (j, -v));
    put_row(p, i + 9, &g, &[], lim.yc_max - c0);
    p.cx[i + 9][SX + slack_of_row(9)] -= 1.0;
    put_row(p, i + 10, &gm, &[], lim.yc_max + c0);
    p.cx[i + 10][SX + slack_of_row(10)] -= 1.0;
    put_row(p, i + 11, &[(ix::V, 1.0), s(11)], &[], cfg.v_push_max);
}

/// λ_j ≥ λ_min − s_{k+1}, linearised about (x̄_k, ū_k) of interval `k`, from row `i`.
fn fill_lambda_rows(
    p: &mut StageProblem,
    cfg: &MpcConfig,
    d: &QpData<'_>,
    k: usize,
    i: usize,
    n_lambda: usize,
) {
    let lin = d.lin;
    for j in 0..n_lambda {
        let e = k * n_lambda + j;
        let dx = &lin.lambda_dx[e];
        let du = &lin.lambda_du[e];
        let mut cx = SVector::<f64, NXA>::zeros();
        let mut lin_part = 0.0;
        for m in 0..NX {
            cx[m] = -dx[m];
            lin_part += dx[m] * lin.x[k][m];
        }
        let mut cu = SVector::<f64, NUA>::zeros();
        for l in 0..NU {
            cu[l] = -du[l];
            lin_part += du[l] * lin.u[k][l];
        }
        cu[SU + slack_of_row(NODE_ROWS + j)] = -1.0;
        p.cx[i + j] = cx;
        p.cu[i + j] = cu;
        p.d[i + j] = lin.lambda[e] - lin_part - cfg.lambda_min;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::linearisation::Horizon;
    use crate::mpc::ocp::{OcpLimits, Target};
    use crate::mpc::reference::References;
    use crate::mpc::sparse::MultipleShootingQp;
    use crate::mpc::{Mpc, MpcRequest, prediction_model, rollout};
    use basepush_dynamics::prediction::Linearisation;
    use basepush_dynamics::{BoxParams, RobotParams};

    struct Case {
        cfg: MpcConfig,
        hz: Horizon,
        refs: References,
        limits: OcpLimits,
    }

    fn case(plan: impl Fn(usize) -> Input) -> Case {
        let cfg = MpcConfig::default();
        let (body, robot) = (BoxParams::paper(), RobotParams::pmb2());
        let model = prediction_model(&cfg, &body, &robot, false).unwrap();
        let limits = OcpLimits::resolve(&cfg, &robot, body.width, body.friction_deceleration());
        let mut hz = Horizon::new(cfg.horizon, model.push_force_points());
        let x0 = model.pushing_state([0.1, -0.2, 0.3], 0.15, 0.05, 0.0, 0.0);
        let u: Vec<Input> = (0..cfg.horizon).map(plan).collect();
        rollout(&model, &x0, &u, &mut hz, &mut Linearisation::default());
        let mut refs = References::new(cfg.horizon);
        let goal = Target {
            x: 1.5,
            y: 0.2,
            theta: 0.6,
        };
        refs.fill(&cfg, &goal, None, &x0, model.config().dt);
        Case {
            cfg,
            hz,
            refs,
            limits,
        }
    }

    fn data(c: &Case) -> QpData<'_> {
        QpData {
            lin: &c.hz,
            refs: &c.refs,
            u_prev: Input::new(0.05, -0.1),
            limits: c.limits,
            early: false,
        }
    }

    fn qp(c: &Case) -> RiccatiQp {
        RiccatiQp::new(
            &c.cfg,
            &data(c),
            Arc::new(AtomicU64::new(u64::MAX)),
            Instant::now(),
        )
    }

    /// The stage form is the multiple-shooting QP: same optimum at tight tolerances,
    /// also with a linearisation point off the rollout (defects f̄_k ≠ x̄_{k+1}).
    #[test]
    fn stage_form_has_the_multiple_shooting_optimum() {
        for defects in [false, true] {
            let mut c = case(|k| Input::new(0.1 * (k as f64 * 0.4).sin(), 0.2));
            if !defects {
                // a lag weight below w_pos: the position block's off-diagonal terms
                // (with the defects as well, Clarabel's reference stops 1e-4 away in the
                // inputs after 106 iterations: issue 13's numerics)
                c.cfg.w_lag = 1.0;
            }
            if defects {
                for k in 1..=c.cfg.horizon {
                    c.hz.x[k] += crate::mpc::State::from_fn(|i, _| 1e-3 * ((i + 3 * k) % 5) as f64);
                }
            }
            let d = data(&c);
            let tight = Settings::reference();
            let mut r = RiccatiQp::with_settings(
                &c.cfg,
                &d,
                tight,
                Arc::new(AtomicU64::new(u64::MAX)),
                Instant::now(),
            );
            let n = c.cfg.horizon;
            let (mut ua, mut ub) = (vec![Input::zeros(); n], vec![Input::zeros(); n]);
            let a = r.solve(&d, &mut ua).unwrap();
            let b = MultipleShootingQp::reference(&c.cfg, &d)
                .unwrap()
                .solve(&d, &mut ub)
                .unwrap();
            // at these tolerances rounding may end the solve at the reduced ones (see
            // `riccati`); the optimum must agree all the same
            assert!(
                matches!(a.status, SolverStatus::Solved | SolverStatus::AlmostSolved),
                "defects {defects}: {a:?}"
            );
            assert_eq!(b.status, SolverStatus::Solved);
            let rel = (a.cost - b.cost).abs() / b.cost.abs().max(1.0);
            assert!(rel < 1e-7, "defects {defects}: {} vs {}", a.cost, b.cost);
            let du = ua
                .iter()
                .zip(&ub)
                .map(|(x, y)| (x - y).amax())
                .fold(0.0, f64::max);
            assert!(
                du < 1e-5,
                "defects {defects}: inputs differ by {du:e}: {a:?} {b:?}"
            );
            assert!((a.max_slack - b.max_slack).abs() < 1e-6);
        }
    }

    #[test]
    fn a_non_finite_jacobian_is_an_unusable_outcome() {
        let mut c = case(|_| Input::zeros());
        c.hz.a[7][(6, 2)] = f64::NAN;
        let mut q = qp(&c);
        let mut u = vec![Input::new(0.3, 0.3); c.cfg.horizon];
        let out = q.solve(&data(&c), &mut u).unwrap();
        assert!(!out.ok);
        assert_eq!(out.status, SolverStatus::NumericalError);
        assert!(
            u.iter().all(|u| *u == Input::new(0.3, 0.3)),
            "inputs left alone"
        );
    }

    #[test]
    fn an_infeasible_input_bound_is_reported_as_such() {
        let mut c = case(|_| Input::zeros());
        c.limits.a_max = -0.1;
        let mut q = qp(&c);
        let mut u = vec![Input::zeros(); c.cfg.horizon];
        let out = q.solve(&data(&c), &mut u).unwrap();
        assert!(!out.ok);
        assert_eq!(out.status, SolverStatus::PrimalInfeasible);
    }

    #[test]
    fn the_iteration_cap_gives_a_finite_usable_iterate() {
        let mut c = case(|_| Input::zeros());
        c.cfg.qp_max_iter = 2;
        let mut q = qp(&c);
        let mut u = vec![Input::zeros(); c.cfg.horizon];
        let out = q.solve(&data(&c), &mut u).unwrap();
        assert_eq!(
            (out.status, out.iterations),
            (SolverStatus::MaxIterations, 2)
        );
        assert!(out.ok && out.cost.is_finite());
        assert!(u.iter().all(|u| u.iter().all(|v| v.is_finite())));
    }

    /// The MPC with the Riccati backend: a NaN state falls back (braking here: no plan
    /// yet), never a NaN command; a recorded stop point repeats the solve bit for bit.
    #[test]
    fn riccati_mpc_falls_back_and_replays_bit_exactly() {
        let cfg = MpcConfig {
            qp_solver: crate::mpc::ocp::QpSolver::Riccati,
            ..MpcConfig::default()
        };
        let mut m = Mpc::new(cfg, BoxParams::paper(), RobotParams::pmb2()).unwrap();
        let x = m
            .model(0)
            .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
        let target = Target {
            x: 2.5,
            y: 0.5,
            theta: 0.4,
        };
        let mut req = MpcRequest {
            orientation: 0,
            x0: x,
            target,
            path_start: None,
            yc_ref: 0.0,
            u_prev: Input::zeros(),
            budget_ns: None,
            stops: None,
            now_ns: 0,
        };
        let mut bad = req;
        bad.x0[3] = f64::NAN;
        let r = m.solve(&bad);
        assert_eq!(r.source, crate::mpc::CommandSource::Braking);
        assert!(r.input.iter().all(|v| v.is_finite()));
        let full = m.solve(&req);
        assert_eq!(full.source, crate::mpc::CommandSource::Solved);
        assert_eq!(full.sqp_accepted, 2);
        // a solve cut after 1 interior-point iteration of its second QP (warm-started
        // from the first, it needs more), replayed
        req.stops = Some(crate::mpc::SolveStops {
            qps: 2,
            cut: true,
            cut_at: 1,
        });
        m.reset();
        let a = m.solve(&req);
        m.reset();
        let b = m.solve(&req);
        assert!(a.out_of_time && a.stops == req.stops.unwrap());
        assert_eq!(a.input[0].to_bits(), b.input[0].to_bits());
        assert_eq!(a.input[1].to_bits(), b.input[1].to_bits());
        assert_eq!(a.qp_iterations, b.qp_iterations);
    }
}
