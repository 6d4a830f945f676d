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
//!
//! Aᵀ P A is formed on and below the diagonal only, and P_k (as P_N from Q̃_N) is
//! made symmetric by copying its lower triangle onto the upper one: only the lower
//! triangle of each Q̃_k is read. Where moreover the first `NR` propagated states do
//! not depend on the others, A[..NR, NR..NA] = 0 (the MPC's robot states do not
//! depend on the box's), [`Lq::factor_decoupled`] skips the products with that zero
//! block: with A = [A₁₁ 0; A₂₁ A₂₂], P A needs A₂₂ alone in its last columns, and the
//! lower triangle of Aᵀ (P A) needs A₂₂ᵀ alone in its last rows. Terms of exact zeros
//! are what it skips, so it gives the bits of the full products.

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
    /// Q̃_k, k = 0 … N (Q̃_0 unused: x_0 is fixed; only the lower triangle is read).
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

/// Copies the lower triangle of `m` onto its upper one.
#[inline(always)]
fn mirror_lower<const M: usize>(m: &mut SMatrix<f64, M, M>) {
    for j in 0..M {
        for i in j + 1..M {
            m[(j, i)] = m[(i, j)];
        }
    }
}

/// Whether A[..NR, NR..NA] is zero: the first `NR` states do not depend on the others.
pub fn a_is_decoupled<const NA: usize, const NR: usize>(a: &SMatrix<f64, NA, NA>) -> bool {
    (NR..NA).all(|j| (0..NR).all(|i| a[(i, j)] == 0.0))
}

/// X[.., ..NA] A for the leading block `a` of A, with A[..NR, NR..] = 0: the columns
/// j ≥ NR of A have no terms in rows l < NR. Skipping those terms, of exact zeros,
/// gives the bits of the full product.
#[inline(always)]
fn mul_a<const R: usize, const C: usize, const NA: usize, const NR: usize>(
    x: &SMatrix<f64, R, C>,
    a: &SMatrix<f64, NA, NA>,
) -> SMatrix<f64, R, NA> {
    let (xd, ad) = (&x.data.0, &a.data.0);
    let mut out = SMatrix::<f64, R, NA>::zeros();
    let o = &mut out.data.0;
    for j in 0..NA {
        let l0 = if j < NR { 0 } else { NR };
        for l in l0..NA {
            let alj = ad[j][l];
            let (col, xcol) = (&mut o[j], &xd[l]);
            for i in 0..R {
                col[i] += xcol[i] * alj;
            }
        }
    }
    out
}

/// The part of P[..NA, ..NA] A that [`add_at_m_lower`] reads: all of its first NR
/// columns, rows NR.. of the others (A[..NR, NR..] = 0 as in [`mul_a`], same bits).
#[inline(always)]
fn p_a<const NX: usize, const NA: usize, const NR: usize>(
    p: &SMatrix<f64, NX, NX>,
    a: &SMatrix<f64, NA, NA>,
) -> SMatrix<f64, NA, NA> {
    let (pd, ad) = (&p.data.0, &a.data.0);
    let mut out = SMatrix::<f64, NA, NA>::zeros();
    let o = &mut out.data.0;
    for j in 0..NR {
        for l in 0..NA {
            let alj = ad[j][l];
            let (col, pcol) = (&mut o[j], &pd[l]);
            for i in 0..NA {
                col[i] += pcol[i] * alj;
            }
        }
    }
    for j in NR..NA {
        for l in NR..NA {
            let alj = ad[j][l];
            let (col, pcol) = (&mut o[j], &pd[l]);
            for i in NR..NA {
                col[i] += pcol[i] * alj;
            }
        }
    }
    out
}

