//! A primal–dual interior-point solver for optimal-control-structured QPs, each Newton
//! step a Riccati recursion on fixed-size blocks (nalgebra `SMatrix` with compile-time
//! dimensions `NX` states, `NU` inputs). No I/O; nothing allocates after
//! [`Solver::new`]; the same data give the same bits on every run (fixed operation
//! order, no threads, no pivoting that depends on timing).
//!
//! # Problem
//!
//! ```text
//!   min  Σ_{k=0}^{N} ½ x_kᵀ Q_k x_k + u_kᵀ S_k x_k + ½ u_kᵀ R_k u_k + q_kᵀ x_k + r_kᵀ u_k
//!   s.t. x_{k+1} = A_k x_k + B_k u_k + c_k,      x_0 = x̂ (fixed)
//!        lb_k ≤ u_k ≤ ub_k                        (bounds, ±∞ allowed)
//!        C_k x_k + D_k u_k ≤ d_k                  (general rows, m_k per stage)
//! ```
//!
//! (no u_N; its terms are absent). x_0 being fixed, Q_0 and q_0 only shift the
//! objective; every R̄_k of the recursion (see [`lq`]) must be positive definite, which
//! R_k ≻ 0 guarantees with Q_k ⪰ 0: zero-weight states need no regularisation.
//!
//! # Method (Mehrotra predictor–corrector)
//!
//! Every inequality gᵢ(z) = cᵢᵀ z − dᵢ ≤ 0 (a general row or one side of a finite
//! bound) gets a slack tᵢ > 0 and a multiplier λᵢ > 0; the dynamics get multipliers
//! π_{k+1}. With r_p = c_iᵀ z + t_i − d_i, the dynamics defects e_k and
//! μ = tᵀλ / m, one iteration is:
//!
//! 1. the Newton system of the KKT conditions with tᵢλᵢ = σμ, t and λ eliminated
//!    (Δt = −r_p − cᵀΔz, Δλ = (λ r_p − r_c + λ cᵀΔz)/t), is the LQ problem of [`lq`]
//!    with the Hessian H + Σᵢ (λᵢ/tᵢ) cᵢ cᵢᵀ and the linear term
//!    ĝ = ∇f(z) + Σᵢ cᵢ (λᵢ + (λᵢ r_p,i − r_c,i)/tᵢ); its multipliers are the new π;
//! 2. predictor: r_c = t∘λ; the largest step α_a ≤ 1 keeping t, λ ≥ 0, the
//!    centring σ = (μ_a/μ)³ with μ_a the complementarity after that step;
//! 3. corrector: r_c = t∘λ + Δt_a∘Δλ_a − σμ, same factorisation;
//! 4. one step α = min(1, τ α_max) (τ = 0.995) for all of z, π, t, λ.
//!
//! The iterate starts from the caller's inputs with the states simulated through the
//! linear dynamics (so it is dynamically feasible and stays so up to rounding),
//! t = max(d − cᵀz, t_min), λ = λ₀. With `warm_start`, after a solve that ended
//! `Solved` or `AlmostSolved`, the multipliers start from the last solve's instead:
//! the MPC's successive QPs (the second SQP iteration, the next cycle) have nearly the
//! same active rows, and their multipliers start close to the answer. The row and
//! bound layout must not change between the solves. The start is kept close to the
//! boundary, so that the duality gap starts small:
//!
//! ```text
//!   rows:    t = max(d − cᵀz, φ),        λ = max(λ_last, μ_w / t)
//!   bounds:  t = max(u − lb, φ_b) (…),   λ = max(λ_last, μ_w / t)
//! ```
//!
//! (φ = `warm_floor`, φ_b = `warm_bound_floor`, μ_w = `warm_mu`). Floors on λ of the
//! order of λ₀ would lift every inactive row's product tλ to O(1) and the gap with it
//! (measured on the MPC's QPs: from 0.06 at the last solve's end to 430). Where the
//! active set has moved, such a start is poorly centred and the first step is short:
//! when it is shorter than `warm_restart_step`, the step is not taken and the
//! iteration restarts from the cautious floors t ≥ φ, λ ≥ φ λ₀ (the iteration counts).
//!
//! The dynamics' multipliers π are not stepped: every iteration sets them from the
//! states' stationarity, backward, π_k = ∇_{x_k} f + A_kᵀ π_{k+1} + Σᵢ λᵢ cₓ,ᵢ (rows of
//! stage k), so the states' dual residual is zero and the inputs' shows the error.
//! Why: π_{k+1} = P_{k+1} Δx_{k+1} + p_{k+1} from the Newton step carries rounding of
//! ε ‖P‖ ‖Δx‖, and ‖P‖ reaches 10¹² near the optimum, where the barrier weights of the
//! active rows dominate; the dual residual then grew instead of converging. It stops when the primal residual ‖r_p, e‖∞ ≤
//! `tol_feas` (1 + ‖d‖∞), the dual residual ‖∇f + Eᵀπ + Cᵀλ‖∞ ≤ `tol_feas` (1 + ‖g‖∞)
//! and the duality measure m μ ≤ max(`tol_gap_abs`, `tol_gap_rel` |f|); at the
//! iteration cap; or when the `stop` callback, asked at the top of each iteration with
//! the iterations done, says so (the deadline, or a recorded iteration count on
//! replay).
//!
//! Near the optimum the barrier weights λᵢ/tᵢ of active rows reach 10¹² and more, and
//! the Riccati recursion loses definiteness in rounding before very tight tolerances
//! are met (the Cholesky of R̄ fails, or the step collapses). Then, as Clarabel does,
//! the solve ends with [`Status::AlmostSolved`] at the current iterate if it meets the
//! reduced tolerances (`reduced_tol_feas`, `reduced_tol_gap_abs`/`_rel`, in the same
//! forms as above); otherwise with the error.
//!
//! Before that, the error shows in the dual residual: eliminating Δt, Δλ with
//! weights λ/t of 10¹² and more loses digits in the stationarity rows (Δλᵢ = wᵢ cᵢᵀΔz
//! − … amplifies the rounding of cᵢᵀΔz), and the residual grows while the gap falls.
//! With `refine_steps` > 0, each direction gets that many steps of iterative
//! refinement on the unreduced Newton system: the rows', bounds' and complementarity
//! equations hold by construction, π' is set backward from the states' rows, the
//! inputs' rows keep a residual ρ, and the correction solves the same factorisation
//! with linear terms (0, ρ) and zero defects. Measured on the MPC's QPs at 1e-12: the
//! dual residual stays at 10⁻¹² where it grew to 10⁻⁴ unrefined. It costs one vector
//! recursion per step, and the MPC's tolerances (1e-4 … 1e-6) do not need it.

