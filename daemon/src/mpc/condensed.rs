//! The condensed QP of one SQP iteration: inputs and slacks only (see [`super::ocp`]
//! for the problem, [`super::sparse`] for the same QP in multiple-shooting form).
//!
//! The states are eliminated through the linearised dynamics,
//! x_k = d_k + Σ_{j<k} S_{k,j} u_j ([`sensitivity`]), so the variables are
//! z = [u_0 … u_{N−1}, s_1 … s_N] (3N of them) and every row is an inequality:
//!
//! ```text
//!   cost   ½ uᵀ H u + gᵀ u,   H = Σ_k S_kᵀ Q_k S_k + R,   g = Σ_k S_kᵀ (Q_k d_k + q_k) + r
//!   rows   c_rᵀ x_k − s_k ≤ b_r   ⇒   (c_rᵀ S_k) u − s_k ≤ b_r − c_rᵀ d_k
//! ```
//!
//! with Q_k, q_k the node cost of the multiple-shooting QP and R, r its input-rate
//! terms. H is assembled from the cost's residual rows (Q_k = Σ_r w_r φ_r φ_rᵀ, with
//! φ_r sparse), which costs O(N²) per residual instead of a dense NX-wide product. The
//! reported objective adds back Σ_k ½ d_kᵀ Q_k d_k + q_kᵀ d_k, so it equals the
//! multiple-shooting QP's objective at the same solution.
//!
//! P (dense upper triangle of H) and A (block lower-triangular) have a fixed pattern
//! recorded once ([`super::pattern`]) and refilled in place; Clarabel solves without
//! allocating.

pub mod sensitivity;

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use clarabel::solver::DefaultSettings;

use super::clarabel_qp::{ClarabelQp, QpTiming, settings};
use super::linearisation::{Input, NU, NX};
use super::ocp::{MpcConfig, NodeWeights, Target, contact_coordinate, ix, v_min_at};
use super::pattern::{Filler, Recorder, Sink};
use super::riccati_qp::RiccatiQp;
use super::sparse::{MultipleShootingQp, QpData, node_gradient, node_hessian};
use super::{MpcError, QpOutcome};
use sensitivity::Sensitivity;

/// Soft rows per node besides the push-force samples (as in the multiple-shooting QP).
const SOFT_ROWS: usize = 13;
/// Hard input rows per interval.
const INPUT_ROWS: usize = 4;
/// Most cost residuals of one node (7, plus the terminal twist's 3).
const MAX_RESIDUALS: usize = 10;

/// Variable and row layout.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    n_lambda: usize,
}

impl Layout {
    fn nu(&self) -> usize {
        self.n * NU
    }
    fn s(&self, k: usize) -> usize {
        debug_assert!(k >= 1 && k <= self.n);
        self.nu() + k - 1
    }
    fn vars(&self) -> usize {
        self.n * (NU + 1)
    }
    fn node_rows(&self) -> usize {
        SOFT_ROWS + self.n_lambda
    }
    fn node_row(&self, k: usize) -> usize {
        (k - 1) * self.node_rows()
    }
    fn input_row(&self, k: usize) -> usize {
        self.n * self.node_rows() + k * INPUT_ROWS
    }
    fn rows(&self) -> usize {
        self.input_row(self.n)
    }
}

/// Scratch of one refill, pre-sized at start-up.
#[derive(Debug, Clone)]
struct Work {
    sens: Sensitivity,
    /// Dense H (row-major, upper triangle used).
    h: Vec<f64>,
    /// Gradient over the inputs.
    g: Vec<f64>,
    /// Residual rows φ_r S_k of one node, MAX_RESIDUALS × 2N.
    m: Vec<f64>,
    /// Projected state rows of one node: v, ω, φ = θ_r − θ_o, y_c.
    pv: Vec<f64>,
    pw: Vec<f64>,
    pphi: Vec<f64>,
    pyc: Vec<f64>,
    /// λ rows of one node: n_lambda × 2N.
    plam: Vec<f64>,
    /// Σ_k ½ d_kᵀQ_k d_k + q_kᵀd_k.
    constant: f64,
}

