//! The states of the linearised horizon as affine functions of the inputs.
//!
//! With the linearised dynamics x_{k+1} = f̄_k + A_k (x_k − x̄_k) + B_k (u_k − ū_k) and
//! x_0 fixed,
//!
//! ```text
//!   x_k = d_k + Σ_{j<k} S_{k,j} u_j,
//!   d_0 = x_0,   d_{k+1} = f̄_k + A_k (d_k − x̄_k) − B_k ū_k,
//!   S_{k+1,j} = A_k S_{k,j} (j < k),   S_{k+1,k} = B_k.
//! ```
//!
//! A_k is applied with the robot rows restricted to the robot's (unicycle) columns,
//! exactly as the multiple-shooting QP's equality rows use it
//! ([`super::super::sparse::a_cols`]), so both formulations describe the same QP.

use nalgebra::SMatrix;

use super::super::linearisation::{Horizon, NU, NX, State};
use super::super::sparse::a_cols;

/// The block S_{k,j} ∈ ℝ^{NX×NU}.
pub type Block = SMatrix<f64, NX, NU>;

/// d_k and S_{k,j} of one linearisation, pre-sized for a horizon.
#[derive(Debug, Clone)]
pub struct Sensitivity {
    n: usize,
    blocks: Vec<Block>,
    /// d_0 … d_N: the states under u = 0.
    pub d: Vec<State>,
}

/// Index of S_{k,j} (1 ≤ k ≤ N, j < k) in the packed lower-triangular block array.
fn tri(k: usize, j: usize) -> usize {
    debug_assert!(k >= 1 && j < k);
    (k - 1) * k / 2 + j
}

impl Sensitivity {
    /// Zeroed storage for horizon `n` (start-up only: it allocates).
    pub fn new(n: usize) -> Self {
        Self {
            n,
            blocks: vec![Block::zeros(); n * (n + 1) / 2],
            d: vec![State::zeros(); n + 1],
        }
    }

    /// S_{k,j}: how x_k moves with u_j (1 ≤ k ≤ N, j < k).
    #[inline]
    pub fn block(&self, k: usize, j: usize) -> &Block {
        &self.blocks[tri(k, j)]
    }

    /// Recomputes d and S from `lin` in place.
    pub fn compute(&mut self, lin: &Horizon) {
        debug_assert_eq!(lin.n, self.n);
        self.d[0] = lin.x[0];
        for k in 0..self.n {
            let a = &lin.a[k];
            let dx = self.d[k] - lin.x[k];
            let mut next = lin.f[k] - lin.b[k] * lin.u[k];
            for i in 0..NX {
                let mut acc = 0.0;
                for &c in a_cols(i) {
                    acc += a[(i, c)] * dx[c];
                }
                next[i] += acc;
            }
            self.d[k + 1] = next;
            for j in 0..k {
                let src = self.blocks[tri(k, j)];
                let dst = &mut self.blocks[tri(k + 1, j)];
                for i in 0..NX {
                    for l in 0..NU {
                        let mut acc = 0.0;
                        for &c in a_cols(i) {
                            acc += a[(i, c)] * src[(c, l)];
                        }
                        dst[(i, l)] = acc;
                    }
                }
            }
            self.blocks[tri(k + 1, k)] = lin.b[k];
        }
    }

    /// Writes the row φ·S_{k,·} of a state functional φ (sparse: (index, coefficient))
    /// into `out[0..2k]`, input-major (out[NU j + l] = Σ_i φ_i S_{k,j}[i, l]).
    pub fn project(&self, k: usize, phi: &[(usize, f64)], out: &mut [f64]) {
        for j in 0..k {
            let s = &self.blocks[tri(k, j)];
            for l in 0..NU {
                let mut acc = 0.0;
                for &(i, c) in phi {
                    acc += c * s[(i, l)];
                }
                out[NU * j + l] = acc;
            }
        }
    }

    /// Like [`Self::project`] for a dense functional φ ∈ ℝ^{NX}.
    pub fn project_dense(&self, k: usize, phi: &[f64; NX], out: &mut [f64]) {
        for j in 0..k {
            let s = &self.blocks[tri(k, j)];
            for l in 0..NU {
                let mut acc = 0.0;
                for (i, c) in phi.iter().enumerate() {
                    acc += c * s[(i, l)];
                }
                out[NU * j + l] = acc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::linearisation::Input;

    /// A random-ish linear system: the sensitivities must reproduce a direct simulation
    /// of the linearised dynamics for any inputs.
    #[test]
    fn states_are_affine_in_the_inputs_as_simulated() {
        let n = 5;
        let mut lin = Horizon::new(n, 1);
        let val = |a: usize, b: usize| ((a * 7 + b * 13) % 17) as f64 / 17.0 - 0.5;
        for k in 0..n {
            for i in 0..NX {
                for &c in a_cols(i) {
                    lin.a[k][(i, c)] = 0.3 * val(i + k, c);
                }
                for l in 0..NU {
                    lin.b[k][(i, l)] = val(i, l + k);
                }
                lin.f[k][i] = val(k, i);
                lin.x[k + 1][i] = val(i, k) * 0.5;
            }
            lin.u[k] = Input::new(val(k, 1), val(k, 2));
        }
        lin.x[0] = State::from_fn(|i, _| val(i, 3));
        let mut s = Sensitivity::new(n);
        s.compute(&lin);
        let u: Vec<Input> = (0..n).map(|k| Input::new(0.1 * k as f64, -0.2)).collect();
        let mut x = lin.x[0];
        for k in 0..n {
            x = lin.f[k] + lin.a[k] * (x - lin.x[k]) + lin.b[k] * (u[k] - lin.u[k]);
            let mut pred = s.d[k + 1];
            for (j, uj) in u.iter().enumerate().take(k + 1) {
                pred += s.block(k + 1, j) * uj;
            }
            assert!(
                (pred - x).norm() < 1e-12,
                "node {}: {}",
                k + 1,
                (pred - x).norm()
            );
        }
    }
}
