//! The Clarabel side of the MPC's QPs, shared by both formulations: the settings of a
//! persistent solver, its deadline callback, the accounting of where solve time goes,
//! and [`ClarabelQp`], which holds the recorded value slots and buffers that the
//! formulations' assemblers refill and hands them to the solver.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolution, DefaultSolver, IPSolver,
    SolverStatus, SupportedConeT,
};

use super::MpcError;
use super::ocp::{MpcConfig, QpTolerances};

/// Clarabel settings for a persistent solver that accepts in-place updates.
pub(crate) fn settings(cfg: &MpcConfig) -> Result<DefaultSettings<f64>, MpcError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(cfg.qp_max_iter)
        // an SQP step needs a good direction, not a converged QP: looser tolerances
        // save interior-point iterations (each costs one KKT factorisation)
        .tol_gap_abs(QpTolerances::LAST.gap_abs)
        .tol_gap_rel(QpTolerances::LAST.gap_rel)
        .tol_feas(QpTolerances::LAST.feas)
        .tol_ktratio(1e-5)
        // iterative refinement re-solves every KKT system up to 10 times (a KKT product
        // and two triangular solves each) to reach 1e-13: about half of the solve time
        // here (`basepush bench mpc`: 9.3 → 4.8 ms p50 per step, same iteration counts;
        // eval --tasks 20 --seed 1: same success). The static and dynamic
        // regularisation (1e-8, 2e-7) perturb the step far below the SQP's needs.
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| MpcError::Solver(format!("settings: {e}")))
}

/// A termination callback that stops the solver at the deadline or iteration cap
/// stored in `deadline` (see `super::stop_now`).
pub(crate) fn deadline_callback(
    deadline: Arc<AtomicU64>,
    epoch: Instant,
) -> impl FnMut(&clarabel::solver::DefaultInfo<f64>) -> bool + Send + Sync + 'static {
    move |info| super::stop_now(deadline.load(Ordering::Relaxed), epoch, info.iterations)
}

/// Where the QP solves' time went, summed over every solve since start-up (take the
/// difference of two readings for one MPC step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct QpTiming {
    /// QP solves.
    pub solves: u64,
    /// Interior-point iterations.
    pub iterations: u64,
    /// Building the QP's data in place (condensing included), ns.
    pub refill_ns: u64,
    /// Clarabel's `update_*` and `solve()`, ns.
    pub clarabel_ns: u64,
    /// Of which Clarabel's KKT updates (numeric LDL factorisations), ns.
    pub factor_ns: u64,
    /// Of which Clarabel's KKT solves (triangular solves, iterative refinement), ns.
    pub kkt_solve_ns: u64,
    /// Non-zeros of the KKT matrix and of its LDL factor L (last solve; not summed).
    pub kkt_nnz: (usize, usize),
}

impl QpTiming {
    /// `self − earlier`, field by field.
    pub fn since(&self, earlier: &Self) -> Self {
        Self {
            solves: self.solves - earlier.solves,
            iterations: self.iterations - earlier.iterations,
            refill_ns: self.refill_ns - earlier.refill_ns,
            clarabel_ns: self.clarabel_ns - earlier.clarabel_ns,
            factor_ns: self.factor_ns - earlier.factor_ns,
            kkt_solve_ns: self.kkt_solve_ns - earlier.kkt_solve_ns,
            kkt_nnz: self.kkt_nnz,
        }
    }

    /// Adds one solve: `refill` and `clarabel` wall times, and the split Clarabel's own
    /// timers recorded for it.
    fn add(&mut self, solver: &DefaultSolver<f64>, refill_ns: u64, clarabel_ns: u64) {
        let ns = |path: &[&str]| {
            solver
                .timers
                .as_ref()
                .and_then(|t| t.elapsed_of(path))
                .map_or(0, |d| d.as_nanos() as u64)
        };
        self.solves += 1;
        self.iterations += u64::from(solver.solution.iterations);
        self.refill_ns += refill_ns;
        self.clarabel_ns += clarabel_ns;
        self.factor_ns += ns(&["solve", "IP iteration", "kkt update"]);
        self.kkt_solve_ns += ns(&["solve", "IP iteration", "kkt solve"]);
        let ls = &solver.info.linsolver;
        self.kkt_nnz = (ls.nnzA, ls.nnzL);
    }
}

/// Interprets a Clarabel status: can its iterate be used?
pub(crate) fn usable(status: SolverStatus) -> bool {
    matches!(
        status,
        SolverStatus::Solved
            | SolverStatus::AlmostSolved
            | SolverStatus::MaxIterations
            | SolverStatus::MaxTime
            | SolverStatus::CallbackTerminated
            | SolverStatus::InsufficientProgress
    )
}

