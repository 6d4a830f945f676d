//! The default scheme: the robot's flow, then an implicit Euler step of the box solved
//! by Newton's method, with sensitivities from the implicit function theorem.
//!
//! Unknown: the box twist at the end of the sub-step, w = q̇⁺. With q⁺ = q + h w the
//! step is the root of
//!
//! ```text
//!   G(w; x, u) = w − q̇ − h A(q + h w, w, robot⁺(x, u)) = 0,
//! ```
//!
//! A the box accelerations of the KKT solve. Then ∂w/∂p = −G_w⁻¹ G_p for every p in
//! (x, u), and ∂q⁺/∂p = ∂q/∂p + h ∂w/∂p.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::contact::RobotMotion;

use super::jacobian::{
    StagePartials, Z_Q, Z_QD, Z_VEL, box_accel_jac, stage_partials, start_lambda_partials,
};
use super::model::{Core, robot_flow};
use super::{Input, Linearisation, NU, NX, Scheme, State, to_arr};

/// Directions of the sensitivity pass, see [`direction`].
pub(super) const NS: usize = 11;

/// Newton iteration cap per sub-step. With the line search the solve converges in
/// 3–8 iterations over the whole state range the tests sweep; the cap only bounds the
/// worst case (a bad linearisation point) in the real-time loop.
const MAX_NEWTON: usize = 30;
/// A full Newton step this small (relative) is taken as the last: convergence is
/// quadratic there, so the error after it is about its square, below rounding.
const STEP_TOL: f64 = 1e-8;
/// Halvings of the line search before a step is taken whatever its merit.
const MAX_HALVINGS: usize = 12;

/// The Newton solve of one sub-step.
pub(super) struct Solve {
    /// Robot [x, y, θ, v, ω] at the end of the sub-step.
    pub robot: [f64; 5],
    /// The box twist at the end.
    pub twist: [f64; 3],
    pub iterations: usize,
    pub converged: bool,
}