impl Work {
    fn new(lay: &Layout) -> Self {
        let nu = lay.nu();
        Self {
            sens: Sensitivity::new(lay.n),
            h: vec![0.0; nu * nu],
            g: vec![0.0; nu],
            m: vec![0.0; MAX_RESIDUALS * nu],
            pv: vec![0.0; nu],
            pw: vec![0.0; nu],
            pphi: vec![0.0; nu],
            pyc: vec![0.0; nu],
            plam: vec![0.0; lay.n_lambda.max(1) * nu],
            constant: 0.0,
        }
    }
}

/// A cost residual of a node: weight w_r, sparse functional φ_r (up to 5 terms) and its
/// length.
type Residual = (f64, [(usize, f64); 5], usize);

/// The cost residuals of node k, and how many there are.
fn residuals(
    cfg: &MpcConfig,
    terminal: bool,
    target: &Target,
    g: &[(usize, f64); 5],
) -> ([Residual; MAX_RESIDUALS], usize) {
    let w = NodeWeights::new(cfg, terminal, target);
    let [c, s] = w.t;
    let one = |i: usize| [(i, 1.0), (0, 0.0), (0, 0.0), (0, 0.0), (0, 0.0)];
    let two = |a: f64, b: f64| [(ix::XO, a), (ix::YO, b), (0, 0.0), (0, 0.0), (0, 0.0)];
    let mut r = [(0.0, one(0), 0); MAX_RESIDUALS];
    r[0] = (w.lag, two(c, s), 2);
    r[1] = (w.contour, two(-s, c), 2);
    r[2] = (w.yaw, one(ix::TO), 1);
    r[3] = (cfg.w_v, one(ix::V), 1);
    r[4] = (cfg.w_omega, one(ix::W), 1);
    let mut phi = one(ix::TR);
    phi[1] = (ix::TO, -1.0);
    r[5] = (cfg.w_phi, phi, 2);
    r[6] = (cfg.w_yc, *g, 5);
    if terminal {
        r[7] = (cfg.w_twist_terminal, one(ix::VXO), 1);
        r[8] = (cfg.w_twist_terminal, one(ix::VYO), 1);
        r[9] = (cfg.w_twist_terminal, one(ix::WO), 1);
        (r, 10)
    } else {
        (r, 7)
    }
}

/// Condenses the cost of `d` into `w.h`, `w.g`, `w.constant` (after `w.sens.compute`).
fn condense_cost(w: &mut Work, lay: &Layout, cfg: &MpcConfig, d: &QpData<'_>) {
    let nu = lay.nu();
    w.h.fill(0.0);
    w.g.fill(0.0);
    w.constant = 0.0;
    for k in 1..=lay.n {
        let terminal = k == lay.n;
        let xb = &d.lin.x[k];
        let (_, gyc) = contact_coordinate(xb.as_slice());
        let q = node_hessian(cfg, terminal, d.refs.at(k), &gyc);
        let qv = node_gradient(cfg, terminal, d.refs.at(k), d.refs.yc, xb);
        let dk = &w.sens.d[k];
        let r = q * dk + qv;
        w.constant += 0.5 * dk.dot(&(q * dk)) + qv.dot(dk);
        let mut rd = [0.0; NX];
        rd.copy_from_slice(r.as_slice());
        let width = NU * k;
        w.sens.project_dense(k, &rd, &mut w.pv);
        for (gi, p) in w.g.iter_mut().zip(&w.pv[..width]) {
            *gi += p;
        }
        let (res, nr) = residuals(cfg, terminal, d.refs.at(k), &gyc);
        for (ri, (_, phi, len)) in res.iter().take(nr).enumerate() {
            w.sens
                .project(k, &phi[..*len], &mut w.m[ri * nu..ri * nu + width]);
        }
        for (ri, (wr, _, _)) in res.iter().take(nr).enumerate() {
            let row = &w.m[ri * nu..ri * nu + width];
            for a in 0..width {
                let wa = wr * row[a];
                let h = &mut w.h[a * nu + a..a * nu + width];
                for (hb, mb) in h.iter_mut().zip(&row[a..]) {
                    *hb += wa * mb;
                }
            }
        }
    }
    // input weights and rates: a_k appears in the rate terms (k−1, k) and (k, k+1)
    for k in 0..lay.n {
        let o = NU * k;
        let rates = if k + 1 < lay.n { 2.0 } else { 1.0 };
        w.h[o * nu + o] += cfg.w_a + rates * cfg.w_da;
        w.h[(o + 1) * nu + o + 1] += cfg.w_alpha + rates * cfg.w_dalpha;
        if k >= 1 {
            let p = NU * (k - 1);
            w.h[p * nu + o] -= cfg.w_da;
            w.h[(p + 1) * nu + o + 1] -= cfg.w_dalpha;
        }
    }
    w.g[0] -= cfg.w_da * d.u_prev[ix::A];
    w.g[1] -= cfg.w_dalpha * d.u_prev[ix::ALPHA];
}

