//! The Newton step of the interior-point method: an equality-constrained LQ problem
//! over the stages, solved by a backward Riccati recursion and a forward sweep.
//!
//! ```text
//!   min  Σ_{k=0}^{N} ½ [Δx_k; Δu_k]ᵀ [Q̃_k S̃_kᵀ; S̃_k R̃_k] [Δx_k; Δu_k] + q̂_kᵀ Δx_k + r̂_kᵀ Δu_k
//!   s.t. Δx_{k+1} = A_k Δx_k + B_k Δu_k + e_k,   Δx_0 = 0      (no Δu_N)
//! ```
//!
//! With the value function V_k(Δx) = ½ Δxᵀ P_k Δx + p_kᵀ Δx, P_N = Q̃_N, p_N = q̂_N, and
//! for k = N−1 … 0:
//!
//! ```text
//!   R̄ = R̃ + Bᵀ P B,  S̄ = S̃ + Bᵀ P A,  Q̄ = Q̃ + Aᵀ P A           (P = P_{k+1})
//!   K_k = −R̄⁻¹ S̄,    P_k = Q̄ + S̄ᵀ K_k
//!   π̄ = P e_k + p_{k+1},  k_k = −R̄⁻¹ (r̂ + Bᵀ π̄),  p_k = q̂ + Aᵀ π̄ + S̄ᵀ k_k
//! ```
//!
//! then forward from Δx_0 = 0: Δu_k = K_k Δx_k + k_k,
//! Δx_{k+1} = A_k Δx_k + B_k Δu_k + e_k, and, if asked, the dynamics' multipliers
//! π_{k+1} = P_{k+1} Δx_{k+1} + p_{k+1} (the interior-point iteration does not ask: it
//! recomputes π from the states' stationarity, see [`super`]).
//! [`Lq::factor`] does the matrix part (depends on Q̃, S̃, R̃ only) once per
//! interior-point iteration; [`Lq::solve`] the vector part, once per right-hand side
//! (predictor and corrector). R̄ is factored by a Cholesky decomposition of its own
//! (fixed size, no pivoting, so the same data give the same bits); a pivot that is not
//! positive and finite makes the stage block singular. P_0 and p_0 are never needed
//! (x_0 is fixed) and not formed.
//!
//! # Propagated and input-set states
//!
//! A_k is zero outside its leading `NA` × `NA` block: the first `NA` states are
//! propagated, the trailing NX − NA are set by B_k u_k + c_k alone (the MPC carries the
//! previous input and the slacks there). Only that block, call it A, is stored and
//! multiplied: with Ã = [A 0; 0 0],
//!
//! ```text
//!   S̄ = S̃ + [(Bᵀ P)[:, ..NA] A, 0],   Q̄ = Q̃ + [Aᵀ (P[..NA, ..NA] A), 0; 0, 0]
//! ```
//!
//! NA = NX is the general case. The products run on the `kernels` module, with the
//! transposed factors formed first.

use std::ops::AddAssign;

use nalgebra::{SMatrix, SVector};

use super::kernels::{mul, mul_add_to};

/// A stage block whose reduced Hessian R̄ = R̃ + Bᵀ P B is not positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Singular {
    /// The stage.
    pub stage: usize,
}

