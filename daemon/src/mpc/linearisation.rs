//! The data one SQP iteration linearises the OCP around: a trajectory (x̄, ū), the
//! dynamics Jacobians along it and the push force at every sub-step with its gradient.

pub use basepush_dynamics::prediction::{Input, NU, NX, State};
use nalgebra::SMatrix;

/// One linearisation of the horizon, pre-sized at start-up and overwritten in place.
#[derive(Debug, Clone)]
pub struct Horizon {
    /// Horizon N.
    pub n: usize,
    /// Push-force samples per interval.
    pub n_lambda: usize,
    /// x̄_0 … x̄_N.
    pub x: Vec<State>,
    /// ū_0 … ū_{N−1}.
    pub u: Vec<Input>,
    /// f(x̄_k, ū_k), k < N (equals x̄_{k+1} when x̄ is a rollout of ū).
    pub f: Vec<State>,
    /// ∂f/∂x at (x̄_k, ū_k).
    pub a: Vec<SMatrix<f64, NX, NX>>,
    /// ∂f/∂u at (x̄_k, ū_k).
    pub b: Vec<SMatrix<f64, NX, NU>>,
    /// λ at the sub-steps of interval k: entry k * n_lambda + j.
    pub lambda: Vec<f64>,
    /// ∂λ/∂x_k of each sample.
    pub lambda_dx: Vec<[f64; NX]>,
    /// ∂λ/∂u_k of each sample.
    pub lambda_du: Vec<[f64; NU]>,
}

impl Horizon {
    /// A zeroed linearisation for horizon `n` with `n_lambda` push-force samples per
    /// interval.
    pub fn new(n: usize, n_lambda: usize) -> Self {
        Self {
            n,
            n_lambda,
            x: vec![State::zeros(); n + 1],
            u: vec![Input::zeros(); n],
            f: vec![State::zeros(); n],
            a: vec![SMatrix::zeros(); n],
            b: vec![SMatrix::zeros(); n],
            lambda: vec![0.0; n * n_lambda],
            lambda_dx: vec![[0.0; NX]; n * n_lambda],
            lambda_du: vec![[0.0; NU]; n * n_lambda],
        }
    }
}
