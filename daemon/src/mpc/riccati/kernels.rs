//! Products of small fixed-size matrices, written for the compiler to vectorise.
//!
//! nalgebra's fixed-size product runs through its general `gemm`, y = α A B + β y,
//! which spends two more multiplications per element on α and β. These kernels
//! accumulate C = A B column by column as axpys over A's contiguous columns, in a fixed
//! order (k ascending), so the same data give the same bits on every build: Rust never
//! contracts a·b + c into an FMA, and the vectorised loop sums in the scalar order.

use nalgebra::SMatrix;

/// A B.
#[inline(always)]
pub(crate) fn mul<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let mut out = SMatrix::<f64, R, C>::zeros();
    mul_add_to(&mut out, a, b);
    out
}

/// out += A B.
#[inline(always)]
pub(crate) fn mul_add_to<const R: usize, const K: usize, const C: usize>(
    out: &mut SMatrix<f64, R, C>,
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) {
    let (a, b) = (&a.data.0, &b.data.0);
    let o = &mut out.data.0;
    for j in 0..C {
        for k in 0..K {
            let bkj = b[j][k];
            let (col, acol) = (&mut o[j], &a[k]);
            for i in 0..R {
                col[i] += acol[i] * bkj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_nalgebra() {
        let a = SMatrix::<f64, 5, 3>::from_fn(|i, j| (i as f64 * 0.7 - j as f64).sin());
        let b = SMatrix::<f64, 3, 4>::from_fn(|i, j| (i as f64 + 2.0 * j as f64).cos());
        let c = mul(&a, &b);
        assert!((c - a * b).amax() < 1e-15);
        let mut d = c;
        mul_add_to(&mut d, &a, &b);
        assert!((d - 2.0 * (a * b)).amax() < 1e-14);
    }
}