mod kernels;
pub mod lq;

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

pub use lq::Singular;

/// Why a QP could not be solved.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum SolveError {
    /// A matrix or vector entry of the data is NaN or infinite (bounds may be ±∞).
    #[error("non-finite {what} at stage {stage}")]
    NonFinite {
        /// Which data.
        what: &'static str,
        /// The stage.
        stage: usize,
    },
    /// A lower bound above its upper bound (or a NaN bound): no input satisfies it.
    #[error("infeasible bound at stage {stage}, input {index}: {lb} > {ub}")]
    InfeasibleBound {
        /// The stage.
        stage: usize,
        /// The input.
        index: usize,
        /// Lower bound.
        lb: f64,
        /// Upper bound.
        ub: f64,
    },
    /// A Newton system's stage block is not positive definite.
    #[error("singular stage block at stage {}", .0.stage)]
    Singular(Singular),
    /// The iterate became non-finite.
    #[error("numerical breakdown at iteration {iteration}")]
    Breakdown {
        /// The iteration.
        iteration: u32,
    },
}

/// How a solve ended (when it returned an iterate).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Converged to the tolerances.
    Solved,
    /// The iteration cap was reached first.
    MaxIterations,
    /// The `stop` callback ended it.
    Stopped,
    /// Numerical trouble (a singular Newton system or a collapsed step) ended it at an
    /// iterate that meets the reduced tolerances.
    AlmostSolved,
}

