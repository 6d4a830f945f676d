//! Iterative refinement of [`super::Solver`]'s Newton directions on the unreduced
//! system (`Settings::refine_steps`; see the module documentation of [`super::super`]).

use nalgebra::SVector;

use super::Solver;
use crate::mpc::riccati::Problem;
use crate::mpc::riccati::lq::a_tr_mul;

impl<const NX: usize, const NU: usize, const NA: usize, const NR: usize> Solver<NX, NU, NA, NR> {
    /// `refine_steps` steps of iterative refinement of the direction on the unreduced
    /// Newton system. The direction satisfies the rows', bounds' and complementarity
    /// equations by construction (Δt, Δλ are recovered from them) and the dynamics up
    /// to rounding; the error of eliminating Δt, Δλ with weights λ/t of 10¹² and more
    /// shows in the stationarity rows. With the new multipliers π' set backward from
    /// the states' rows (as [`Self::residuals`] sets π), the inputs' rows keep the
    /// residual ρ; the correction solves the same factored system with linear terms
    /// (0, ρ) and zero defects, and Δt, Δλ follow from it as in [`Self::direction`].
    #[inline(always)]
    pub(super) fn refine(&mut self, p: &Problem<NX, NU, NA>) {
        let n = self.n;
        for _ in 0..self.settings.refine_steps {
            let mut pi_next = SVector::<f64, NX>::zeros();
            for k in (0..=n).rev() {
                let dx = &self.dx[k];
                let mut rx = self.gx[k] + p.q[k] * dx;
                let mut ru = SVector::<f64, NU>::zeros();
                let duk = if k < n { self.du[k] } else { SVector::zeros() };
                if k < n {
                    rx += p.s[k].tr_mul(&duk) + a_tr_mul(&p.a[k], &pi_next);
                    ru = self.gu[k] + p.s[k] * dx + p.r[k] * duk + p.b[k].tr_mul(&pi_next)
                        - (self.ll[k] + self.dll[k])
                        + (self.lu[k] + self.dlu[k]);
                }
                for i in p.rows(k) {
                    let pat = &self.pattern[i];
                    let l = self.lam[i] + self.dlam[i];
                    pat.axpy_x(l, &p.cx[i], &mut rx);
                    pat.axpy_u(l, &p.cu[i], &mut ru);
                }
                pi_next = rx;
                if k < n {
                    self.ref_ru[k] = ru;
                }
            }
            self.lq.solve(
                &p.a,
                &p.b,
                &self.ref_zx,
                &self.ref_ru,
                &self.ref_zx[..n],
                &mut self.ref_dx,
                &mut self.ref_du,
                None,
            );
            for k in 0..=n {
                self.dx[k] += self.ref_dx[k];
                let duk = if k < n {
                    self.ref_du[k]
                } else {
                    SVector::zeros()
                };
                for i in p.rows(k) {
                    let cdz = self.pattern[i].dot(&p.cx[i], &self.ref_dx[k], &p.cu[i], &duk);
                    let dt = -cdz;
                    self.dt[i] += dt;
                    self.dlam[i] += -self.lam[i] * dt / self.t[i];
                }
                if k < n {
                    self.du[k] += duk;
                    for j in 0..NU {
                        let dtl = self.ml[k][j] * duk[j];
                        let dtu = -self.mu[k][j] * duk[j];
                        self.dtl[k][j] += dtl;
                        self.dtu[k][j] += dtu;
                        self.dll[k][j] += self.ml[k][j] * (-self.ll[k][j] * dtl / self.tl[k][j]);
                        self.dlu[k][j] += self.mu[k][j] * (-self.lu[k][j] * dtu / self.tu[k][j]);
                    }
                }
            }
        }
    }
}
