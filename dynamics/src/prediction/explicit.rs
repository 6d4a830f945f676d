//! The reference scheme: classical RK4 on the whole state, Jacobians by running it on
//! `DualSVec64<13>` (one direction per entry of (x, u)).

use num_dual::DualSVec64;

use super::ground::Smooth;
use super::model::{Core, grad, seed};
use super::{Input, Linearisation, NU, NX, State};

type D13 = DualSVec64<13>;

fn axpy<T: Smooth>(x: &[T; NX], k: &[T; NX], h: f64) -> [T; NX] {
    let mut out = *x;
    for i in 0..NX {
        out[i] += k[i] * h;
    }
    out
}

/// One RK4 step of length `h`; also returns λ of the first stage (at `x`).
#[inline]
pub(super) fn rk4_with_lambda<T: Smooth>(
    core: &Core,
    x: &[T; NX],
    u: &[T; NU],
    h: f64,
) -> ([T; NX], T) {
    let (k1, lambda) = core.derivative(x, u);
    let (k2, _) = core.derivative(&axpy(x, &k1, 0.5 * h), u);
    let (k3, _) = core.derivative(&axpy(x, &k2, 0.5 * h), u);
    let (k4, _) = core.derivative(&axpy(x, &k3, h), u);
    let mut out = *x;
    for i in 0..NX {
        out[i] += (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (h / 6.0);
    }
    (out, lambda)
}

/// One RK4 step of length `h`.
#[inline]
pub(super) fn rk4<T: Smooth>(core: &Core, x: &[T; NX], u: &[T; NU], h: f64) -> [T; NX] {
    rk4_with_lambda(core, x, u, h).0
}

/// The whole control period on dual numbers.
pub(super) fn propagate(
    core: &Core,
    x: &State,
    u: &Input,
    h: f64,
    substeps: usize,
    out: &mut Linearisation,
    lambdas: bool,
) {
    let mut xd: [D13; NX] = core::array::from_fn(|j| seed(x[j], j));
    let ud: [D13; NU] = [seed(u[0], NX), seed(u[1], NX + 1)];
    for j in 0..substeps {
        let (next, lam) = rk4_with_lambda(core, &xd, &ud, h);
        if lambdas {
            out.lambda[j] = lam.re;
            out.lambda_grad[j] = grad(&lam);
        }
        xd = next;
    }
    if lambdas {
        let (_, lam) = core.derivative(&xd, &ud);
        out.lambda[substeps] = lam.re;
        out.lambda_grad[substeps] = grad(&lam);
    }
    for (i, xi) in xd.iter().enumerate() {
        out.x_next[i] = xi.re;
        let g = grad(xi);
        for j in 0..NX {
            out.a[(i, j)] = g[j];
        }
        for k in 0..NU {
            out.b[(i, k)] = g[NX + k];
        }
    }
    out.points = if lambdas { substeps + 1 } else { 0 };
    out.newton_iterations = 0;
    out.converged = true;
}