/// What a solve gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Info {
    /// How it ended.
    pub status: Status,
    /// Newton steps taken.
    pub iterations: u32,
    /// Objective at the returned iterate.
    pub objective: f64,
    /// Primal residual (∞-norm) at the returned iterate.
    pub primal_residual: f64,
    /// Dual residual (∞-norm).
    pub dual_residual: f64,
    /// Complementarity m μ.
    pub gap: f64,
}

/// Settings (`Default`: the values documented on each field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Iteration cap. Default 30.
    pub max_iter: u32,
    /// Primal and dual feasibility tolerance (relative to 1 + data scale). Default 1e-6.
    pub tol_feas: f64,
    /// Absolute duality-gap tolerance. Default 1e-6.
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance. Default 1e-6.
    pub tol_gap_rel: f64,
    /// Smallest initial slack. Default 1.
    pub t_min: f64,
    /// Initial multiplier. Default 1.
    pub lambda0: f64,
    /// Fraction of the step to the boundary. Default 0.995.
    pub tau: f64,
    /// Feasibility tolerance an iterate must meet to count as
    /// [`Status::AlmostSolved`] when numerical trouble ends a solve. Default 1e-4
    /// (Clarabel's `reduced_tol_feas`).
    pub reduced_tol_feas: f64,
    /// Absolute duality-gap tolerance of [`Status::AlmostSolved`]. Default 5e-5.
    pub reduced_tol_gap_abs: f64,
    /// Relative duality-gap tolerance of [`Status::AlmostSolved`]. Default 5e-5.
    pub reduced_tol_gap_rel: f64,
    /// Start from the multipliers of the last solve (if it ended `Solved` or
    /// `AlmostSolved`) instead of λ₀. Default false.
    pub warm_start: bool,
    /// A warm start's smallest row slack; after a restart also its smallest bound
    /// slack, and (times λ₀) smallest multiplier. Default 3e-3.
    pub warm_floor: f64,
    /// A warm start's smallest bound slack. Default 1e-5.
    pub warm_bound_floor: f64,
    /// A warm start's smallest complementarity product tλ of each pair. Default 1e-4.
    pub warm_mu: f64,
    /// A warm start whose first step is shorter than this restarts from the cautious
    /// floors (see the module documentation); 0 never restarts. Default 0.2.
    pub warm_restart_step: f64,
    /// Steps of iterative refinement of each Newton direction on the unreduced
    /// system (see the module documentation). Default 0: at the MPC's tolerances
    /// (1e-4 … 1e-6) the reduced solve is accurate enough; tolerances of 1e-10 and
    /// tighter need 1–3.
    pub refine_steps: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iter: 30,
            tol_feas: 1e-6,
            tol_gap_abs: 1e-6,
            tol_gap_rel: 1e-6,
            t_min: 1.0,
            lambda0: 1.0,
            tau: 0.995,
            reduced_tol_feas: 1e-4,
            reduced_tol_gap_abs: 5e-5,
            reduced_tol_gap_rel: 5e-5,
            warm_start: false,
            warm_floor: 3e-3,
            warm_bound_floor: 1e-5,
            warm_mu: 1e-4,
            warm_restart_step: 0.2,
            refine_steps: 0,
        }
    }
}

