//! The slack–multiplier pairs of [`super::Solver`]: step lengths to the boundary, the
//! predictor's products, the step, and a warm start's cautious floors.

use super::Solver;

/// The largest α ∈ (0, 1] with v + α Δv ≥ 0 (1 if no component decreases).
fn max_step(alpha: f64, v: f64, dv: f64) -> f64 {
    if dv < 0.0 { alpha.min(-v / dv) } else { alpha }
}

impl<const NX: usize, const NU: usize, const NA: usize, const NR: usize> Solver<NX, NU, NA, NR> {
    /// A poorly centred warm start's restart: slacks ≥ φ, multipliers ≥ φ λ₀
    /// (φ = `warm_floor`).
    #[inline(always)]
    pub(super) fn cautious_floors(&mut self) {
        let w = self.settings.warm_floor;
        let wl = w * self.settings.lambda0;
        for (t, l) in self.t.iter_mut().zip(self.lam.iter_mut()) {
            *t = t.max(w);
            *l = l.max(wl);
        }
        for k in 0..self.n {
            for j in 0..NU {
                let (ml, mu) = (self.ml[k][j], self.mu[k][j]);
                self.tl[k][j] = self.tl[k][j].max(w);
                self.tu[k][j] = self.tu[k][j].max(w);
                self.ll[k][j] = self.ll[k][j].max(ml * wl);
                self.lu[k][j] = self.lu[k][j].max(mu * wl);
            }
        }
    }

    /// Calls `f(t, Δt, λ, Δλ)` for every constraint (masked bounds contribute zeros).
    #[inline(always)]
    pub(super) fn for_each_pair(&self, mut f: impl FnMut(f64, f64, f64, f64)) {
        for i in 0..self.t.len() {
            f(self.t[i], self.dt[i], self.lam[i], self.dlam[i]);
        }
        for k in 0..self.n {
            for j in 0..NU {
                if self.ml[k][j] != 0.0 {
                    f(self.tl[k][j], self.dtl[k][j], self.ll[k][j], self.dll[k][j]);
                }
                if self.mu[k][j] != 0.0 {
                    f(self.tu[k][j], self.dtu[k][j], self.lu[k][j], self.dlu[k][j]);
                }
            }
        }
    }

    /// The largest step ≤ `cap` keeping every slack and multiplier non-negative.
    #[inline(always)]
    pub(super) fn step_to_boundary(&self, cap: f64) -> f64 {
        let mut a = cap;
        self.for_each_pair(|t, dt, l, dl| {
            a = max_step(max_step(a, t, dt), l, dl);
        });
        a
    }

    #[inline(always)]
    pub(super) fn store_affine_products(&mut self) {
        for i in 0..self.t.len() {
            self.aff[i] = self.dt[i] * self.dlam[i];
        }
        for k in 0..self.n {
            self.affl[k] = self.dtl[k].component_mul(&self.dll[k]);
            self.affu[k] = self.dtu[k].component_mul(&self.dlu[k]);
        }
    }

    #[inline(always)]
    pub(super) fn take_step(&mut self, alpha: f64) {
        // (π is recomputed from the new iterate by the next `residuals`)
        for k in 0..=self.n {
            self.x[k] += self.dx[k] * alpha;
        }
        for k in 0..self.n {
            self.u[k] += self.du[k] * alpha;
            self.tl[k] += self.dtl[k] * alpha;
            self.tu[k] += self.dtu[k] * alpha;
            self.ll[k] += self.dll[k] * alpha;
            self.lu[k] += self.dlu[k] * alpha;
        }
        for i in 0..self.t.len() {
            self.t[i] += alpha * self.dt[i];
            self.lam[i] += alpha * self.dlam[i];
        }
    }
}