/// Emits the upper triangle of P in its fixed order.
fn assemble_p(s: &mut impl Sink, lay: &Layout, cfg: &MpcConfig, w: &Work) {
    let nu = lay.nu();
    for a in 0..nu {
        for b in a..nu {
            s.put(a, b, w.h[a * nu + b]);
        }
    }
    for k in 1..=lay.n {
        s.put(lay.s(k), lay.s(k), cfg.rho_l2);
    }
}

/// Emits a row over u_0 … u_{k−1} (coefficients `c`, scaled by `sign`) and s_k.
fn put_row(s: &mut impl Sink, row: usize, sk: usize, sign: f64, c: &[f64]) {
    for (col, v) in c.iter().enumerate() {
        s.put(row, col, sign * v);
    }
    s.put(row, sk, -1.0);
}

/// Projects the rows of node k onto the inputs (after `w.sens.compute`).
fn project_rows(w: &mut Work, lay: &Layout, d: &QpData<'_>, k: usize) {
    let nu = lay.nu();
    let (_, g) = contact_coordinate(d.lin.x[k].as_slice());
    w.sens.project(k, &[(ix::V, 1.0)], &mut w.pv);
    w.sens.project(k, &[(ix::W, 1.0)], &mut w.pw);
    w.sens
        .project(k, &[(ix::TR, 1.0), (ix::TO, -1.0)], &mut w.pphi);
    w.sens.project(k, &g, &mut w.pyc);
    for j in 0..lay.n_lambda {
        let e = (k - 1) * lay.n_lambda + j;
        let out = &mut w.plam[j * nu..(j + 1) * nu];
        // λ ≈ λ̄ + ∂λ/∂x (x_{k−1} − x̄_{k−1}) + ∂λ/∂u (u_{k−1} − ū_{k−1})
        if k >= 2 {
            w.sens.project_dense(k - 1, &d.lin.lambda_dx[e], out);
        }
        let o = NU * (k - 1);
        out[o..o + NU].copy_from_slice(&d.lin.lambda_du[e]);
    }
}