impl Settings {
    /// The tolerances of Clarabel's reference solve
    /// (`MultipleShootingQp::reference`): feasibility and absolute gap 1e-12, relative
    /// gap 1e-14, up to 200 iterations, with 3 steps of iterative refinement (without
    /// them the dual residual grows near the optimum where λ/t reaches 1e15). For
    /// tests that compare the two solvers' answers, not for the MPC.
    pub fn reference() -> Self {
        Self {
            max_iter: 200,
            tol_feas: 1e-12,
            tol_gap_abs: 1e-12,
            tol_gap_rel: 1e-14,
            refine_steps: 3,
            ..Self::default()
        }
    }
}

/// The data of one QP, pre-sized at construction and refilled in place.
///
/// `NA` ≤ `NX` states are propagated by the dynamics: A_k is zero outside its leading
/// `NA` × `NA` block, which alone is stored (see [`lq`]); the trailing states are set
/// by B_k u_k + c_k. The default `NA = NX` is the general problem.
#[derive(Debug, Clone)]
pub struct Problem<const NX: usize, const NU: usize, const NA: usize = NX> {
    n: usize,
    /// x̂ = x_0.
    pub x0: SVector<f64, NX>,
    /// Q_k, k = 0 … N.
    pub q: Vec<SMatrix<f64, NX, NX>>,
    /// S_k, k < N.
    pub s: Vec<SMatrix<f64, NU, NX>>,
    /// R_k, k < N.
    pub r: Vec<SMatrix<f64, NU, NU>>,
    /// q_k, k = 0 … N.
    pub qv: Vec<SVector<f64, NX>>,
    /// r_k, k < N.
    pub rv: Vec<SVector<f64, NU>>,
    /// The leading `NA` × `NA` block of A_k, k < N.
    pub a: Vec<SMatrix<f64, NA, NA>>,
    /// B_k, k < N.
    pub b: Vec<SMatrix<f64, NX, NU>>,
    /// c_k, k < N.
    pub c: Vec<SVector<f64, NX>>,
    /// Lower input bounds, k < N (−∞: none).
    pub lb: Vec<SVector<f64, NU>>,
    /// Upper input bounds, k < N (+∞: none).
    pub ub: Vec<SVector<f64, NU>>,
    row_start: Vec<usize>,
    /// Row i's state coefficients (C_k rows, all stages concatenated).
    pub cx: Vec<SVector<f64, NX>>,
    /// Row i's input coefficients (D_k rows; ignored at stage N).
    pub cu: Vec<SVector<f64, NU>>,
    /// Row i's right-hand side.
    pub d: Vec<f64>,
}

impl<const NX: usize, const NU: usize, const NA: usize> Problem<NX, NU, NA> {
    /// Zeroed data for horizon `n` with `rows[k]` general rows at stage k
    /// (`rows.len() == n + 1`), no bounds.
    pub fn new(rows: &[usize]) -> Self {
        const { assert!(NA <= NX, "the propagated states are a part of the state") };
        let n = rows.len().saturating_sub(1);
        let mut row_start = Vec::with_capacity(n + 2);
        row_start.push(0);
        for &m in rows {
            let last = row_start[row_start.len() - 1];
            row_start.push(last + m);
        }
        let m = row_start[n + 1];
        Self {
            n,
            x0: SVector::zeros(),
            q: vec![SMatrix::zeros(); n + 1],
            s: vec![SMatrix::zeros(); n],
            r: vec![SMatrix::zeros(); n],
            qv: vec![SVector::zeros(); n + 1],
            rv: vec![SVector::zeros(); n],
            a: vec![SMatrix::zeros(); n],
            b: vec![SMatrix::zeros(); n],
            c: vec![SVector::zeros(); n],
            lb: vec![SVector::repeat(f64::NEG_INFINITY); n],
            ub: vec![SVector::repeat(f64::INFINITY); n],
            row_start,
            cx: vec![SVector::zeros(); m],
            cu: vec![SVector::zeros(); m],
            d: vec![0.0; m],
        }
    }

    /// Horizon N.
    pub fn horizon(&self) -> usize {
        self.n
    }