/// The lower Cholesky factor of a symmetric positive definite `m`, or `None` if a
/// pivot is not positive and finite.
#[inline(always)]
pub(crate) fn cholesky<const M: usize>(m: &SMatrix<f64, M, M>) -> Option<SMatrix<f64, M, M>> {
    let mut l = SMatrix::<f64, M, M>::zeros();
    for j in 0..M {
        let mut d = m[(j, j)];
        for p in 0..j {
            d -= l[(j, p)] * l[(j, p)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        for i in j + 1..M {
            let mut s = m[(i, j)];
            for p in 0..j {
                s -= l[(i, p)] * l[(j, p)];
            }
            l[(i, j)] = s / djj;
        }
    }
    Some(l)
}

/// Solves L Lᵀ X = Y in place (`y` becomes X), L from [`cholesky`].
#[inline(always)]
pub(crate) fn chol_solve<const M: usize, const C: usize>(
    l: &SMatrix<f64, M, M>,
    y: &mut SMatrix<f64, M, C>,
) {
    for c in 0..C {
        for i in 0..M {
            let mut s = y[(i, c)];
            for p in 0..i {
                s -= l[(i, p)] * y[(p, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
        for i in (0..M).rev() {
            let mut s = y[(i, c)];
            for p in i + 1..M {
                s -= l[(p, i)] * y[(p, c)];
            }
            y[(i, c)] = s / l[(i, i)];
        }
    }
}

/// The stage matrices of one Newton system (the vectors are passed to [`Lq::solve`]).
#[derive(Debug, Clone)]
pub struct LqData<const NX: usize, const NU: usize> {
    /// Q̃_k, k = 0 … N (Q̃_0 unused: x_0 is fixed).
    pub q: Vec<SMatrix<f64, NX, NX>>,
    /// S̃_k, k < N.
    pub s: Vec<SMatrix<f64, NU, NX>>,
    /// R̃_k, k < N.
    pub r: Vec<SMatrix<f64, NU, NU>>,
}

impl<const NX: usize, const NU: usize> LqData<NX, NU> {
    /// Zeroed data for horizon `n`.
    pub fn new(n: usize) -> Self {
        Self {
            q: vec![SMatrix::zeros(); n + 1],
            s: vec![SMatrix::zeros(); n],
            r: vec![SMatrix::zeros(); n],
        }
    }
}

/// [A; 0] x for the leading block `a` of A (see the module documentation).
#[inline(always)]
pub(crate) fn a_mul<const NX: usize, const NA: usize>(
    a: &SMatrix<f64, NA, NA>,
    x: &SVector<f64, NX>,
) -> SVector<f64, NX> {
    let mut y = SVector::<f64, NX>::zeros();
    y.fixed_rows_mut::<NA>(0)
        .copy_from(&(a * x.fixed_rows::<NA>(0)));
    y
}

/// Aᵀ y for the leading block `a` of A.
#[inline(always)]
pub(crate) fn a_tr_mul<const NX: usize, const NA: usize>(
    a: &SMatrix<f64, NA, NA>,
    y: &SVector<f64, NX>,
) -> SVector<f64, NX> {
    let mut x = SVector::<f64, NX>::zeros();
    x.fixed_rows_mut::<NA>(0)
        .copy_from(&a.tr_mul(&y.fixed_rows::<NA>(0)));
    x
}

/// The Riccati factorisation of one Newton system, pre-sized for a horizon.
#[derive(Debug, Clone)]
pub struct Lq<const NX: usize, const NU: usize, const NA: usize = NX> {
    n: usize,
    /// P_k, k = 1 … N (index 0 unused).
    p: Vec<SMatrix<f64, NX, NX>>,
    /// Cholesky factor of R̄_k.
    l: Vec<SMatrix<f64, NU, NU>>,
    /// S̄_kᵀ.
    sbar_t: Vec<SMatrix<f64, NX, NU>>,
    /// A_kᵀ (leading block).
    at: Vec<SMatrix<f64, NA, NA>>,
    /// K_k.
    k: Vec<SMatrix<f64, NU, NX>>,
    /// p_k of the last solve.
    pv: Vec<SVector<f64, NX>>,
    /// k_k of the last solve.
    kv: Vec<SVector<f64, NU>>,
}

impl<const NX: usize, const NU: usize, const NA: usize> Lq<NX, NU, NA> {
    /// Workspace for horizon `n`.
    pub fn new(n: usize) -> Self {
        const { assert!(NA <= NX, "the propagated states are a part of the state") };
        Self {
            n,
            p: vec![SMatrix::zeros(); n + 1],
            l: vec![SMatrix::zeros(); n],
            sbar_t: vec![SMatrix::zeros(); n],
            at: vec![SMatrix::zeros(); n],
            k: vec![SMatrix::zeros(); n],
            pv: vec![SVector::zeros(); n + 1],
            kv: vec![SVector::zeros(); n],
        }
    }

    /// The backward matrix recursion for the dynamics (leading blocks `a`, inputs `b`)
    /// and stage blocks `d`.
    #[inline(always)]
    pub fn factor(
        &mut self,
        a: &[SMatrix<f64, NA, NA>],
        b: &[SMatrix<f64, NX, NU>],
        d: &LqData<NX, NU>,
    ) -> Result<(), Singular> {
        let n = self.n;
        self.p[n] = d.q[n];
        // Products run on `kernels::mul` (axpys over contiguous columns), the
        // transposed factors formed first.
        for k in (0..n).rev() {
            let p = &self.p[k + 1];
            let pb = mul(p, &b[k]);
            let bp = pb.transpose(); // Bᵀ P
            let mut rbar = d.r[k];
            mul_add_to(&mut rbar, &bp, &b[k]);
            // S̄ = S̃ + Bᵀ P Ã, Ã's non-zero columns only
            let mut sbar = d.s[k];
            let bpa = mul(&bp.fixed_view::<NU, NA>(0, 0).into_owned(), &a[k]);
            sbar.fixed_view_mut::<NU, NA>(0, 0).add_assign(&bpa);
            let l = cholesky(&rbar).ok_or(Singular { stage: k })?;
            let mut gain = sbar;
            chol_solve(&l, &mut gain);
            let gain = -gain;
            let sbar_t = sbar.transpose();
            let at = a[k].transpose();
            if k > 0 {
                let mut pk = d.q[k];
                mul_add_to(&mut pk, &sbar_t, &gain);
                // Ãᵀ P Ã = Aᵀ (P[..NA, ..NA] A)
                let m = mul(&p.fixed_view::<NA, NA>(0, 0).into_owned(), &a[k]);
                pk.fixed_view_mut::<NA, NA>(0, 0).add_assign(&mul(&at, &m));
                // keep P symmetric: rounding of the two products would drift it apart
                for i in 0..NX {
                    for j in i + 1..NX {
                        let m = 0.5 * (pk[(i, j)] + pk[(j, i)]);
                        pk[(i, j)] = m;
                        pk[(j, i)] = m;
                    }
                }
                self.p[k] = pk;
            }
            self.l[k] = l;
            self.sbar_t[k] = sbar_t;
            self.at[k] = at;
            self.k[k] = gain;
        }
        Ok(())
    }

    /// The backward vector recursion and forward sweep for linear terms `qv`, `rv` and
    /// dynamics offsets `e`: writes Δx (Δx_0 = 0), Δu and, if asked, the multipliers
    /// π_k = P_k Δx_k + p_k (k = 1 … N; π_0 is left alone).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn solve(
        &mut self,
        a: &[SMatrix<f64, NA, NA>],
        b: &[SMatrix<f64, NX, NU>],
        qv: &[SVector<f64, NX>],
        rv: &[SVector<f64, NU>],
        e: &[SVector<f64, NX>],
        dx: &mut [SVector<f64, NX>],
        du: &mut [SVector<f64, NU>],
        mut pi: Option<&mut [SVector<f64, NX>]>,
    ) {
        let n = self.n;
        self.pv[n] = qv[n];
        for k in (0..n).rev() {
            let mut pbar = self.pv[k + 1];
            mul_add_to(&mut pbar, &self.p[k + 1], &e[k]);
            let mut kk = rv[k] + b[k].tr_mul(&pbar);
            chol_solve(&self.l[k], &mut kk);
            let kk = -kk;
            if k > 0 {
                let mut v = qv[k];
                mul_add_to(&mut v, &self.sbar_t[k], &kk);
                let apbar = mul(&self.at[k], &pbar.fixed_rows::<NA>(0).into_owned());
                v.fixed_rows_mut::<NA>(0).add_assign(&apbar);
                self.pv[k] = v;
            }
            self.kv[k] = kk;
        }
        dx[0] = SVector::zeros();
        for k in 0..n {
            du[k] = self.k[k] * dx[k] + self.kv[k];
            dx[k + 1] = a_mul(&a[k], &dx[k]) + b[k] * du[k] + e[k];
            if let Some(pi) = pi.as_deref_mut() {
                let mut pik = self.pv[k + 1];
                mul_add_to(&mut pik, &self.p[k + 1], &dx[k + 1]);
                pi[k + 1] = pik;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The Riccati solution equals the one of the full KKT system solved densely.
    ///
    /// Long: it assembles that KKT system itself, apart from the code it checks.
    #[test]
    fn riccati_step_solves_the_kkt_system() {
        const NX: usize = 3;
        const NU: usize = 2;
        let n = 4;
        let f = |i: usize, j: usize, s: f64| ((i * 7 + j * 3) as f64 * s).sin();
        let a: Vec<SMatrix<f64, NX, NX>> = (0..n)
            .map(|k| {
                SMatrix::from_fn(|i, j| f(i + k, j, 0.7) * 0.5 + if i == j { 1.0 } else { 0.0 })
            })
            .collect();
        let b: Vec<SMatrix<f64, NX, NU>> = (0..n)
            .map(|k| SMatrix::from_fn(|i, j| f(i, j + k, 1.3)))
            .collect();
        let mut d = LqData::<NX, NU>::new(n);
        for k in 0..=n {
            let m = SMatrix::<f64, NX, NX>::from_fn(|i, j| f(i, j + 2 * k, 0.9));
            // positive semi-definite only: a rank-deficient state weight
            d.q[k] = m.tr_mul(&m);
            d.q[k].column_mut(2).fill(0.0);
            d.q[k].row_mut(2).fill(0.0);
        }
        for k in 0..n {
            d.r[k] = SMatrix::from_fn(|i, j| if i == j { 1.0 + k as f64 } else { 0.1 });
            d.s[k] = SMatrix::from_fn(|i, j| 0.05 * f(i, j + k, 2.1));
        }
        let qv: Vec<SVector<f64, NX>> = (0..=n)
            .map(|k| SVector::from_fn(|i, _| f(i, k, 0.4)))
            .collect();
        let rv: Vec<SVector<f64, NU>> = (0..n)
            .map(|k| SVector::from_fn(|i, _| f(i, k, 0.6)))
            .collect();
        let e: Vec<SVector<f64, NX>> = (0..n)
            .map(|k| SVector::from_fn(|i, _| 0.1 * f(i, k, 1.1)))
            .collect();
        let mut lq = Lq::<NX, NU>::new(n);
        lq.factor(&a, &b, &d).unwrap();
        let mut dx = vec![SVector::zeros(); n + 1];
        let mut du = vec![SVector::zeros(); n];
        let mut pi = vec![SVector::zeros(); n + 1];
        lq.solve(&a, &b, &qv, &rv, &e, &mut dx, &mut du, Some(&mut pi));

        // dense KKT in w = [x_1..x_N, u_0..u_{N-1}], multipliers of the N dynamics rows
        let nv = n * (NX + NU);
        let ne = n * NX;
        let xi = |k: usize| (k - 1) * NX;
        let ui = |k: usize| n * NX + k * NU;
        let mut kkt = DMatrix::<f64>::zeros(nv + ne, nv + ne);
        let mut rhs = nalgebra::DVector::<f64>::zeros(nv + ne);
        for k in 0..=n {
            if k >= 1 {
                for i in 0..NX {
                    for j in 0..NX {
                        kkt[(xi(k) + i, xi(k) + j)] = d.q[k][(i, j)];
                    }
                    rhs[xi(k) + i] = -qv[k][i];
                }
            }
            if k < n {
                for i in 0..NU {
                    for j in 0..NU {
                        kkt[(ui(k) + i, ui(k) + j)] = d.r[k][(i, j)];
                    }
                    rhs[ui(k) + i] = -rv[k][i];
                    if k >= 1 {
                        for j in 0..NX {
                            kkt[(ui(k) + i, xi(k) + j)] = d.s[k][(i, j)];
                            kkt[(xi(k) + j, ui(k) + i)] = d.s[k][(i, j)];
                        }
                    }
                }
            }
        }
        for k in 0..n {
            // x_{k+1} − A x_k − B u_k = e_k
            for i in 0..NX {
                let row = nv + k * NX + i;
                let mut put = |c: usize, v: f64| {
                    kkt[(row, c)] = v;
                    kkt[(c, row)] = v;
                };
                put(xi(k + 1) + i, -1.0);
                if k >= 1 {
                    for j in 0..NX {
                        put(xi(k) + j, a[k][(i, j)]);
                    }
                }
                for j in 0..NU {
                    put(ui(k) + j, b[k][(i, j)]);
                }
                rhs[row] = -e[k][i];
            }
        }
        let sol = kkt.lu().solve(&rhs).unwrap();
        for k in 1..=n {
            for i in 0..NX {
                assert!((sol[xi(k) + i] - dx[k][i]).abs() < 1e-10, "x_{k}[{i}]");
                assert!(
                    (sol[nv + (k - 1) * NX + i] - pi[k][i]).abs() < 1e-9,
                    "pi_{k}[{i}]"
                );
            }
        }
        for k in 0..n {
            for i in 0..NU {
                assert!((sol[ui(k) + i] - du[k][i]).abs() < 1e-10, "u_{k}[{i}]");
            }
        }
    }

    #[test]
    fn singular_stage_block_is_reported() {
        let n = 2;
        let a = vec![SMatrix::<f64, 2, 2>::identity(); n];
        let b = vec![SMatrix::<f64, 2, 1>::zeros(); n];
        let mut d = LqData::<2, 1>::new(n);
        d.r[0][(0, 0)] = 1.0;
        // R̃_1 = 0 and B_1 = 0: R̄_1 = 0
        assert_eq!(lq_factor(&a, &b, &d), Err(Singular { stage: 1 }));
        d.r[1][(0, 0)] = f64::NAN;
        assert_eq!(lq_factor(&a, &b, &d), Err(Singular { stage: 1 }));
    }

    fn lq_factor(
        a: &[SMatrix<f64, 2, 2>],
        b: &[SMatrix<f64, 2, 1>],
        d: &LqData<2, 1>,
    ) -> Result<(), Singular> {
        Lq::<2, 1>::new(a.len()).factor(a, b, d)
    }
}