/// pk[..NA, ..NA] += Aᵀ M on and below the diagonal (`at` = Aᵀ; the entries above it
/// are left partly updated: the caller mirrors the lower triangle). With
/// A[..NR, NR..] = 0 the rows i ≥ NR of Aᵀ have no terms l < NR, and the columns
/// j ≥ NR have no entries i < NR below the diagonal.
#[inline(always)]
fn add_at_m_lower<const NX: usize, const NA: usize, const NR: usize>(
    pk: &mut SMatrix<f64, NX, NX>,
    at: &SMatrix<f64, NA, NA>,
    m: &SMatrix<f64, NA, NA>,
) {
    let (atd, md) = (&at.data.0, &m.data.0);
    let o = &mut pk.data.0;
    for j in 0..NA {
        let mut c = [0.0; NA];
        if j < NR {
            for l in 0..NA {
                let mlj = md[j][l];
                for i in 0..NR {
                    c[i] += atd[l][i] * mlj;
                }
            }
        }
        for l in NR..NA {
            let mlj = md[j][l];
            for i in NR..NA {
                c[i] += atd[l][i] * mlj;
            }
        }
        for i in j.min(NR)..NA {
            o[j][i] += c[i];
        }
    }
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
        self.factor_decoupled::<0>(a, b, d)
    }

    /// [`Self::factor`] for dynamics whose first `NR` states do not depend on the
    /// others: every A_k[..NR, NR..NA] is zero (see the module documentation; the
    /// caller checks it, [`a_is_decoupled`]). NR = 0 is the general case.
    #[inline(always)]
    pub fn factor_decoupled<const NR: usize>(
        &mut self,
        a: &[SMatrix<f64, NA, NA>],
        b: &[SMatrix<f64, NX, NU>],
        d: &LqData<NX, NU>,
    ) -> Result<(), Singular> {
        const { assert!(NR <= NA, "the decoupled states are propagated states") };
        debug_assert!(a.iter().all(a_is_decoupled::<NA, NR>));
        let n = self.n;
        self.p[n] = d.q[n];
        mirror_lower(&mut self.p[n]);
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
            let bpa = mul_a::<NU, NX, NA, NR>(&bp, &a[k]);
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
                // Ãᵀ P Ã = Aᵀ (P[..NA, ..NA] A), its lower triangle
                let m = p_a::<NX, NA, NR>(p, &a[k]);
                add_at_m_lower::<NX, NA, NR>(&mut pk, &at, &m);
                // P symmetric from its lower triangle: rounding of the products would
                // drift the two triangles apart
                mirror_lower(&mut pk);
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

    /// With A[..NR, NR..] = 0 the decoupled factorisation gives the general one's bits.
    #[test]
    fn decoupled_factorisation_gives_the_same_bits() {
        const NX: usize = 5;
        const NA: usize = 4;
        let n = 3;
        let f = |i: usize, j: usize, s: f64| ((i * 5 + j * 2) as f64 * s).sin();
        let a: Vec<SMatrix<f64, NA, NA>> = (0..n)
            .map(|k| {
                SMatrix::from_fn(|i, j| {
                    if i < 2 && j >= 2 {
                        0.0
                    } else {
                        f(i + k, j, 0.8)
                    }
                })
            })
            .collect();
        assert!(a.iter().all(a_is_decoupled::<NA, 2>));
        assert!(!a.iter().all(a_is_decoupled::<NA, 3>));
        let b: Vec<SMatrix<f64, NX, 2>> = (0..n)
            .map(|k| SMatrix::from_fn(|i, j| f(i, j + k, 1.1)))
            .collect();
        let mut d = LqData::<NX, 2>::new(n);
        for k in 0..=n {
            let m = SMatrix::<f64, NX, NX>::from_fn(|i, j| f(i, j + k, 0.3));
            d.q[k] = m.tr_mul(&m);
        }
        for k in 0..n {
            d.r[k] = SMatrix::identity();
            d.s[k] = SMatrix::from_fn(|i, j| 0.1 * f(i, j + k, 1.7));
        }
        let mut general = Lq::<NX, 2, NA>::new(n);
        general.factor(&a, &b, &d).unwrap();
        let mut decoupled = Lq::<NX, 2, NA>::new(n);
        decoupled.factor_decoupled::<2>(&a, &b, &d).unwrap();
        for k in 1..=n {
            assert_eq!(general.p[k], decoupled.p[k]);
            assert_eq!(general.p[k], general.p[k].transpose());
        }
        assert_eq!(general.k, decoupled.k);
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