/// Emits A in its fixed order (projects every node's rows into `w` on the way).
fn assemble_a(s: &mut impl Sink, lay: &Layout, d: &QpData<'_>, w: &mut Work) {
    let h = d.limits.half_track;
    let nu = lay.nu();
    for k in 1..=lay.n {
        project_rows(w, lay, d, k);
        let (r, sk, width) = (lay.node_row(k), lay.s(k), NU * k);
        put_row(s, r, sk, -1.0, &w.pv[..width]);
        put_row(s, r + 1, sk, 1.0, &w.pphi[..width]);
        put_row(s, r + 2, sk, -1.0, &w.pphi[..width]);
        put_row(s, r + 3, sk, 1.0, &w.pw[..width]);
        put_row(s, r + 4, sk, -1.0, &w.pw[..width]);
        for (dd, sv, sw) in [(5, 1.0, h), (6, -1.0, -h), (7, 1.0, -h), (8, -1.0, h)] {
            for col in 0..width {
                s.put(r + dd, col, sv * w.pv[col] + sw * w.pw[col]);
            }
            s.put(r + dd, sk, -1.0);
        }
        put_row(s, r + 9, sk, 1.0, &w.pyc[..width]);
        put_row(s, r + 10, sk, -1.0, &w.pyc[..width]);
        s.put(r + 11, sk, -1.0);
        put_row(s, r + 12, sk, 1.0, &w.pv[..width]);
        for j in 0..lay.n_lambda {
            put_row(
                s,
                r + SOFT_ROWS + j,
                sk,
                -1.0,
                &w.plam[j * nu..j * nu + width],
            );
        }
    }
    for k in 0..lay.n {
        let r = lay.input_row(k);
        let o = NU * k;
        s.put(r, o, 1.0);
        s.put(r + 1, o, -1.0);
        s.put(r + 2, o + 1, 1.0);
        s.put(r + 3, o + 1, -1.0);
    }
}

/// The right-hand sides: the multiple-shooting QP's, less each row's functional of d_k.
fn fill_b(b: &mut [f64], lay: &Layout, cfg: &MpcConfig, d: &QpData<'_>, w: &Work) {
    let lin = d.lin;
    let lim = &d.limits;
    for k in 1..=lay.n {
        let r = lay.node_row(k);
        let xb = &lin.x[k];
        let dk = &w.sens.d[k];
        let (v, om, phi) = (dk[ix::V], dk[ix::W], dk[ix::TR] - dk[ix::TO]);
        let (yc, g) = contact_coordinate(xb.as_slice());
        let c0 = yc - g.iter().map(|&(i, gi)| gi * xb[i]).sum::<f64>();
        let ycd = g.iter().map(|&(i, gi)| gi * dk[i]).sum::<f64>();
        b[r] = -v_min_at(cfg, xb.as_slice(), &d.refs.goal) + v;
        b[r + 1] = cfg.phi_max - phi;
        b[r + 2] = cfg.phi_max + phi;
        b[r + 3] = lim.omega_max - om;
        b[r + 4] = lim.omega_max + om;
        let hh = lim.half_track;
        b[r + 5] = lim.wheel_speed - (v + hh * om);
        b[r + 6] = lim.wheel_speed + (v + hh * om);
        b[r + 7] = lim.wheel_speed - (v - hh * om);
        b[r + 8] = lim.wheel_speed + (v - hh * om);
        b[r + 9] = lim.yc_max - c0 - ycd;
        b[r + 10] = lim.yc_max + c0 + ycd;
        b[r + 11] = 0.0;
        b[r + 12] = cfg.v_push_max - v;
        let dprev = &w.sens.d[k - 1];
        for j in 0..lay.n_lambda {
            let e = (k - 1) * lay.n_lambda + j;
            let mut lin_part = 0.0;
            for (i, dx) in lin.lambda_dx[e].iter().enumerate() {
                lin_part += dx * (lin.x[k - 1][i] - dprev[i]);
            }
            for (l, du) in lin.lambda_du[e].iter().enumerate() {
                lin_part += du * lin.u[k - 1][l];
            }
            b[r + SOFT_ROWS + j] = lin.lambda[e] - lin_part - cfg.lambda_min;
        }
    }
    for k in 0..lay.n {
        let r = lay.input_row(k);
        b[r] = lim.a_max;
        b[r + 1] = lim.a_max;
        b[r + 2] = lim.alpha_max;
        b[r + 3] = lim.alpha_max;
    }
}

fn fill_q(q: &mut [f64], lay: &Layout, cfg: &MpcConfig, w: &Work) {
    q[..lay.nu()].copy_from_slice(&w.g);
    for k in 1..=lay.n {
        q[lay.s(k)] = cfg.rho_l1;
    }
}

/// The condensed QP with its persistent Clarabel solver.
pub struct CondensedQp {
    lay: Layout,
    cfg: MpcConfig,
    work: Work,
    qp: ClarabelQp,
}

