//! First derivatives of the box accelerations and the push force, in closed form on
//! f64.
//!
//! The implicit scheme needs ∂(q̈, λ)/∂(q, q̇, robot motion) at every Newton iterate and
//! at every converged stage. Through the generic model code that is one dual-number
//! evaluation per call, 3 directions in Newton and 11 in the sensitivity pass, and the
//! 11-wide pass pays 12 flops per operation even where most partials are zero (the
//! friction wrench depends on 4 inputs only). Here the chain rule is written out on the
//! few inputs each intermediate depends on. The values are computed in the same
//! operation order as [`Core::box_accel`] on f64, so they are the same bits; the
//! derivatives agree with the dual-number ones to rounding (tests below).
//!
//! Inputs z, in this order: box pose q (3), box twist q̇ (3), robot velocity (2), robot
//! acceleration (2). The robot position needs no column: the model depends on it only
//! through p_r − p_o, so ∂/∂p_r = −∂/∂(q_x, q_y).

use nalgebra::{SMatrix, SVector};
use num_dual::DualSVec64;

use crate::contact::RobotMotion;
use crate::friction::tanh_fast;
use crate::params::FrictionLaw;

use super::ground::Ground;
use super::implicit::{NS, Q0, R0, U0, W0};
use super::model::{Core, grad, konst, robot_flow, seed};
use super::{NP, NU, NX};

/// Number of inputs z.
pub(super) const NZ: usize = 10;
/// First column of the box pose.
pub(super) const Z_Q: usize = 0;
/// First column of the box twist.
pub(super) const Z_QD: usize = 3;
/// First column of the robot velocity.
pub(super) const Z_VEL: usize = 6;
/// First column of the robot acceleration.
pub(super) const Z_ACC: usize = 8;

/// q̈ and λ with their gradients with respect to z.
#[derive(Debug, Clone, Copy)]
pub(super) struct AccelJacobian {
    /// Box accelerations.
    pub acc: [f64; 3],
    /// Push force.
    pub lambda: f64,
    /// ∂q̈_i/∂z.
    pub d_acc: [[f64; NZ]; 3],
    /// ∂λ/∂z.
    pub d_lambda: [f64; NZ],
}

/// Friction wrench and its partials with respect to (θ_o, q̇_x, q̇_y, θ̇_o).
type WrenchJac = ([f64; 3], [[f64; 4]; 3]);

/// tanh(h s)/s for s² = `s2` and its derivative with respect to s², in the same
/// operation order as the generic `tanh_over_s` for the value.
#[inline(always)]
fn tanh_over_s_d(s2: f64, h: f64) -> (f64, f64) {
    let x2 = s2 * (h * h);
    if x2 < 1e-4 {
        let series =
            1.0 - x2 * (1.0 / 3.0) + x2 * x2 * (2.0 / 15.0) - x2 * x2 * x2 * (17.0 / 315.0);
        // d/dx² of the series, times dx²/ds² = h² and the outer factor h
        let dseries = -(1.0 / 3.0) + x2 * (4.0 / 15.0) - x2 * x2 * (51.0 / 315.0);
        (series * h, dseries * (h * h * h))
    } else {
        let s = s2.sqrt();
        let t = tanh_fast(s * h);
        let g = t / s;
        // g = t/s: dg/ds = (h (1 − t²) − g)/s, ds/ds² = 1/(2s)
        (g, (h * (1.0 - t * t) - g) / (2.0 * s2))
    }
}

