//! The sparse multiple-shooting QP of one SQP iteration (see [`super::ocp`] for the
//! problem).
//!
//! Variables w = [x_1 … x_N, u_0 … u_{N−1}, s_1 … s_N] (x_0 is the measured state and
//! not a variable). Rows: N·NX linearised dynamics equalities
//! x_{k+1} − A_k x_k − B_k u_k = f̄_k − A_k x̄_k − B_k ū_k, then per node the soft
//! inequalities of the OCP, then the hard input bounds. The pattern is recorded once
//! (see [`super::pattern`]); each iteration refills P, q, A, b in place and Clarabel
//! solves without allocating.

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder};
use nalgebra::SMatrix;

use super::clarabel_qp::{ClarabelQp, QpTiming, settings};

use super::linearisation::{Horizon, Input, NU, NX, State};
use super::ocp::{MpcConfig, NodeWeights, OcpLimits, Target, contact_coordinate, ix, v_min_at};
use super::pattern::{Filler, Recorder, Sink};
use super::reference::References;
use super::{MpcError, QpOutcome};

/// Soft rows per node besides the push-force samples.
const SOFT_ROWS: usize = 13;
/// Hard input rows per interval.
const INPUT_ROWS: usize = 4;

/// Variable and row layout.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    n_lambda: usize,
}

impl Layout {
    fn x(&self, k: usize) -> usize {
        debug_assert!(k >= 1 && k <= self.n);
        (k - 1) * NX
    }
    fn u(&self, k: usize) -> usize {
        self.n * NX + k * NU
    }
    fn s(&self, k: usize) -> usize {
        self.n * NX + self.n * NU + k - 1
    }
    fn vars(&self) -> usize {
        self.n * (NX + NU + 1)
    }
    fn eq_rows(&self) -> usize {
        self.n * NX
    }
    fn node_rows(&self) -> usize {
        SOFT_ROWS + self.n_lambda
    }
    fn node_row(&self, k: usize) -> usize {
        self.eq_rows() + (k - 1) * self.node_rows()
    }
    fn input_row(&self, k: usize) -> usize {
        self.eq_rows() + self.n * self.node_rows() + k * INPUT_ROWS
    }
    fn rows(&self) -> usize {
        self.input_row(self.n)
    }
}

/// State indices whose cost couples through y_c (the dense block of each node).
const YC_BLOCK: [usize; 5] = [ix::XR, ix::YR, ix::XO, ix::YO, ix::TO];

/// The node cost Hessian Q_k (symmetric), for the given y_c gradient.
pub(super) fn node_hessian(
    cfg: &MpcConfig,
    terminal: bool,
    target: &Target,
    g: &[(usize, f64); 5],
) -> SMatrix<f64, NX, NX> {
    let mut q = SMatrix::<f64, NX, NX>::zeros();
    let w = NodeWeights::new(cfg, terminal, target);
    let [wxx, wxy, wyy] = w.position();
    q[(ix::XO, ix::XO)] += wxx;
    q[(ix::XO, ix::YO)] += wxy;
    q[(ix::YO, ix::XO)] += wxy;
    q[(ix::YO, ix::YO)] += wyy;
    q[(ix::TO, ix::TO)] += w.yaw;
    q[(ix::V, ix::V)] += cfg.w_v;
    q[(ix::W, ix::W)] += cfg.w_omega;
    if terminal {
        for i in [ix::VXO, ix::VYO, ix::WO] {
            q[(i, i)] += cfg.w_twist_terminal;
        }
    }
    for &(i, gi) in g {
        for &(j, gj) in g {
            q[(i, j)] += cfg.w_yc * gi * gj;
        }
    }
    q[(ix::TR, ix::TR)] += cfg.w_phi;
    q[(ix::TO, ix::TO)] += cfg.w_phi;
    q[(ix::TR, ix::TO)] -= cfg.w_phi;
    q[(ix::TO, ix::TR)] -= cfg.w_phi;
    q
}