impl std::fmt::Debug for CondensedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CondensedQp")
            .field("vars", &self.lay.vars())
            .field("rows", &self.lay.rows())
            .field("nnz", &self.qp.nnz())
            .finish()
    }
}

impl CondensedQp {
    /// Records the pattern and builds the solver from a representative problem `d`
    /// (Clarabel equilibrates once, on these values).
    pub fn new(
        cfg: &MpcConfig,
        d: &QpData<'_>,
        deadline: Arc<AtomicU64>,
        epoch: Instant,
    ) -> Result<Self, MpcError> {
        Self::with_settings(cfg, d, settings(cfg)?, deadline, epoch)
    }

    /// [`Self::new`] with other Clarabel settings (tests: tight tolerances).
    pub(super) fn with_settings(
        cfg: &MpcConfig,
        d: &QpData<'_>,
        settings: DefaultSettings<f64>,
        deadline: Arc<AtomicU64>,
        epoch: Instant,
    ) -> Result<Self, MpcError> {
        let lay = Layout {
            n: d.lin.n,
            n_lambda: d.lin.n_lambda,
        };
        let mut work = Work::new(&lay);
        work.sens.compute(d.lin);
        condense_cost(&mut work, &lay, cfg, d);
        let mut rp = Recorder::new(true);
        assemble_p(&mut rp, &lay, cfg, &work);
        let p = rp.finish(lay.vars(), lay.vars());
        let mut ra = Recorder::new(false);
        assemble_a(&mut ra, &lay, d, &mut work);
        let a = ra.finish(lay.rows(), lay.vars());
        let mut q = vec![0.0; lay.vars()];
        let mut b = vec![0.0; lay.rows()];
        fill_q(&mut q, &lay, cfg, &work);
        fill_b(&mut b, &lay, cfg, d, &work);
        // every row is an inequality: the dynamics are condensed away
        let qp = ClarabelQp::new(p, a, q, b, 0, settings, deadline, epoch)?
            .with_early_tolerances(cfg.early_qp_tolerances());
        Ok(Self {
            lay,
            cfg: cfg.clone(),
            work,
            qp,
        })
    }

    /// Number of variables and rows.
    pub fn size(&self) -> (usize, usize) {
        (self.lay.vars(), self.lay.rows())
    }

    /// Non-zeros of P (upper) and A.
    pub fn nnz(&self) -> (usize, usize) {
        self.qp.nnz()
    }

    /// Where the solves' time went since start-up.
    pub fn timing(&self) -> QpTiming {
        self.qp.timing()
    }

    /// Condenses and refills the QP for `d` and solves it; the inputs land in `u_out`.
    pub fn solve(&mut self, d: &QpData<'_>, u_out: &mut [Input]) -> Result<QpOutcome, MpcError> {
        let t0 = Instant::now();
        let lay = self.lay;
        self.work.sens.compute(d.lin);
        condense_cost(&mut self.work, &lay, &self.cfg, d);
        let qp = &mut self.qp;
        let mut fp = Filler::new(&qp.p_slots, &mut qp.p_vals);
        assemble_p(&mut fp, &lay, &self.cfg, &self.work);
        debug_assert_eq!(fp.count(), qp.p_slots.len());
        let mut fa = Filler::new(&qp.a_slots, &mut qp.a_vals);
        assemble_a(&mut fa, &lay, d, &mut self.work);
        debug_assert_eq!(fa.count(), qp.a_slots.len());
        fill_q(&mut qp.q, &lay, &self.cfg, &self.work);
        fill_b(&mut qp.b, &lay, &self.cfg, d, &self.work);
        let (ok, sol) = qp.solve(t0, d.early)?;
        let mut slack = 0.0f64;
        if ok {
            for (k, u) in u_out.iter_mut().enumerate().take(lay.n) {
                *u = Input::new(sol.x[NU * k], sol.x[NU * k + 1]);
            }
            for k in 1..=lay.n {
                slack = slack.max(sol.x[lay.s(k)]);
            }
        }
        Ok(QpOutcome {
            ok,
            status: sol.status,
            iterations: sol.iterations,
            cost: sol.obj_val + self.work.constant,
            max_slack: slack,
        })
    }
}