/// The friction wrench of [`Ground::wrench`] on f64 with its partials.
#[inline]
fn wrench_jac(ground: &Ground, (s, co): (f64, f64), t: [f64; 3]) -> WrenchJac {
    let (mut fx, mut fy, mut tau) = (0.0, 0.0, 0.0);
    let mut d = [[0.0; 4]; 3];
    let hk = ground.half_k;
    for (p, &load) in ground.points.points().iter().zip(ground.points.loads()) {
        let rx = co * p[0] - s * p[1];
        let ry = s * p[0] + co * p[1];
        let vx = t[0] - t[2] * ry;
        let vy = t[1] + t[2] * rx;
        let scale = -ground.mu * load;
        // (px, py) and the 2 × 2 matrix ∂(px, py)/∂(vx, vy)
        let (px, py, pxx, pxy, pyy) = match ground.law {
            FrictionLaw::Componentwise => {
                let (tx, ty) = (tanh_fast(vx * hk), tanh_fast(vy * hk));
                (tx, ty, hk * (1.0 - tx * tx), 0.0, hk * (1.0 - ty * ty))
            }
            FrictionLaw::Isotropic => {
                let (g, dg) = tanh_over_s_d(vx * vx + vy * vy, hk);
                let two_dg = 2.0 * dg;
                (
                    g * vx,
                    g * vy,
                    g + two_dg * vx * vx,
                    two_dg * vx * vy,
                    g + two_dg * vy * vy,
                )
            }
        };
        let gx = scale * px;
        let gy = scale * py;
        fx += gx;
        fy += gy;
        tau += rx * gy - ry * gx;
        // ∂(vx, vy)/∂(θ, q̇): ∂r/∂θ = (−ry, rx)
        let dvx = [-t[2] * rx, 1.0, 0.0, -ry];
        let dvy = [-t[2] * ry, 0.0, 1.0, rx];
        for k in 0..4 {
            let dgx = scale * (pxx * dvx[k] + pxy * dvy[k]);
            let dgy = scale * (pxy * dvx[k] + pyy * dvy[k]);
            d[0][k] += dgx;
            d[1][k] += dgy;
            d[2][k] += rx * dgy - ry * dgx;
        }
        // the lever arm's own rotation
        d[2][0] += -ry * gy - rx * gx;
    }
    ([fx, fy, tau], d)
}

/// ∂ of a 2-vector dot product a·b with a = n or n⊥ of the box heading: helper sums.
#[inline(always)]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Box accelerations, push force and their gradients for the box at pose `q`, twist
/// `qd`, the robot moving as `robot`: [`Core::box_accel`] with derivatives. Only the
/// first `cols` columns of z are filled (the others stay zero): Newton needs the box's
/// own 6 ([`Z_VEL`]), the sensitivity pass all [`NZ`].
pub(super) fn box_accel_jac(
    core: &Core,
    robot: &RobotMotion<f64>,
    q: [f64; 3],
    qd: [f64; 3],
    cols: usize,
) -> AccelJacobian {
    let (s, co) = q[2].sin_cos();
    let (wr, dwr) = wrench_jac(&core.ground, (s, co), qd);

    // Contact terms, as `face_terms_sc`.
    let no = core.normal_o;
    let n = [co * no[0] - s * no[1], s * no[0] + co * no[1]];
    let n_perp = [-n[1], n[0]];
    let delta = [robot.pos[0] - q[0], robot.pos[1] - q[1]];
    let delta_dot = [robot.vel[0] - qd[0], robot.vel[1] - qd[1]];
    let jac = [n[0], n[1], delta[0] * n[1] - delta[1] * n[0]];
    let n_delta = dot(n, delta);
    let depth = (core.offset + core.radius) - n_delta;
    let rate = jac[0] * qd[0] + jac[1] * qd[1] + jac[2] * qd[2] - dot(n, robot.vel);
    let w = qd[2];
    let np_ddot = dot(n_perp, delta_dot);
    let gamma = w * w * n_delta - w * np_ddot * 2.0 - dot(n, robot.acc);

    // Their partials. ∂n/∂θ = n⊥, ∂n⊥/∂θ = −n, ∂δ/∂q_xy = −I, ∂δ̇/∂q̇_xy = −I.
    let np_delta = dot(n_perp, delta);
    let mut d_jac = [[0.0; NZ]; 3];
    d_jac[0][Z_Q + 2] = n_perp[0];
    d_jac[1][Z_Q + 2] = n_perp[1];
    d_jac[2][Z_Q] = -n[1];
    d_jac[2][Z_Q + 1] = n[0];
    d_jac[2][Z_Q + 2] = n_delta;
    let mut d_depth = [0.0; NZ];
    d_depth[Z_Q] = n[0];
    d_depth[Z_Q + 1] = n[1];
    d_depth[Z_Q + 2] = -np_delta;
    let mut d_rate = [0.0; NZ];
    for (k, slot) in d_rate.iter_mut().enumerate() {
        *slot = d_jac[0][k] * qd[0] + d_jac[1][k] * qd[1] + d_jac[2][k] * qd[2];
    }
    d_rate[Z_Q + 2] -= dot(n_perp, robot.vel);
    for i in 0..3 {
        d_rate[Z_QD + i] += jac[i];
    }
    d_rate[Z_VEL] -= n[0];
    d_rate[Z_VEL + 1] -= n[1];
    let mut d_gamma = [0.0; NZ];
    let ww = w * w;
    d_gamma[Z_Q] = -ww * n[0];
    d_gamma[Z_Q + 1] = -ww * n[1];
    d_gamma[Z_Q + 2] = ww * np_delta + 2.0 * w * dot(n, delta_dot) - dot(n_perp, robot.acc);
    d_gamma[Z_QD] = 2.0 * w * n_perp[0];
    d_gamma[Z_QD + 1] = 2.0 * w * n_perp[1];
    d_gamma[Z_QD + 2] = 2.0 * w * n_delta - 2.0 * np_ddot;
    d_gamma[Z_VEL] = -2.0 * w * n_perp[0];
    d_gamma[Z_VEL + 1] = -2.0 * w * n_perp[1];
    d_gamma[Z_ACC] = -n[0];
    d_gamma[Z_ACC + 1] = -n[1];

    // The KKT solve, as `solve_kkt`.
    let m = core.mass;
    let stab = core.stab;
    let cm = [jac[0] / m[0], jac[1] / m[1], jac[2] / m[2]];
    let schur = cm[0] * jac[0] + cm[1] * jac[1] + cm[2] * jac[2];
    let a2 = 2.0 * stab.alpha;
    let b2 = stab.beta * stab.beta;
    let gt = gamma + rate * a2 + depth * b2;
    let lambda = (cm[0] * wr[0] + cm[1] * wr[1] + cm[2] * wr[2] + gt) / schur;
    let acc = [
        (wr[0] - jac[0] * lambda) / m[0],
        (wr[1] - jac[1] * lambda) / m[1],
        (wr[2] - jac[2] * lambda) / m[2],
    ];
    // ∂ of the wrench on z: it depends on θ_o (column Z_Q + 2) and q̇.
    let mut d_wr = [[0.0; NZ]; 3];
    for i in 0..3 {
        d_wr[i][Z_Q + 2] = dwr[i][0];
        for j in 0..3 {
            d_wr[i][Z_QD + j] = dwr[i][1 + j];
        }
    }
    let mut d_lambda = [0.0; NZ];
    let mut d_acc = [[0.0; NZ]; 3];
    // Reciprocals for the derivative loop only (the values above divide, as the
    // generic model does, to keep its bits): 7 divisions per column otherwise.
    let inv_m = [1.0 / m[0], 1.0 / m[1], 1.0 / m[2]];
    let inv_schur = 1.0 / schur;
    for k in 0..cols.min(NZ) {
        let mut d_num = d_gamma[k] + d_rate[k] * a2 + d_depth[k] * b2;
        let mut d_schur = 0.0;
        for i in 0..3 {
            // ∂(c_i/m_i) w_i and ∂(c_i²/m_i)
            d_num += d_jac[i][k] * inv_m[i] * wr[i] + cm[i] * d_wr[i][k];
            d_schur += 2.0 * cm[i] * d_jac[i][k];
        }
        let dl = (d_num - lambda * d_schur) * inv_schur;
        d_lambda[k] = dl;
        for i in 0..3 {
            d_acc[i][k] = (d_wr[i][k] - d_jac[i][k] * lambda - jac[i] * dl) * inv_m[i];
        }
    }
    AccelJacobian {
        acc,
        lambda,
        d_acc,
        d_lambda,
    }
}