    /// The rows of stage k (indices into `cx`, `cu`, `d`).
    pub fn rows(&self, k: usize) -> std::ops::Range<usize> {
        self.row_start[k]..self.row_start[k + 1]
    }

    /// The objective at (x, u).
    pub fn objective(&self, x: &[SVector<f64, NX>], u: &[SVector<f64, NU>]) -> f64 {
        let mut f = 0.0;
        for k in 0..=self.n {
            f += 0.5 * x[k].dot(&(self.q[k] * x[k])) + self.qv[k].dot(&x[k]);
            if k < self.n {
                f += u[k].dot(&(self.s[k] * x[k]))
                    + 0.5 * u[k].dot(&(self.r[k] * u[k]))
                    + self.rv[k].dot(&u[k]);
            }
        }
        f
    }

    /// Scales every general row to unit ∞-norm: (cᵢ, dᵢ) ← (cᵢ, dᵢ) / ‖cᵢ‖∞ (rows of
    /// zeros stay). The feasible set and the primal solution are unchanged; the row
    /// multipliers come out multiplied by the norms. Why: linearisations about a plan
    /// far from the solution give rows with coefficients of 10⁹ and more (the contact
    /// force's sensitivity); the dual residual Σ cᵢ λᵢ of such rows cannot get below
    /// ‖c‖ ‖λ‖ ε in double precision (about 10⁻⁴ there), so the tolerances would be
    /// out of reach, and their barrier terms λ/t · c cᵀ would dwarf the rest of the
    /// Newton system. (Clarabel equilibrates its data for the same reasons.)
    pub fn scale_rows(&mut self) {
        for k in 0..=self.n {
            for i in self.rows(k) {
                let mut norm = self.cx[i].amax();
                if k < self.n {
                    norm = norm.max(self.cu[i].amax());
                }
                if norm > 0.0 && norm.is_finite() {
                    let inv = 1.0 / norm;
                    self.cx[i] *= inv;
                    self.cu[i] *= inv;
                    self.d[i] *= inv;
                }
            }
        }
    }

    /// Checks the data: finite (bounds may be infinite) and lb ≤ ub.
    pub fn check(&self) -> Result<(), SolveError> {
        let fin = |ok: bool, what, stage| {
            if ok {
                Ok(())
            } else {
                Err(SolveError::NonFinite { what, stage })
            }
        };
        let all = |it: &[f64]| it.iter().all(|v| v.is_finite());
        fin(all(self.x0.as_slice()), "x0", 0)?;
        for k in 0..=self.n {
            fin(all(self.q[k].as_slice()), "Q", k)?;
            fin(all(self.qv[k].as_slice()), "q", k)?;
            for i in self.rows(k) {
                fin(all(self.cx[i].as_slice()), "row", k)?;
                fin(k == self.n || all(self.cu[i].as_slice()), "row", k)?;
                fin(self.d[i].is_finite(), "row bound", k)?;
            }
            if k == self.n {
                break;
            }
            fin(all(self.s[k].as_slice()), "S", k)?;
            fin(all(self.r[k].as_slice()), "R", k)?;
            fin(all(self.rv[k].as_slice()), "r", k)?;
            fin(all(self.a[k].as_slice()), "A", k)?;
            fin(all(self.b[k].as_slice()), "B", k)?;
            fin(all(self.c[k].as_slice()), "c", k)?;
            for j in 0..NU {
                let (lb, ub) = (self.lb[k][j], self.ub[k][j]);
                if lb.is_nan()
                    || ub.is_nan()
                    || lb > ub
                    || lb == f64::INFINITY
                    || ub == f64::NEG_INFINITY
                {
                    return Err(SolveError::InfeasibleBound {
                        stage: k,
                        index: j,
                        lb,
                        ub,
                    });
                }
            }
        }
        Ok(())
    }
}

mod dispatch;
mod ipm;
mod row_pattern;
pub use dispatch::Kernel;
pub use ipm::Solver;

#[cfg(test)]
mod tests;