/// The QP of the configured [`super::Formulation`], behind one interface.
#[derive(Debug)]
pub enum Qp {
    /// States, inputs and slacks as variables ([`super::sparse`]).
    MultipleShooting(Box<MultipleShootingQp>),
    /// Inputs and slacks only (this module).
    Condensed(Box<CondensedQp>),
    /// The multiple-shooting QP in stage form, Riccati interior point
    /// ([`super::riccati_qp`]).
    Riccati(Box<RiccatiQp>),
}

impl Qp {
    /// Builds the QP of `cfg.formulation` on the representative problem `d`.
    pub fn new(
        cfg: &MpcConfig,
        d: &QpData<'_>,
        deadline: Arc<AtomicU64>,
        epoch: Instant,
    ) -> Result<Self, MpcError> {
        if cfg.qp_solver == super::ocp::QpSolver::Riccati {
            return Ok(Self::Riccati(Box::new(RiccatiQp::new(
                cfg, d, deadline, epoch,
            ))));
        }
        Ok(match cfg.formulation {
            super::Formulation::MultipleShooting => {
                Self::MultipleShooting(Box::new(MultipleShootingQp::new(cfg, d, deadline, epoch)?))
            }
            super::Formulation::Condensed => {
                Self::Condensed(Box::new(CondensedQp::new(cfg, d, deadline, epoch)?))
            }
        })
    }

    /// Number of variables and rows.
    pub fn size(&self) -> (usize, usize) {
        match self {
            Self::MultipleShooting(q) => q.size(),
            Self::Condensed(q) => q.size(),
            Self::Riccati(q) => q.size(),
        }
    }

    /// Non-zeros of P (upper) and A.
    pub fn nnz(&self) -> (usize, usize) {
        match self {
            Self::MultipleShooting(q) => q.nnz(),
            Self::Condensed(q) => q.nnz(),
            Self::Riccati(_) => (0, 0),
        }
    }

    /// Where the solves' time went since start-up.
    pub fn timing(&self) -> QpTiming {
        match self {
            Self::MultipleShooting(q) => q.timing(),
            Self::Condensed(q) => q.timing(),
            Self::Riccati(q) => q.timing(),
        }
    }

    /// At a push's start: the next solve starts from the template
    /// ([`Qp::keep_template`]) instead of the last solve (the Riccati backend's warm
    /// start; Clarabel keeps nothing between solves).
    pub fn reset(&mut self) {
        if let Self::Riccati(q) = self {
            q.reset();
        }
    }

    /// The next solve starts cold (no warm start, no template).
    pub fn reset_cold(&mut self) {
        if let Self::Riccati(q) = self {
            q.reset_cold();
        }
    }

    /// Keeps the last solve's multipliers as the start a [`Qp::reset`] restores (the
    /// Riccati backend; Clarabel keeps nothing between solves).
    pub fn keep_template(&mut self) {
        if let Self::Riccati(q) = self {
            q.keep_template();
        }
    }

