//! The interior-point iteration of [`super`]: iterates, residuals, the two
//! right-hand sides of each Newton system and the step.

use nalgebra::{SMatrix, SVector};

use super::dispatch::Kernel;
use super::lq::{Lq, LqData, a_is_decoupled, a_mul, a_tr_mul};
use super::row_pattern::RowPattern;
use super::{Info, Problem, Settings, SolveError, Status};

mod pairs;
mod refine;

/// The solver's iterate and workspace for one horizon and row layout.
///
/// `NR` ≤ `NA`: where a problem's dynamics leave the first `NR` states independent of
/// the others (every A_k[..NR, NR..NA] zero, checked at each solve), the Riccati
/// factorisation skips the products with that zero block (see [`super::lq`]); the
/// default 0 never does.
#[derive(Debug, Clone)]
pub struct Solver<const NX: usize, const NU: usize, const NA: usize = NX, const NR: usize = 0> {
    settings: Settings,
    n: usize,
    x: Vec<SVector<f64, NX>>,
    u: Vec<SVector<f64, NU>>,
    pi: Vec<SVector<f64, NX>>,
    /// Row slacks and multipliers.
    t: Vec<f64>,
    lam: Vec<f64>,
    /// Bound slacks and multipliers (lower, upper), and 1/0 masks of finite bounds.
    tl: Vec<SVector<f64, NU>>,
    tu: Vec<SVector<f64, NU>>,
    ll: Vec<SVector<f64, NU>>,
    lu: Vec<SVector<f64, NU>>,
    ml: Vec<SVector<f64, NU>>,
    mu: Vec<SVector<f64, NU>>,
    /// Residuals.
    rp: Vec<f64>,
    rpl: Vec<SVector<f64, NU>>,
    rpu: Vec<SVector<f64, NU>>,
    e: Vec<SVector<f64, NX>>,
    gx: Vec<SVector<f64, NX>>,
    gu: Vec<SVector<f64, NU>>,
    /// Linear terms of the Newton system.
    hx: Vec<SVector<f64, NX>>,
    hu: Vec<SVector<f64, NU>>,
    /// Directions (π: the Newton system's multipliers, i.e. the new π).
    dx: Vec<SVector<f64, NX>>,
    du: Vec<SVector<f64, NU>>,
    dt: Vec<f64>,
    dlam: Vec<f64>,
    dtl: Vec<SVector<f64, NU>>,
    dtu: Vec<SVector<f64, NU>>,
    dll: Vec<SVector<f64, NU>>,
    dlu: Vec<SVector<f64, NU>>,
    /// Iterative refinement: the stationarity residual of the Newton system at the
    /// direction (inputs), zero linear terms and defects, and the correction.
    ref_ru: Vec<SVector<f64, NU>>,
    ref_zx: Vec<SVector<f64, NX>>,
    ref_dx: Vec<SVector<f64, NX>>,
    ref_du: Vec<SVector<f64, NU>>,
    /// Predictor products Δt∘Δλ.
    aff: Vec<f64>,
    affl: Vec<SVector<f64, NU>>,
    affu: Vec<SVector<f64, NU>>,
    /// The rows' non-zero patterns of the current solve.
    pattern: Vec<RowPattern<NX, NU>>,
    kkt: LqData<NX, NU>,
    lq: Lq<NX, NU, NA>,
    kernel: Kernel,
    /// Whether the current problem's A_k[..NR, NR..NA] are all zero.
    decoupled: bool,
    /// Whether the last solve left an iterate to warm-start from.
    warm_ok: bool,
    /// The template's multipliers (rows, lower and upper bounds; see
    /// [`Solver::keep_template`]), and whether there is one.
    tpl_lam: Vec<f64>,
    tpl_ll: Vec<SVector<f64, NU>>,
    tpl_lu: Vec<SVector<f64, NU>>,
    tpl_ok: bool,
}

impl<const NX: usize, const NU: usize, const NA: usize> Solver<NX, NU, NA> {
    /// A solver for problems shaped like `p` (horizon and rows per stage).
    pub fn new(p: &Problem<NX, NU, NA>, settings: Settings) -> Self {
        Self::decoupled(p, settings)
    }
}