/// Partials of one implicit stage's residual G and push force at the converged twist,
/// in the sensitivity pass's direction layout (see `implicit::direction`).
pub(super) struct StagePartials {
    /// ∂robot⁺_i/∂(θ, v, ω, a, α) of the robot at the end of the stage.
    pub rn_grad: [SVector<f64, 5>; 5],
    /// ∂G/∂(w, c_q, robot (θ, v, ω), u).
    pub gmat: SMatrix<f64, 3, NS>,
    /// λ at the end of the stage.
    pub lambda: f64,
    /// ∂λ in the same directions.
    pub lg: SVector<f64, NS>,
}

/// ∂/∂m of a function of the robot motion, from its z-gradient `d` and the motion's
/// dual parts in the M directions m (position through −∂/∂q_xy).
#[inline(always)]
fn through_motion<const M: usize>(d: &[f64; NZ], mg: &[SVector<f64, M>; 6]) -> SVector<f64, M> {
    let mut out = SVector::<f64, M>::zeros();
    let dz = [
        -d[Z_Q],
        -d[Z_Q + 1],
        d[Z_VEL],
        d[Z_VEL + 1],
        d[Z_ACC],
        d[Z_ACC + 1],
    ];
    for (g, &c) in mg.iter().zip(dz.iter()) {
        for m in 0..M {
            out[m] += c * g[m];
        }
    }
    out
}