    /// Refills the QP for `d` and solves it; the inputs land in `u_out`.
    pub fn solve(&mut self, d: &QpData<'_>, u_out: &mut [Input]) -> Result<QpOutcome, MpcError> {
        match self {
            Self::MultipleShooting(q) => q.solve(d, u_out),
            Self::Condensed(q) => q.solve(d, u_out),
            Self::Riccati(q) => q.solve(d, u_out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::linearisation::{Horizon, State};
    use crate::mpc::ocp::{OcpLimits, Target};
    use crate::mpc::reference::References;
    use crate::mpc::{prediction_model, rollout};
    use basepush_dynamics::prediction::Linearisation;
    use basepush_dynamics::{BoxParams, RobotParams};
    use clarabel::solver::DefaultSettingsBuilder;

    fn tight() -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(200)
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .tol_ktratio(1e-9)
            .build()
            .unwrap()
    }

    /// Both formulations, solved tightly on the same linearisation (rollouts of several
    /// plans, and a linearisation point off the rollout, i.e. with defects f̄_k ≠ x̄_{k+1}),
    /// reach the same objective and the same inputs.
    ///
    /// Long: one scenario (three plans, both formulations), read top to bottom.
    #[test]
    fn condensed_qp_has_the_multiple_shooting_solution() {
        let cfg = MpcConfig::default();
        let (body, robot) = (BoxParams::paper(), RobotParams::pmb2());
        let model = prediction_model(&cfg, &body, &robot, false).unwrap();
        let limits = OcpLimits::resolve(&cfg, &robot, body.width, body.friction_deceleration());
        let n = cfg.horizon;
        let mut hz = Horizon::new(n, model.push_force_points());
        let mut step = Linearisation::default();
        let deadline = Arc::new(AtomicU64::new(u64::MAX));
        let epoch = Instant::now();
        let x0 = model.pushing_state([0.1, -0.2, 0.3], 0.15, 0.05, 0.0, 0.0);
        let targets = [
            Target {
                x: 1.5,
                y: 0.2,
                theta: 0.6,
            },
            Target {
                x: 0.6,
                y: -0.6,
                theta: -0.4,
            },
        ];
        let plans: [fn(usize) -> Input; 3] = [
            |_| Input::zeros(),
            |k| Input::new(0.1 * (k as f64 * 0.4).sin(), 0.3 * (k as f64 * 0.3).cos()),
            |k| Input::new(-0.05, if k < 10 { 0.4 } else { -0.2 }),
        ];
        let mut cases = 0;
        for (ti, target) in targets.iter().enumerate() {
            for (pi, plan) in plans.iter().enumerate() {
                for defects in [false, true] {
                    let u: Vec<Input> = (0..n).map(plan).collect();
                    rollout(&model, &x0, &u, &mut hz, &mut step);
                    if defects {
                        for k in 1..=n {
                            hz.x[k] += State::from_fn(|i, _| 1e-3 * ((i + 3 * k) % 5) as f64);
                        }
                    }
                    let refs = References::constant(n, *target);
                    let d = QpData {
                        lin: &hz,
                        refs: &refs,
                        u_prev: Input::new(0.05, -0.1),
                        limits,
                        early: false,
                    };
                    let mut ms = MultipleShootingQp::with_settings(
                        &cfg,
                        &d,
                        tight(),
                        deadline.clone(),
                        epoch,
                    )
                    .unwrap();
                    let mut cd =
                        CondensedQp::with_settings(&cfg, &d, tight(), deadline.clone(), epoch)
                            .unwrap();
                    let (mut ua, mut ub) = (vec![Input::zeros(); n], vec![Input::zeros(); n]);
                    let a = ms.solve(&d, &mut ua).unwrap();
                    let b = cd.solve(&d, &mut ub).unwrap();
                    let case = format!("target {ti}, plan {pi}, defects {defects}");
                    assert_eq!(a.status, clarabel::solver::SolverStatus::Solved, "{case}");
                    assert_eq!(b.status, clarabel::solver::SolverStatus::Solved, "{case}");
                    let rel = (a.cost - b.cost).abs() / a.cost.abs().max(1.0);
                    assert!(rel < 1e-8, "{case}: objective {} vs {}", a.cost, b.cost);
                    let du = ua
                        .iter()
                        .zip(&ub)
                        .map(|(x, y)| (x - y).amax())
                        .fold(0.0, f64::max);
                    assert!(du < 1e-4, "{case}: inputs differ by {du:e}");
                    assert!(
                        (a.max_slack - b.max_slack).abs() < 1e-6,
                        "{case}: slacks {} vs {}",
                        a.max_slack,
                        b.max_slack
                    );
                    cases += 1;
                }
            }
        }
        assert_eq!(cases, 12);
    }
}