/// Emits the upper triangle of P in its fixed order.
fn assemble_p(s: &mut impl Sink, lay: &Layout, cfg: &MpcConfig, lin: &Horizon, refs: &References) {
    for k in 1..=lay.n {
        let (_, g) = contact_coordinate(lin.x[k].as_slice());
        let q = node_hessian(cfg, k == lay.n, refs.at(k), &g);
        let o = lay.x(k);
        for i in 0..NX {
            s.put(o + i, o + i, q[(i, i)]);
        }
        for (a, &i) in YC_BLOCK.iter().enumerate() {
            for &j in &YC_BLOCK[a + 1..] {
                s.put(o + i, o + j, q[(i, j)]);
            }
        }
        s.put(o + ix::TR, o + ix::TO, q[(ix::TR, ix::TO)]);
    }
    for k in 0..lay.n {
        let o = lay.u(k);
        // a_{k} appears in the rate terms (k−1, k) and (k, k+1)
        let rates = if k + 1 < lay.n { 2.0 } else { 1.0 };
        s.put(o, o, cfg.w_a + rates * cfg.w_da);
        s.put(o + 1, o + 1, cfg.w_alpha + rates * cfg.w_dalpha);
        if k >= 1 {
            let p = lay.u(k - 1);
            s.put(p, o, -cfg.w_da);
            s.put(p + 1, o + 1, -cfg.w_dalpha);
        }
    }
    for k in 1..=lay.n {
        s.put(lay.s(k), lay.s(k), cfg.rho_l2);
    }
}

/// Which state columns row `i` of the dynamics Jacobian can depend on: the robot's
/// rows only on the robot (the box does not push it back), and within the robot only
/// through the unicycle's kinematics (x_r, y_r on their own coordinate, θ_r, v, ω;
/// θ_r on θ_r, ω; v and ω on themselves). Every other entry is exactly zero whatever
/// the state (checked by `robot_jacobian_structure_is_the_unicycle_s`); leaving them
/// out of the QP's pattern takes the LDL factor from 11,882 to 11,158 non-zeros and its
/// work by 9 % (same QP, same solution up to rounding).
pub(super) fn a_cols(i: usize) -> &'static [usize] {
    const ALL: [usize; NX] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10];
    match i {
        ix::XR => &[ix::XR, ix::TR, ix::V, ix::W],
        ix::YR => &[ix::YR, ix::TR, ix::V, ix::W],
        ix::TR => &[ix::TR, ix::W],
        ix::V => &[ix::V],
        ix::W => &[ix::W],
        _ => &ALL,
    }
}

/// Which inputs row `i` of the dynamics Jacobian can depend on (see [`a_cols`]).
pub(super) fn b_cols(i: usize) -> &'static [usize] {
    match i {
        ix::TR | ix::W => &[ix::ALPHA],
        ix::V => &[ix::A],
        _ => &[ix::A, ix::ALPHA],
    }
}

/// Emits A in its fixed order.
fn assemble_a(s: &mut impl Sink, lay: &Layout, lim: &OcpLimits, lin: &Horizon) {
    for k in 0..lay.n {
        for i in 0..NX {
            let row = k * NX + i;
            s.put(row, lay.x(k + 1) + i, 1.0);
            if k >= 1 {
                for &j in a_cols(i) {
                    s.put(row, lay.x(k) + j, -lin.a[k][(i, j)]);
                }
            }
            for &l in b_cols(i) {
                s.put(row, lay.u(k) + l, -lin.b[k][(i, l)]);
            }
        }
    }
    let h = lim.half_track;
    for k in 1..=lay.n {
        let r = lay.node_row(k);
        let (o, sk) = (lay.x(k), lay.s(k));
        // v ≥ v_min − s
        s.put(r, o + ix::V, -1.0);
        s.put(r, sk, -1.0);
        // ±φ ≤ φ_max + s
        for (d, sign) in [(1, 1.0), (2, -1.0)] {
            s.put(r + d, o + ix::TR, sign);
            s.put(r + d, o + ix::TO, -sign);
            s.put(r + d, sk, -1.0);
        }
        // ±ω ≤ ω_max + s
        for (d, sign) in [(3, 1.0), (4, -1.0)] {
            s.put(r + d, o + ix::W, sign);
            s.put(r + d, sk, -1.0);
        }
        // ±(v ± ω b/2) ≤ wheel speed + s
        for (d, sv, sw) in [(5, 1.0, h), (6, -1.0, -h), (7, 1.0, -h), (8, -1.0, h)] {
            s.put(r + d, o + ix::V, sv);
            s.put(r + d, o + ix::W, sw);
            s.put(r + d, sk, -1.0);
        }
        // ±y_c ≤ y_max + s (linearised)
        let (_, g) = contact_coordinate(lin.x[k].as_slice());
        for (d, sign) in [(9, 1.0), (10, -1.0)] {
            for &(i, gi) in &g {
                s.put(r + d, o + i, sign * gi);
            }
            s.put(r + d, sk, -1.0);
        }
        // s ≥ 0
        s.put(r + 11, sk, -1.0);
        // v ≤ v_push_max + s
        s.put(r + 12, o + ix::V, 1.0);
        s.put(r + 12, sk, -1.0);
        // λ_j ≥ λ_min − s (linearised) for the samples of interval k − 1
        for j in 0..lay.n_lambda {
            let e = (k - 1) * lay.n_lambda + j;
            let row = r + SOFT_ROWS + j;
            if k >= 2 {
                let ox = lay.x(k - 1);
                for (i, d) in lin.lambda_dx[e].iter().enumerate() {
                    s.put(row, ox + i, -d);
                }
            }
            for (l, d) in lin.lambda_du[e].iter().enumerate() {
                s.put(row, lay.u(k - 1) + l, -d);
            }
            s.put(row, sk, -1.0);
        }
    }
    for k in 0..lay.n {
        let r = lay.input_row(k);
        let o = lay.u(k);
        s.put(r, o, 1.0);
        s.put(r + 1, o, -1.0);
        s.put(r + 2, o + 1, 1.0);
        s.put(r + 3, o + 1, -1.0);
    }
}