/// The robot motion's value and its dual parts (position, velocity, acceleration).
fn split_motion<const M: usize>(
    m: &RobotMotion<DualSVec64<M>>,
) -> (RobotMotion<f64>, [SVector<f64, M>; 6]) {
    let re = RobotMotion {
        pos: [m.pos[0].re, m.pos[1].re],
        vel: [m.vel[0].re, m.vel[1].re],
        acc: [m.acc[0].re, m.acc[1].re],
    };
    let g = [
        grad(&m.pos[0]),
        grad(&m.pos[1]),
        grad(&m.vel[0]),
        grad(&m.vel[1]),
        grad(&m.acc[0]),
        grad(&m.acc[1]),
    ];
    (re, g)
}

/// [`StagePartials`] of the stage from pseudo-state `x` under `u` (robot flow `tau`,
/// box step `eta`) at twist `w`: the robot by a 5-direction dual pass (it is cheap and
/// needed for the robot rows anyway), the box model in closed form.
pub(super) fn stage_partials(
    core: &Core,
    x: &[f64; NX],
    u: &[f64; NU],
    tau: f64,
    eta: f64,
    w: [f64; 3],
) -> StagePartials {
    let h = eta;
    let r: [DualSVec64<5>; 5] = [
        konst(x[0]),
        konst(x[1]),
        seed(x[2], 0),
        seed(x[3], 1),
        seed(x[4], 2),
    ];
    let ud = [seed(u[0], 3), seed(u[1], 4)];
    let rn = robot_flow(r, ud, tau);
    let motion = RobotMotion::unicycle(rn[0], rn[1], rn[2], rn[3], rn[4], ud[0]);
    let (m_re, mg) = split_motion(&motion);
    let q = [w[0] * h + x[5], w[1] * h + x[6], w[2] * h + x[7]];
    let aj = box_accel_jac(core, &m_re, q, w, NZ);
    let mut gmat = SMatrix::<f64, 3, NS>::zeros();
    let mut lg = SVector::<f64, NS>::zeros();
    for i in 0..4 {
        let d = if i < 3 { &aj.d_acc[i] } else { &aj.d_lambda };
        // G_i = w_i − h A_i − c_w,i; λ enters unscaled
        let (f, id) = if i < 3 { (-h, 1.0) } else { (1.0, 0.0) };
        let mut row = [0.0; NS];
        for j in 0..3 {
            // q = c_q + h w
            row[W0 + j] = f * (d[Z_Q + j] * h + d[Z_QD + j]);
            row[Q0 + j] = f * d[Z_Q + j];
        }
        let dm = through_motion(d, &mg);
        for k in 0..3 {
            row[R0 + k] = f * dm[k];
        }
        for k in 0..NU {
            row[U0 + k] = f * dm[3 + k];
        }
        if i < 3 {
            row[W0 + i] += id;
            for (j, v) in row.iter().enumerate() {
                gmat[(i, j)] = *v;
            }
        } else {
            lg = SVector::from(row);
        }
    }
    StagePartials {
        rn_grad: [
            grad(&rn[0]),
            grad(&rn[1]),
            grad(&rn[2]),
            grad(&rn[3]),
            grad(&rn[4]),
        ],
        gmat,
        lambda: aj.lambda,
        lg,
    }
}

/// λ of the continuous model at (x, u) and ∂λ/∂(x, u), state entries first.
pub(super) fn start_lambda_partials(core: &Core, x: &[f64; NX], u: &[f64; NU]) -> (f64, [f64; NP]) {
    // the motion's directions: θ, v, ω, a (α does not move the centre)
    let motion = RobotMotion::unicycle(
        konst::<4>(x[0]),
        konst(x[1]),
        seed(x[2], 0),
        seed(x[3], 1),
        seed(x[4], 2),
        seed(u[0], 3),
    );
    let (m_re, mg) = split_motion(&motion);
    let aj = box_accel_jac(core, &m_re, [x[5], x[6], x[7]], [x[8], x[9], x[10]], NZ);
    let d = &aj.d_lambda;
    let dm = through_motion(d, &mg);
    let mut g = [0.0; NP];
    g[0] = -d[Z_Q];
    g[1] = -d[Z_Q + 1];
    g[2] = dm[0];
    g[3] = dm[1];
    g[4] = dm[2];
    g[5..8].copy_from_slice(&d[Z_Q..Z_Q + 3]);
    g[8..11].copy_from_slice(&d[Z_QD..Z_QD + 3]);
    g[NX] = dm[3];
    (aj.lambda, g)
}

#[cfg(test)]
mod tests;