fn norm(g: &[f64; 3]) -> f64 {
    (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
}

/// G and ∂G/∂w at w, with the end-of-step robot motion held fixed.
fn eval3(
    core: &Core,
    w: [f64; 3],
    x: &[f64; NX],
    robot: &RobotMotion<f64>,
    eta: f64,
) -> ([f64; 3], Matrix3<f64>) {
    let h = eta;
    let q = [w[0] * h + x[5], w[1] * h + x[6], w[2] * h + x[7]];
    let aj = box_accel_jac(core, robot, q, w, Z_VEL);
    let mut g = [0.0; 3];
    let mut jac = Matrix3::zeros();
    for i in 0..3 {
        g[i] = w[i] - aj.acc[i] * h - x[8 + i];
        let d = &aj.d_acc[i];
        for j in 0..3 {
            // q = c_q + h w: ∂A/∂w = h ∂A/∂q + ∂A/∂q̇
            let da = d[Z_Q + j] * h + d[Z_QD + j];
            jac[(i, j)] = if i == j { 1.0 } else { 0.0 } - da * h;
        }
    }
    (g, jac)
}

/// Solves one implicit stage from the pseudo-state `x` (robot start, box pose and twist
/// offsets c_q, c_w) under `u`: the robot flows for `tau`, and the stage twist solves
/// W = c_w + η A(c_q + η W, W, robot(τ)). Implicit Euler is τ = η = h.
pub(super) fn solve(
    core: &Core,
    x: &[f64; NX],
    u: &[f64; NU],
    tau: f64,
    eta: f64,
    guess: [f64; 3],
) -> Solve {
    let h = eta;
    let robot = robot_flow([x[0], x[1], x[2], x[3], x[4]], *u, tau);
    let motion = RobotMotion::unicycle(robot[0], robot[1], robot[2], robot[3], robot[4], u[0]);
    let mut w = guess;
    let (mut g, mut jac) = eval3(core, w, x, &motion, h);
    let mut iterations = 0;
    let mut converged = false;
    while iterations < MAX_NEWTON {
        let gn = norm(&g);
        if !gn.is_finite() {
            break;
        }
        if gn == 0.0 {
            converged = true;
            break;
        }
        let Some(delta) = jac.lu().solve(&Vector3::new(-g[0], -g[1], -g[2])) else {
            break;
        };
        iterations += 1;
        let scale = 1.0 + w[0].abs().max(w[1].abs()).max(w[2].abs());
        if delta.amax() <= STEP_TOL * scale {
            // At the rounding floor |G| need not decrease any more: take the last
            // (tiny) full step without a line search.
            w = [w[0] + delta[0], w[1] + delta[1], w[2] + delta[2]];
            converged = true;
            break;
        }
        // Backtracking on |G|: plain Newton cycles between the two saturated branches
        // of tanh when a fast box comes to rest within the step.
        let mut t = 1.0;
        let mut halvings = 0;
        let (trial, gt, jt) = loop {
            let trial = [
                w[0] + t * delta[0],
                w[1] + t * delta[1],
                w[2] + t * delta[2],
            ];
            let (gt, jt) = eval3(core, trial, x, &motion, h);
            if norm(&gt) <= (1.0 - 1e-4 * t) * gn || halvings >= MAX_HALVINGS {
                break (trial, gt, jt);
            }
            t *= 0.5;
            halvings += 1;
        };
        w = trial;
        g = gt;
        jac = jt;
    }
    Solve {
        robot,
        twist: w,
        iterations,
        converged,
    }
}

/// The state after one sub-step and the solve's diagnostics.
pub(super) fn substep(
    core: &Core,
    x: &[f64; NX],
    u: &[f64; NU],
    h: f64,
    scheme: Scheme,
) -> ([f64; NX], usize, bool) {
    match scheme {
        Scheme::Sdirk2 => {
            let s1 = solve(core, x, u, GAMMA * h, GAMMA * h, [x[8], x[9], x[10]]);
            let y2 = sdirk_second_start(x, &s1.twist, h);
            let s2 = solve(core, &y2, u, h, GAMMA * h, second_guess(x, &s1.twist));
            (
                assemble(&y2, &s2, GAMMA * h),
                s1.iterations + s2.iterations,
                s1.converged && s2.converged,
            )
        }
        _ => {
            let s = solve(core, x, u, h, h, [x[8], x[9], x[10]]);
            (assemble(x, &s, h), s.iterations, s.converged)
        }
    }
}

/// SDIRK2's diagonal coefficient γ = 1 − 1/√2 (L-stable, second order, stiffly
/// accurate: the second stage is the step's result).
pub(super) const GAMMA: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;
/// (1 − γ)/γ: stage 1's acceleration A₁ = (W₁ − q̇)/(γh) enters stage 2 with weight
/// (1 − γ)h, i.e. as (1 − γ)/γ · (W₁ − q̇).
const SECOND_W: f64 = (1.0 - GAMMA) / GAMMA;

/// Newton's starting point for SDIRK2's second stage: the first stage's twist (a
/// linear extrapolation to the end of the step measured no better).
fn second_guess(_x: &[f64; NX], w1: &[f64; 3]) -> [f64; 3] {
    *w1
}

/// The pseudo-state of SDIRK2's second stage: robot start, c_q = q + (1 − γ)h W₁,
/// c_w = q̇ + (1 − γ)/γ (W₁ − q̇).
fn sdirk_second_start(x: &[f64; NX], w1: &[f64; 3], h: f64) -> [f64; NX] {
    let mut y = *x;
    for i in 0..3 {
        y[5 + i] = x[5 + i] + (1.0 - GAMMA) * h * w1[i];
        y[8 + i] = x[8 + i] + SECOND_W * (w1[i] - x[8 + i]);
    }
    y
}

fn assemble(x: &[f64; NX], s: &Solve, h: f64) -> [f64; NX] {
    let w = s.twist;
    [
        s.robot[0],
        s.robot[1],
        s.robot[2],
        s.robot[3],
        s.robot[4],
        x[5] + h * w[0],
        x[6] + h * w[1],
        x[7] + h * w[2],
        w[0],
        w[1],
        w[2],
    ]
}

/// Dual direction layout of the sensitivity pass: the unknown w, then the box pose,
/// the robot's (θ, v, ω) and the input of the sub-step's start. The start twist enters
/// G only as −q̇, handled in closed form. The robot's position needs no direction of its
/// own: the model depends on it only through p_r − p_o (translation invariance), so its
/// derivatives are minus those of the box position (11 directions instead of 13).
pub(super) const W0: usize = 0;
pub(super) const Q0: usize = 3;
pub(super) const R0: usize = 6;
pub(super) const U0: usize = 9;

/// The dual direction carrying the direct dependence on state entry `j`, and its sign.
fn direction(j: usize) -> Option<(usize, f64)> {
    match j {
        0 | 1 => Some((Q0 + j, -1.0)),
        2..=4 => Some((R0 + j - 2, 1.0)),
        5..=7 => Some((Q0 + j - 5, 1.0)),
        _ => None,
    }
}

/// One sub-step's Jacobians and end-of-step push force with its gradient, all with
/// respect to the sub-step's own start (x, u).
struct SubstepLinearisation {
    x_next: [f64; NX],
    jx: SMatrix<f64, NX, NX>,
    ju: SMatrix<f64, NX, NU>,
    lambda: f64,
    lambda_x: SMatrix<f64, 1, NX>,
    lambda_u: SMatrix<f64, 1, NU>,
    solve: Solve,
}

fn linearise_stage(
    core: &Core,
    x: &[f64; NX],
    u: &[f64; NU],
    tau: f64,
    eta: f64,
    guess: [f64; 3],
) -> SubstepLinearisation {
    let s = solve(core, x, u, tau, eta, guess);
    let h = eta;
    let StagePartials {
        rn_grad,
        gmat,
        lambda: lam,
        lg,
    } = stage_partials(core, x, u, tau, eta, s.twist);
    let gw: Matrix3<f64> = gmat.fixed_view::<3, 3>(0, W0).into_owned();
    let (gw_inv, ok) = match gw.try_inverse() {
        Some(m) => (m, true),
        None => (Matrix3::zeros(), false),
    };
    // ∂w/∂x_j and ∂w/∂u_k
    let mut dw_dx = SMatrix::<f64, 3, NX>::zeros();
    for j in 0..NX {
        let col = match direction(j) {
            Some((d, sign)) => -(gw_inv * gmat.column(d)) * sign,
            // G = w − q̇ − …: ∂G/∂q̇_i = −e_i
            None => gw_inv.column(j - 8).into_owned(),
        };
        dw_dx.set_column(j, &col);
    }
    let mut dw_du = SMatrix::<f64, 3, NU>::zeros();
    for k in 0..NU {
        dw_du.set_column(k, &(-(gw_inv * gmat.column(U0 + k))));
    }
    let mut jx = SMatrix::<f64, NX, NX>::zeros();
    let mut ju = SMatrix::<f64, NX, NU>::zeros();
    for (i, gr) in rn_grad.iter().enumerate() {
        // the position only shifts: ∂(x, y)⁺/∂(x, y) = I
        if i < 2 {
            jx[(i, i)] = 1.0;
        }
        for j in 2..5 {
            jx[(i, j)] = gr[j - 2];
        }
        for k in 0..NU {
            ju[(i, k)] = gr[3 + k];
        }
    }
    for i in 0..3 {
        for j in 0..NX {
            jx[(8 + i, j)] = dw_dx[(i, j)];
            jx[(5 + i, j)] = h * dw_dx[(i, j)];
        }
        jx[(5 + i, 5 + i)] += 1.0;
        for k in 0..NU {
            ju[(8 + i, k)] = dw_du[(i, k)];
            ju[(5 + i, k)] = h * dw_du[(i, k)];
        }
    }
    let lw = SMatrix::<f64, 1, 3>::new(lg[W0], lg[W0 + 1], lg[W0 + 2]);
    let mut lambda_x = lw * dw_dx;
    for j in 0..NX {
        if let Some((d, sign)) = direction(j) {
            lambda_x[j] += sign * lg[d];
        }
    }
    let mut lambda_u = lw * dw_du;
    for k in 0..NU {
        lambda_u[k] += lg[U0 + k];
    }
    let mut solve = s;
    solve.converged &= ok;
    SubstepLinearisation {
        x_next: assemble(x, &solve, h),
        jx,
        ju,
        lambda: lam,
        lambda_x,
        lambda_u,
        solve,
    }
}

/// λ and its gradient at the start of the period, from the continuous model.
pub(super) fn start_lambda(core: &Core, x: &[f64; NX], u: &[f64; NU]) -> (f64, super::Gradient) {
    let (lam, g) = start_lambda_partials(core, x, u);
    (lam, super::Gradient::from(g))
}

/// The sub-step grid of a control period.
#[derive(Debug, Clone, Copy)]
pub(super) struct Grid {
    /// Sub-step length, s.
    pub h: f64,
    pub substeps: usize,
    pub scheme: Scheme,
}

/// The whole control period: `substeps` sub-steps, Jacobians chained, push forces
/// and their gradients on the grid when `lambdas`.
pub(super) fn propagate(
    core: &Core,
    x: &State,
    u: &Input,
    grid: Grid,
    out: &mut Linearisation,
    lambdas: bool,
) {
    let Grid {
        h,
        substeps,
        scheme,
    } = grid;
    let uu = [u[0], u[1]];
    let mut xs = to_arr(x);
    out.a = SMatrix::identity();
    out.b = SMatrix::zeros();
    out.newton_iterations = 0;
    out.converged = true;
    out.points = if lambdas { substeps + 1 } else { 0 };
    if lambdas {
        let (l, g) = start_lambda(core, &xs, &uu);
        out.lambda[0] = l;
        out.lambda_grad[0] = g;
    }
    for j in 0..substeps {
        let s = match scheme {
            Scheme::Sdirk2 => linearise_sdirk2(core, &xs, &uu, h),
            _ => linearise_stage(core, &xs, &uu, h, h, [xs[8], xs[9], xs[10]]),
        };
        if lambdas {
            let gx = s.lambda_x * out.a;
            let gu = s.lambda_x * out.b + s.lambda_u;
            let g = &mut out.lambda_grad[j + 1];
            for i in 0..NX {
                g[i] = gx[i];
            }
            for k in 0..NU {
                g[NX + k] = gu[k];
            }
            out.lambda[j + 1] = s.lambda;
        }
        if j == 0 {
            // (A, B) = (I, 0) so far: skip the 11 × 11 products
            out.a = s.jx;
            out.b = s.ju;
        } else {
            out.a = s.jx * out.a;
            out.b = s.jx * out.b + s.ju;
        }
        out.newton_iterations += s.solve.iterations;
        out.converged &= s.solve.converged;
        xs = s.x_next;
    }
    out.x_next = State::from(xs);
}

/// One SDIRK2 sub-step: two implicit stages, the second started from a pseudo-state
/// affine in the first stage's twist, Jacobians chained through it.
fn linearise_sdirk2(core: &Core, x: &[f64; NX], u: &[f64; NU], h: f64) -> SubstepLinearisation {
    let s1 = linearise_stage(core, x, u, GAMMA * h, GAMMA * h, [x[8], x[9], x[10]]);
    let w1 = s1.solve.twist;
    let y2 = sdirk_second_start(x, &w1, h);
    let s2 = linearise_stage(core, &y2, u, h, GAMMA * h, second_guess(x, &w1));
    // ∂y₂/∂(x, u): identity on the robot, affine in W₁ = rows 8..11 of stage 1.
    let mut yx = SMatrix::<f64, NX, NX>::identity();
    let mut yu = SMatrix::<f64, NX, NU>::zeros();
    for i in 0..3 {
        for j in 0..NX {
            yx[(5 + i, j)] += (1.0 - GAMMA) * h * s1.jx[(8 + i, j)];
            yx[(8 + i, j)] = SECOND_W * s1.jx[(8 + i, j)];
        }
        yx[(8 + i, 8 + i)] += 1.0 - SECOND_W;
        for k in 0..NU {
            yu[(5 + i, k)] = (1.0 - GAMMA) * h * s1.ju[(8 + i, k)];
            yu[(8 + i, k)] = SECOND_W * s1.ju[(8 + i, k)];
        }
    }
    // ∂y₂/∂x differs from the identity only in the box rows 5..11
    let tail = s2.jx.fixed_columns::<6>(5);
    let mut jx = s2.jx;
    jx.fixed_columns_mut::<6>(5).fill(0.0);
    jx += tail * yx.fixed_rows::<6>(5);
    let ju = tail * yu.fixed_rows::<6>(5) + s2.ju;
    let lambda_x = s2.lambda_x * yx;
    let lambda_u = s2.lambda_x * yu + s2.lambda_u;
    let mut solve = s2.solve;
    solve.iterations += s1.solve.iterations;
    solve.converged &= s1.solve.converged;
    SubstepLinearisation {
        x_next: s2.x_next,
        jx,
        ju,
        lambda: s2.lambda,
        lambda_x,
        lambda_u,
        solve,
    }
}