impl<const NX: usize, const NU: usize, const NA: usize, const NR: usize> Solver<NX, NU, NA, NR> {
    /// A solver for problems shaped like `p` whose first `NR` states are usually
    /// independent of the others (see [`Solver`]).
    pub fn decoupled(p: &Problem<NX, NU, NA>, settings: Settings) -> Self {
        const { assert!(NX <= 256 && NU <= 256, "row patterns index with u8") };
        let n = p.horizon();
        let m = p.d.len();
        let vx = || vec![SVector::<f64, NX>::zeros(); n + 1];
        let vu = || vec![SVector::<f64, NU>::zeros(); n];
        Self {
            settings,
            n,
            x: vx(),
            u: vu(),
            pi: vx(),
            t: vec![0.0; m],
            lam: vec![0.0; m],
            tl: vu(),
            tu: vu(),
            ll: vu(),
            lu: vu(),
            ml: vu(),
            mu: vu(),
            rp: vec![0.0; m],
            rpl: vu(),
            rpu: vu(),
            e: vec![SVector::zeros(); n],
            gx: vx(),
            gu: vu(),
            hx: vx(),
            hu: vu(),
            dx: vx(),
            du: vu(),
            dt: vec![0.0; m],
            dlam: vec![0.0; m],
            dtl: vu(),
            dtu: vu(),
            dll: vu(),
            dlu: vu(),
            ref_ru: vu(),
            ref_zx: vx(),
            ref_dx: vx(),
            ref_du: vu(),
            aff: vec![0.0; m],
            affl: vu(),
            affu: vu(),
            pattern: vec![RowPattern::EMPTY; m],
            kkt: LqData::new(n),
            lq: Lq::new(n),
            kernel: Kernel::detect(),
            decoupled: false,
            warm_ok: false,
            tpl_lam: vec![0.0; m],
            tpl_ll: vu(),
            tpl_lu: vu(),
            tpl_ok: false,
        }
    }

    /// The settings.
    pub fn settings_mut(&mut self) -> &mut Settings {
        &mut self.settings
    }

    /// States x_0 … x_N of the last solve.
    pub fn x(&self) -> &[SVector<f64, NX>] {
        &self.x
    }

    /// Inputs u_0 … u_{N−1} of the last solve.
    pub fn u(&self) -> &[SVector<f64, NU>] {
        &self.u
    }

    /// Multipliers of the general rows of the last solve, of the rows as passed (a
    /// caller that scaled them, as the MPC's stage form does, gets the scaled rows').
    pub fn row_multipliers(&self) -> &[f64] {
        &self.lam
    }