/// What the QP needs besides the linearisation.
#[derive(Debug, Clone, Copy)]
pub struct QpData<'a> {
    /// The linearisation.
    pub lin: &'a Horizon,
    /// The pose references of the nodes and the goal (headings unwrapped).
    pub refs: &'a References,
    /// The input applied last cycle (for the rate cost of u_0).
    pub u_prev: Input,
    /// The resolved limits.
    pub limits: OcpLimits,
    /// The QP is not the SQP step's last: it is solved to the looser
    /// `early_qp_tol_*` (it only sets the next linearisation point).
    pub early: bool,
}

/// The state part of the cost's gradient at node k (`terminal`: k = N), for the
/// linearisation state `xb`, pose reference `target` and contact reference `yc_ref`:
/// q_k with ½ xᵀQ_k x + q_kᵀx the node's cost up to a constant.
pub(super) fn node_gradient(
    cfg: &MpcConfig,
    terminal: bool,
    target: &Target,
    yc_ref: f64,
    xb: &State,
) -> State {
    let mut q = State::zeros();
    let w = NodeWeights::new(cfg, terminal, target);
    let [wxx, wxy, wyy] = w.position();
    q[ix::XO] -= wxx * target.x + wxy * target.y;
    q[ix::YO] -= wxy * target.x + wyy * target.y;
    q[ix::TO] -= w.yaw * target.theta;
    // y_c − y_ref ≈ ȳ_c + g·(x − x̄) − y_ref = g·x + c0
    let (yc, g) = contact_coordinate(xb.as_slice());
    let c0 = yc - g.iter().map(|&(i, gi)| gi * xb[i]).sum::<f64>() - yc_ref;
    for &(i, gi) in &g {
        q[i] += cfg.w_yc * c0 * gi;
    }
    q
}

fn fill_q(q: &mut [f64], lay: &Layout, cfg: &MpcConfig, d: &QpData<'_>) {
    q.fill(0.0);
    for k in 1..=lay.n {
        let o = lay.x(k);
        let qk = node_gradient(cfg, k == lay.n, d.refs.at(k), d.refs.yc, &d.lin.x[k]);
        q[o..o + NX].copy_from_slice(qk.as_slice());
    }
    let u0 = lay.u(0);
    q[u0] -= cfg.w_da * d.u_prev[ix::A];
    q[u0 + 1] -= cfg.w_dalpha * d.u_prev[ix::ALPHA];
    for k in 1..=lay.n {
        q[lay.s(k)] = cfg.rho_l1;
    }
}