/// A QP with a fixed pattern and its persistent Clarabel solver. The formulations
/// refill `p_vals`, `a_vals`, `q` and `b` in place through the recorded slots
/// (see [`super::pattern`]); [`ClarabelQp::solve`] hands them over and solves, without
/// allocating.
pub(crate) struct ClarabelQp {
    /// Slot of each recorded P entry in `p_vals`.
    pub(crate) p_slots: Vec<usize>,
    /// Slot of each recorded A entry in `a_vals`.
    pub(crate) a_slots: Vec<usize>,
    /// P's values (upper triangle, CSC order).
    pub(crate) p_vals: Vec<f64>,
    /// A's values (CSC order).
    pub(crate) a_vals: Vec<f64>,
    /// The linear cost.
    pub(crate) q: Vec<f64>,
    /// The constraints' right-hand side.
    pub(crate) b: Vec<f64>,
    solver: DefaultSolver<f64>,
    timing: QpTiming,
    /// The tolerances of a last QP (the settings') and of an early one
    /// ([`ClarabelQp::with_early_tolerances`]; the same by default).
    tol_last: QpTolerances,
    tol_early: QpTolerances,
    /// Whether the solver holds `tol_early` now.
    early_now: bool,
}

impl ClarabelQp {
    /// The solver of the problem (P, q, A, b) whose first `eq_rows` rows are equalities
    /// and the rest inequalities A w ≤ b, stopped by `deadline` (see
    /// [`deadline_callback`]). Clarabel equilibrates once, on these values.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        (p, p_slots): (CscMatrix<f64>, Vec<usize>),
        (a, a_slots): (CscMatrix<f64>, Vec<usize>),
        q: Vec<f64>,
        b: Vec<f64>,
        eq_rows: usize,
        settings: DefaultSettings<f64>,
        deadline: Arc<AtomicU64>,
        epoch: Instant,
    ) -> Result<Self, MpcError> {
        let mut cones = Vec::with_capacity(2);
        if eq_rows > 0 {
            cones.push(SupportedConeT::ZeroConeT(eq_rows));
        }
        cones.push(SupportedConeT::NonnegativeConeT(b.len() - eq_rows));
        let tol_last = QpTolerances {
            gap_abs: settings.tol_gap_abs,
            gap_rel: settings.tol_gap_rel,
            feas: settings.tol_feas,
        };
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
            .map_err(|e| MpcError::Solver(format!("setup: {e}")))?;
        solver.set_termination_callback(deadline_callback(deadline, epoch));
        Ok(Self {
            p_slots,
            a_slots,
            p_vals: p.nzval,
            a_vals: a.nzval,
            q,
            b,
            solver,
            timing: QpTiming::default(),
            tol_last,
            tol_early: tol_last,
            early_now: false,
        })
    }

    /// Early QPs (`solve(.., true)`) are solved to `tol` instead of the settings'.
    pub(crate) fn with_early_tolerances(mut self, tol: QpTolerances) -> Self {
        self.tol_early = tol;
        self
    }

    /// Non-zeros of P (upper) and A.
    pub(crate) fn nnz(&self) -> (usize, usize) {
        (self.p_vals.len(), self.a_vals.len())
    }

    /// Where the solves' time went since start-up.
    pub(crate) fn timing(&self) -> QpTiming {
        self.timing
    }

    /// Hands the refilled values to Clarabel and solves; `refill_start` is when the
    /// refill began (for [`QpTiming::refill_ns`]); `early`: an SQP step's QP before
    /// its last, solved to the early tolerances. Returns whether the iterate is
    /// usable (a usable status, all finite) and the solution.
    pub(crate) fn solve(
        &mut self,
        refill_start: Instant,
        early: bool,
    ) -> Result<(bool, &DefaultSolution<f64>), MpcError> {
        let t1 = Instant::now();
        if early != self.early_now {
            let t = if early { self.tol_early } else { self.tol_last };
            self.solver.set_tolerances(t.gap_abs, t.gap_rel, t.feas);
            self.early_now = early;
        }
        let err = |e: clarabel::solver::DataUpdateError| MpcError::Solver(format!("update: {e}"));
        self.solver.update_P(&self.p_vals).map_err(err)?;
        self.solver.update_A(&self.a_vals).map_err(err)?;
        self.solver.update_q(&self.q).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.solve();
        self.timing.add(
            &self.solver,
            t1.duration_since(refill_start).as_nanos() as u64,
            t1.elapsed().as_nanos() as u64,
        );
        let sol = &self.solver.solution;
        let ok = usable(sol.status) && sol.x.iter().all(|v| v.is_finite());
        Ok((ok, sol))
    }
}