    /// Solves `p` from the inputs `u_init` (states simulated from them); `stop` is
    /// asked before every iteration with the iterations done. `p` must have the shape
    /// the solver was built for.
    pub fn solve(
        &mut self,
        p: &Problem<NX, NU, NA>,
        u_init: &[SVector<f64, NU>],
        stop: impl FnMut(u32) -> bool,
    ) -> Result<Info, SolveError> {
        let r = match self.kernel {
            Kernel::Baseline => self.solve_inline(p, u_init, stop),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2` is only set when the CPU has AVX2
            Kernel::Avx2 => unsafe { self.solve_avx2(p, u_init, stop) },
        };
        self.warm_ok =
            matches!(&r, Ok(i) if matches!(i.status, Status::Solved | Status::AlmostSolved));
        r
    }

    /// Whether the next solve starts warm.
    fn warm_now(&self) -> bool {
        self.settings.warm_start && self.warm_ok
    }

    /// The next solve starts cold, from λ₀, even with `warm_start` set.
    pub fn forget_warm_start(&mut self) {
        self.warm_ok = false;
    }

    /// Keeps the last solve's multipliers as the template that
    /// [`Solver::start_from_template`] restores (nothing when the last solve left no
    /// iterate to warm-start from). Copies into buffers sized at construction.
    pub fn keep_template(&mut self) {
        self.tpl_ok = self.warm_ok;
        if self.tpl_ok {
            self.tpl_lam.copy_from_slice(&self.lam);
            self.tpl_ll.copy_from_slice(&self.ll);
            self.tpl_lu.copy_from_slice(&self.lu);
        }
    }

    /// The next solve warm-starts from the template's multipliers (with `warm_start`
    /// set), or starts cold when there is none.
    pub fn start_from_template(&mut self) {
        self.warm_ok = self.tpl_ok;
        if self.tpl_ok {
            self.lam.copy_from_slice(&self.tpl_lam);
            self.ll.copy_from_slice(&self.tpl_ll);
            self.lu.copy_from_slice(&self.tpl_lu);
        }
    }

    /// The build of the iteration that runs (chosen from the CPU at construction).
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Runs `kernel`'s build from now on, if this CPU has it (returns whether it does).
    /// The builds give the same bits; this is for the tests and benches that show it.
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        let ok = Kernel::available().contains(&kernel);
        if ok {
            self.kernel = kernel;
        }
        ok
    }

    /// [`Self::solve_inline`] compiled for AVX2 (everything it calls is inlined into it).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2(
        &mut self,
        p: &Problem<NX, NU, NA>,
        u_init: &[SVector<f64, NU>],
        stop: impl FnMut(u32) -> bool,
    ) -> Result<Info, SolveError> {
        self.solve_inline(p, u_init, stop)
    }

    #[inline(always)]
    fn solve_inline(
        &mut self,
        p: &Problem<NX, NU, NA>,
        u_init: &[SVector<f64, NU>],
        mut stop: impl FnMut(u32) -> bool,
    ) -> Result<Info, SolveError> {
        p.check()?;
        debug_assert_eq!(p.horizon(), self.n);
        debug_assert_eq!(p.d.len(), self.t.len());
        let warm = self.warm_now();
        self.decoupled = NR > 0 && p.a.iter().all(a_is_decoupled::<NA, NR>);
        self.init(p, u_init, warm);
        let (dscale, gscale) = scales(p);
        let mut iter = 0u32;
        loop {
            let (rp, rd, gap, m) = self.residuals(p);
            let obj = self.objective(p);
            if !(rp.is_finite() && rd.is_finite() && gap.is_finite() && obj.is_finite()) {
                return Err(SolveError::Breakdown { iteration: iter });
            }
            let s = &self.settings;
            let converged = rp <= s.tol_feas * dscale
                && rd <= s.tol_feas * gscale
                && gap <= s.tol_gap_abs.max(s.tol_gap_rel * obj.abs());
            let status = if converged {
                Some(Status::Solved)
            } else if iter >= s.max_iter {
                Some(Status::MaxIterations)
            } else if stop(iter) {
                Some(Status::Stopped)
            } else {
                None
            };
            if let Some(status) = status {
                return Ok(Info {
                    status,
                    iterations: iter,
                    objective: obj,
                    primal_residual: rp,
                    dual_residual: rd,
                    gap,
                });
            }
            let mu = if m > 0 { gap / m as f64 } else { 0.0 };
            // the iterate as the answer if numerical trouble ends the solve here
            let almost = |s: &Settings| {
                (rp <= s.reduced_tol_feas * dscale
                    && rd <= s.reduced_tol_feas * gscale
                    && gap <= s.reduced_tol_gap_abs.max(s.reduced_tol_gap_rel * obj.abs()))
                .then_some(Info {
                    status: Status::AlmostSolved,
                    iterations: iter,
                    objective: obj,
                    primal_residual: rp,
                    dual_residual: rd,
                    gap,
                })
            };
            if let Err(e) = self.factor(p) {
                return almost(&self.settings).ok_or(SolveError::Singular(e));
            }
            // predictor
            self.rhs(p, None);
            self.direction(p, None);
            self.refine(p);
            let alpha_a = self.step_to_boundary(1.0);
            let mut mu_a = 0.0;
            self.for_each_pair(|v, dv, l, dl| mu_a += (v + alpha_a * dv) * (l + alpha_a * dl));
            let sigma = if m > 0 && mu > 0.0 {
                (mu_a / m as f64 / mu).clamp(0.0, 1.0).powi(3)
            } else {
                0.0
            };
            self.store_affine_products();
            // corrector
            let target = sigma * mu;
            self.rhs(p, Some(target));
            self.direction(p, Some(target));
            self.refine(p);
            let alpha =
                (self.settings.tau * self.step_to_boundary(1.0 / self.settings.tau)).min(1.0);
            if !alpha.is_finite() || alpha <= 0.0 {
                return almost(&self.settings).ok_or(SolveError::Breakdown { iteration: iter });
            }
            iter += 1;
            if iter == 1 && warm && alpha < self.settings.warm_restart_step {
                self.cautious_floors();
                continue;
            }
            self.take_step(alpha);
        }
    }

    #[inline(always)]
    fn init(&mut self, p: &Problem<NX, NU, NA>, u_init: &[SVector<f64, NU>], warm: bool) {
        let tmin = self.settings.t_min;
        let l0 = self.settings.lambda0;
        let (wb, wmu) = (self.settings.warm_bound_floor, self.settings.warm_mu);
        let w = self.settings.warm_floor;
        self.x[0] = p.x0;
        for k in 0..=self.n {
            for i in p.rows(k) {
                self.pattern[i] = RowPattern::of(&p.cx[i], &p.cu[i], k < self.n);
            }
        }
        for k in 0..self.n {
            self.u[k] = u_init.get(k).copied().unwrap_or_else(SVector::zeros);
            self.x[k + 1] = a_mul(&p.a[k], &self.x[k]) + p.b[k] * self.u[k] + p.c[k];
            for j in 0..NU {
                let (lb, ub, u) = (p.lb[k][j], p.ub[k][j], self.u[k][j]);
                let fl = lb.is_finite();
                let fu = ub.is_finite();
                self.ml[k][j] = if fl { 1.0 } else { 0.0 };
                self.mu[k][j] = if fu { 1.0 } else { 0.0 };
                if warm {
                    let (tl, tu) = ((u - lb).max(wb), (ub - u).max(wb));
                    self.tl[k][j] = if fl { tl } else { 1.0 };
                    self.tu[k][j] = if fu { tu } else { 1.0 };
                    self.ll[k][j] = if fl { self.ll[k][j].max(wmu / tl) } else { 0.0 };
                    self.lu[k][j] = if fu { self.lu[k][j].max(wmu / tu) } else { 0.0 };
                    continue;
                }
                self.tl[k][j] = if fl { (u - lb).max(tmin) } else { 1.0 };
                self.tu[k][j] = if fu { (ub - u).max(tmin) } else { 1.0 };
                self.ll[k][j] = if fl { l0 } else { 0.0 };
                self.lu[k][j] = if fu { l0 } else { 0.0 };
            }
        }
        for k in 0..=self.n {
            for i in p.rows(k) {
                let mut g = p.cx[i].dot(&self.x[k]) - p.d[i];
                if k < self.n {
                    g += p.cu[i].dot(&self.u[k]);
                }
                if warm {
                    self.t[i] = (-g).max(w);
                    self.lam[i] = self.lam[i].max(wmu / self.t[i]);
                    continue;
                }
                self.t[i] = (-g).max(tmin);
                self.lam[i] = l0;
            }
        }
        for v in self.pi.iter_mut() {
            *v = SVector::zeros();
        }
    }

    /// Residuals at the iterate: (primal ∞-norm, dual ∞-norm, tᵀλ, constraint count).
    #[inline(always)]
    fn residuals(&mut self, p: &Problem<NX, NU, NA>) -> (f64, f64, f64, usize) {
        let n = self.n;
        let mut rpn = 0.0f64;
        let mut rdn = 0.0f64;
        let mut gap = 0.0;
        let mut m = 0usize;
        for k in 0..=n {
            let x = &self.x[k];
            let mut gx = p.q[k] * x + p.qv[k];
            if k < n {
                let u = &self.u[k];
                gx += p.s[k].tr_mul(u);
                self.gu[k] = p.s[k] * x + p.r[k] * u + p.rv[k];
                self.e[k] = a_mul(&p.a[k], x) + p.b[k] * u + p.c[k] - self.x[k + 1];
                rpn = rpn.max(self.e[k].amax());
            }
            self.gx[k] = gx;
        }
        // backward, so that π_{k+1} is set before stage k reads it (see the module
        // documentation: π_k solves stage k's state stationarity exactly)
        for k in (0..=n).rev() {
            let mut rx = self.gx[k];
            let mut ru = SVector::<f64, NU>::zeros();
            if k < n {
                rx += a_tr_mul(&p.a[k], &self.pi[k + 1]);
                ru = self.gu[k] + p.b[k].tr_mul(&self.pi[k + 1]) - self.ll[k] + self.lu[k];
                for j in 0..NU {
                    let u = self.u[k][j];
                    // (a masked, infinite bound has no residual: 0 · ∞ would be NaN)
                    self.rpl[k][j] = if self.ml[k][j] != 0.0 {
                        p.lb[k][j] - u + self.tl[k][j]
                    } else {
                        0.0
                    };
                    self.rpu[k][j] = if self.mu[k][j] != 0.0 {
                        u - p.ub[k][j] + self.tu[k][j]
                    } else {
                        0.0
                    };
                    rpn = rpn.max(self.rpl[k][j].abs()).max(self.rpu[k][j].abs());
                    gap += self.ml[k][j] * self.tl[k][j] * self.ll[k][j]
                        + self.mu[k][j] * self.tu[k][j] * self.lu[k][j];
                }
                m += self.ml[k].sum() as usize + self.mu[k].sum() as usize;
            }
            let uk = if k < n { self.u[k] } else { SVector::zeros() };
            for i in p.rows(k) {
                let pat = &self.pattern[i];
                let g = pat.dot(&p.cx[i], &self.x[k], &p.cu[i], &uk) - p.d[i];
                pat.axpy_x(self.lam[i], &p.cx[i], &mut rx);
                pat.axpy_u(self.lam[i], &p.cu[i], &mut ru);
                self.rp[i] = g + self.t[i];
                rpn = rpn.max(self.rp[i].abs());
                gap += self.t[i] * self.lam[i];
                m += 1;
            }
            if k >= 1 {
                // stationarity in x_k: rx − π_k = 0
                self.pi[k] = rx;
            }
            if k < n {
                rdn = rdn.max(ru.amax());
            }
        }
        (rpn, rdn, gap, m)
    }

    /// The objective at the iterate, from the gradients [`Self::residuals`] left:
    /// f = Σ ½ (x·∇ₓf + qᵀx + u·∇ᵤf + rᵀu), without the Hessian products again.
    #[inline(always)]
    fn objective(&self, p: &Problem<NX, NU, NA>) -> f64 {
        let mut f = 0.0;
        for k in 0..=self.n {
            f += 0.5 * (self.x[k].dot(&self.gx[k]) + p.qv[k].dot(&self.x[k]));
            if k < self.n {
                f += 0.5 * (self.u[k].dot(&self.gu[k]) + p.rv[k].dot(&self.u[k]));
            }
        }
        f
    }

    /// The Newton system's stage blocks: the Hessian plus Σ (λ/t) c cᵀ.
    #[inline(always)]
    fn factor(&mut self, p: &Problem<NX, NU, NA>) -> Result<(), super::Singular> {
        let n = self.n;
        for k in 0..=n {
            let mut q = p.q[k];
            let mut s = if k < n { p.s[k] } else { SMatrix::zeros() };
            let mut r = if k < n { p.r[k] } else { SMatrix::zeros() };
            for i in p.rows(k) {
                let w = self.lam[i] / self.t[i];
                self.pattern[i].rank_one(w, &p.cx[i], &p.cu[i], &mut q, &mut s, &mut r);
            }
            self.kkt.q[k] = q;
            if k < n {
                for j in 0..NU {
                    r[(j, j)] += self.ml[k][j] * self.ll[k][j] / self.tl[k][j]
                        + self.mu[k][j] * self.lu[k][j] / self.tu[k][j];
                }
                self.kkt.s[k] = s;
                self.kkt.r[k] = r;
            }
        }
        if NR == 0 || self.decoupled {
            self.lq.factor_decoupled::<NR>(&p.a, &p.b, &self.kkt)
        } else {
            general_factor(&mut self.lq, &p.a, &p.b, &self.kkt)
        }
    }

    /// r_c of a constraint: t λ (predictor, `target` None) or t λ + Δt_a Δλ_a − σμ.
    #[inline(always)]
    fn rc(t: f64, l: f64, aff: f64, target: Option<f64>) -> f64 {
        match target {
            None => t * l,
            Some(s) => t * l + aff - s,
        }
    }

    /// The Newton system's linear terms ĝ for the predictor or corrector.
    #[inline(always)]
    fn rhs(&mut self, p: &Problem<NX, NU, NA>, target: Option<f64>) {
        let n = self.n;
        for k in 0..=n {
            let mut hx = self.gx[k];
            let mut hu = if k < n { self.gu[k] } else { SVector::zeros() };
            for i in p.rows(k) {
                let (t, l) = (self.t[i], self.lam[i]);
                let nu = l + (l * self.rp[i] - Self::rc(t, l, self.aff[i], target)) / t;
                let pat = &self.pattern[i];
                pat.axpy_x(nu, &p.cx[i], &mut hx);
                pat.axpy_u(nu, &p.cu[i], &mut hu);
            }
            if k < n {
                for j in 0..NU {
                    if self.ml[k][j] != 0.0 {
                        let (t, l) = (self.tl[k][j], self.ll[k][j]);
                        let rc = Self::rc(t, l, self.affl[k][j], target);
                        hu[j] -= l + (l * self.rpl[k][j] - rc) / t;
                    }
                    if self.mu[k][j] != 0.0 {
                        let (t, l) = (self.tu[k][j], self.lu[k][j]);
                        let rc = Self::rc(t, l, self.affu[k][j], target);
                        hu[j] += l + (l * self.rpu[k][j] - rc) / t;
                    }
                }
                self.hu[k] = hu;
            }
            self.hx[k] = hx;
        }
    }

    /// Solves the factored Newton system and recovers Δt, Δλ.
    #[inline(always)]
    fn direction(&mut self, p: &Problem<NX, NU, NA>, target: Option<f64>) {
        let n = self.n;
        self.lq.solve(
            &p.a,
            &p.b,
            &self.hx,
            &self.hu,
            &self.e,
            &mut self.dx,
            &mut self.du,
            None,
        );
        for k in 0..=n {
            let duk = if k < n { self.du[k] } else { SVector::zeros() };
            for i in p.rows(k) {
                let cdz = self.pattern[i].dot(&p.cx[i], &self.dx[k], &p.cu[i], &duk);
                let (t, l) = (self.t[i], self.lam[i]);
                let dt = -self.rp[i] - cdz;
                self.dt[i] = dt;
                self.dlam[i] = (-Self::rc(t, l, self.aff[i], target) - l * dt) / t;
            }
            if k < n {
                for j in 0..NU {
                    let du = self.du[k][j];
                    let dtl = self.ml[k][j] * (-self.rpl[k][j] + du);
                    let dtu = self.mu[k][j] * (-self.rpu[k][j] - du);
                    let (t, l) = (self.tl[k][j], self.ll[k][j]);
                    self.dtl[k][j] = dtl;
                    self.dll[k][j] =
                        self.ml[k][j] * (-Self::rc(t, l, self.affl[k][j], target) - l * dtl) / t;
                    let (t, l) = (self.tu[k][j], self.lu[k][j]);
                    self.dtu[k][j] = dtu;
                    self.dlu[k][j] =
                        self.mu[k][j] * (-Self::rc(t, l, self.affu[k][j], target) - l * dtu) / t;
                }
            }
        }
    }
}

/// [`Lq::factor`] out of line, for a `Solver` with NR > 0 given coupled dynamics: a
/// second copy of the factorisation inlined into the iteration would crowd the
/// inliner out of the hot path (measured: nalgebra's products went out of line). Out
/// of line it runs on the baseline build, which gives the same bits.
#[inline(never)]
fn general_factor<const NX: usize, const NU: usize, const NA: usize>(
    lq: &mut Lq<NX, NU, NA>,
    a: &[SMatrix<f64, NA, NA>],
    b: &[SMatrix<f64, NX, NU>],
    d: &LqData<NX, NU>,
) -> Result<(), super::Singular> {
    lq.factor(a, b, d)
}

/// 1 + the largest constraint bound, 1 + the largest linear cost term.
#[inline(always)]
fn scales<const NX: usize, const NU: usize, const NA: usize>(
    p: &Problem<NX, NU, NA>,
) -> (f64, f64) {
    let mut d = p.d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..p.horizon() {
        for j in 0..NU {
            for b in [p.lb[k][j], p.ub[k][j]] {
                if b.is_finite() {
                    d = d.max(b.abs());
                }
            }
        }
        d = d.max(p.c[k].amax());
    }
    let mut g = 0.0f64;
    for k in 0..=p.horizon() {
        g = g.max(p.qv[k].amax());
        if k < p.horizon() {
            g = g.max(p.rv[k].amax());
        }
    }
    (1.0 + d, 1.0 + g)
}