fn fill_b(b: &mut [f64], lay: &Layout, cfg: &MpcConfig, d: &QpData<'_>) {
    let lin = d.lin;
    let lim = &d.limits;
    for k in 0..lay.n {
        // f̄ − A x̄ − B ū, with x_0 fixed: its A term stays on the right-hand side
        let mut rhs: State = lin.f[k] - lin.b[k] * lin.u[k];
        if k >= 1 {
            for i in 0..NX {
                let mut acc = 0.0;
                for &j in a_cols(i) {
                    acc += lin.a[k][(i, j)] * lin.x[k][j];
                }
                rhs[i] -= acc;
            }
        }
        b[k * NX..(k + 1) * NX].copy_from_slice(rhs.as_slice());
    }
    for k in 1..=lay.n {
        let r = lay.node_row(k);
        let xb = &lin.x[k];
        b[r] = -v_min_at(cfg, xb.as_slice(), &d.refs.goal);
        b[r + 1] = cfg.phi_max;
        b[r + 2] = cfg.phi_max;
        b[r + 3] = lim.omega_max;
        b[r + 4] = lim.omega_max;
        for dd in 5..9 {
            b[r + dd] = lim.wheel_speed;
        }
        let (yc, g) = contact_coordinate(xb.as_slice());
        let c0 = yc - g.iter().map(|&(i, gi)| gi * xb[i]).sum::<f64>();
        b[r + 9] = lim.yc_max - c0;
        b[r + 10] = lim.yc_max + c0;
        b[r + 11] = 0.0;
        b[r + 12] = cfg.v_push_max;
        for j in 0..lay.n_lambda {
            let e = (k - 1) * lay.n_lambda + j;
            let mut lin_part = 0.0;
            if k >= 2 {
                for (i, dx) in lin.lambda_dx[e].iter().enumerate() {
                    lin_part += dx * lin.x[k - 1][i];
                }
            }
            for (l, du) in lin.lambda_du[e].iter().enumerate() {
                lin_part += du * lin.u[k - 1][l];
            }
            // x_0 is fixed: its part of the linearisation is a constant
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

/// The multiple-shooting QP with its persistent Clarabel solver.
pub struct MultipleShootingQp {
    lay: Layout,
    cfg: MpcConfig,
    qp: ClarabelQp,
}

impl std::fmt::Debug for MultipleShootingQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MultipleShootingQp")
            .field("vars", &self.lay.vars())
            .field("rows", &self.lay.rows())
            .field("nnz", &self.qp.nnz())
            .finish()
    }
}

impl MultipleShootingQp {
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

    /// [`Self::new`] with tight tolerances and no deadline: the reference solution
    /// other QP solvers are compared with. Feasibility and absolute gap 1e-12,
    /// relative gap 1e-14, 200 iterations, iterative refinement to 1e-15 in up to 30
    /// steps. Why so tight: the MPC's QPs are degenerate (rows and bounds weakly
    /// active, without strict complementarity), and there an interior point's inputs
    /// converge only as the square root of the gap: at 1e-10 two answers were measured
    /// 2–9e-5 apart with objectives equal to 1e-11 (issue 13's agreement test); the
    /// refinement keeps the static regularisation (1e-8) out of the answer.
    pub fn reference(cfg: &MpcConfig, d: &QpData<'_>) -> Result<Self, MpcError> {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(200)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-14)
            .tol_feas(1e-12)
            .tol_ktratio(1e-8)
            .iterative_refinement_reltol(1e-15)
            .iterative_refinement_abstol(1e-15)
            .iterative_refinement_max_iter(30)
            .build()
            .map_err(|e| MpcError::Solver(format!("settings: {e}")))?;
        let deadline = Arc::new(AtomicU64::new(u64::MAX));
        Self::with_settings(cfg, d, settings, deadline, Instant::now())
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
        let mut rp = Recorder::new(true);
        assemble_p(&mut rp, &lay, cfg, d.lin, d.refs);
        let p = rp.finish(lay.vars(), lay.vars());
        let mut ra = Recorder::new(false);
        assemble_a(&mut ra, &lay, &d.limits, d.lin);
        let a = ra.finish(lay.rows(), lay.vars());
        let mut q = vec![0.0; lay.vars()];
        let mut b = vec![0.0; lay.rows()];
        fill_q(&mut q, &lay, cfg, d);
        fill_b(&mut b, &lay, cfg, d);
        let qp = ClarabelQp::new(p, a, q, b, lay.eq_rows(), settings, deadline, epoch)?
            .with_early_tolerances(cfg.early_qp_tolerances());
        Ok(Self {
            lay,
            cfg: cfg.clone(),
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

    /// Refills the QP for `d` and solves it; the inputs land in `u_out`.
    pub fn solve(&mut self, d: &QpData<'_>, u_out: &mut [Input]) -> Result<QpOutcome, MpcError> {
        let t0 = Instant::now();
        let lay = self.lay;
        let qp = &mut self.qp;
        let mut fp = Filler::new(&qp.p_slots, &mut qp.p_vals);
        assemble_p(&mut fp, &lay, &self.cfg, d.lin, d.refs);
        debug_assert_eq!(fp.count(), qp.p_slots.len());
        let mut fa = Filler::new(&qp.a_slots, &mut qp.a_vals);
        assemble_a(&mut fa, &lay, &d.limits, d.lin);
        debug_assert_eq!(fa.count(), qp.a_slots.len());
        fill_q(&mut qp.q, &lay, &self.cfg, d);
        fill_b(&mut qp.b, &lay, &self.cfg, d);
        let (ok, sol) = qp.solve(t0, d.early)?;
        if ok {
            for (k, u) in u_out.iter_mut().enumerate().take(lay.n) {
                let o = lay.u(k);
                *u = Input::new(sol.x[o], sol.x[o + 1]);
            }
        }
        let mut slack = 0.0f64;
        if ok {
            for k in 1..=lay.n {
                slack = slack.max(sol.x[lay.s(k)]);
            }
        }
        Ok(QpOutcome {
            ok,
            status: sol.status,
            iterations: sol.iterations,
            cost: sol.obj_val,
            max_slack: slack,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_dynamics::{BoxParams, RobotParams};

    /// The QP's pattern leaves out the robot's Jacobian entries outside [`a_cols`] and
    /// [`b_cols`]: they must be exactly zero wherever the model is linearised, for every
    /// sub-step count and friction steepness the configuration allows.
    #[test]
    fn robot_jacobian_structure_is_the_unicycle_s() {
        let robot = RobotParams::default();
        for (substeps, k) in [(None, Some(15.0)), (Some(3), None), (Some(1), Some(50.0))] {
            let cfg = MpcConfig {
                prediction_substeps: substeps,
                prediction_k: k,
                ..MpcConfig::default()
            };
            for swap in [false, true] {
                let model = super::super::prediction_model(&cfg, &BoxParams::paper(), &robot, swap)
                    .expect("model");
                let mut lin = basepush_dynamics::prediction::Linearisation::default();
                for t in 0..40 {
                    let f = t as f64;
                    let x0 = model.pushing_state(
                        [0.3 * f.sin(), -0.2 * f.cos(), 0.37 * f - 3.0],
                        0.02 * (t % 13) as f64,
                        0.3 * (0.7 * f).sin(),
                        0.1 * (1.3 * f).cos(),
                        0.4 * (0.3 * f).sin(),
                    );
                    let u = Input::new(0.4 * (0.9 * f).sin(), 0.8 * (1.7 * f).cos());
                    model.linearise(&x0, &u, &mut lin);
                    for i in 0..5 {
                        for j in 0..NX {
                            if !a_cols(i).contains(&j) {
                                assert_eq!(lin.a[(i, j)], 0.0, "A[{i},{j}] at sample {t}");
                            }
                        }
                        for l in 0..NU {
                            if !b_cols(i).contains(&l) {
                                assert_eq!(lin.b[(i, l)], 0.0, "B[{i},{l}] at sample {t}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn layout_rows_and_columns_are_contiguous() {
        let lay = Layout { n: 3, n_lambda: 2 };
        assert_eq!(lay.x(1), 0);
        assert_eq!(lay.x(3), 22);
        assert_eq!(lay.u(0), 33);
        assert_eq!(lay.s(1), 39);
        assert_eq!(lay.vars(), 42);
        assert_eq!(lay.node_row(1), 33);
        assert_eq!(lay.input_row(0), 33 + 3 * 15);
        assert_eq!(lay.rows(), 33 + 3 * 15 + 12);
    }
}
