//! The robot–box contact constraint and the KKT solve of the paper's Eq. 5.
//!
//! The robot is velocity controlled: its motion p_r(t) is given and the box does not
//! push it back. Contact is frictionless, so the push force acts along the contact
//! normal n (unit, world frame, from the box towards the robot centre) with magnitude
//! λ ≥ 0. Let h(q_o) be the penetration depth of the robot's disk into the footprint
//! (h = 0 on contact; h = −gap). Then
//!
//! ```text
//!   ḣ = C q̇_o − n·ṗ_r,      C = [n_x, n_y, r × n]      (r: centroid → contact point)
//!   ḧ = C q̈_o + γ
//! ```
//!
//! and Newton–Euler with the push force −Cᵀλ gives the KKT system
//!
//! ```text
//!   ⎡ M  Cᵀ⎤ ⎡q̈_o⎤   ⎡ w_g ⎤
//!   ⎣ C  0 ⎦ ⎣ λ  ⎦ = ⎣ −γ̃  ⎦,   γ̃ = γ + 2α ḣ + β² h,   M = diag(m, m, I),
//! ```
//!
//! where the Baumgarte terms (α, β) pull the constraint drift back to zero instead of
//! letting it accumulate. For the pushed face x = −W_o/2 (n = −(cos θ_o, sin θ_o)) C is
//! exactly the paper's C = [−cos θ_o, −sin θ_o, −sin θ_o (x_r − x_o) + cos θ_o (y_r − y_o)]
//! and γ its g. With M diagonal the system has the closed form
//! λ = (C M⁻¹ w_g + γ̃) / (C M⁻¹ Cᵀ), q̈_o = M⁻¹ (w_g − Cᵀ λ); a test checks it against a
//! general LU solve of the 4 × 4 matrix.

use crate::geometry::Vec2;
use crate::real::{Real, c};

/// The robot centre's motion in the world frame: position, velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotMotion<T> {
    /// Position, m.
    pub pos: [T; 2],
    /// Velocity, m/s.
    pub vel: [T; 2],
    /// Acceleration, m/s².
    pub acc: [T; 2],
}

impl<T: Real> RobotMotion<T> {
    /// The motion of a unicycle at pose (x, y, θ) with forward velocity v, yaw rate ω,
    /// forward acceleration a (ω's rate does not move the centre).
    pub fn unicycle(x: T, y: T, theta: T, v: T, omega: T, a: T) -> Self {
        let (s, co) = theta.sin_cos();
        let vw = v * omega;
        Self {
            pos: [x, y],
            vel: [v * co, v * s],
            acc: [a * co - vw * s, a * s + vw * co],
        }
    }
}

/// The constraint quantities of one contact at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTerms<T> {
    /// Penetration depth h, m (negative: a gap).
    pub depth: T,
    /// Its rate ḣ, m/s (positive: closing).
    pub rate: T,
    /// The constraint Jacobian C = ∂ḣ/∂q̇_o.
    pub jac: [T; 3],
    /// γ = ḧ − C q̈_o: the part of the constraint acceleration not due to the box's.
    pub gamma: T,
    /// The contact normal n, world frame, from the box towards the robot.
    pub normal: [T; 2],
}

fn cross<T: Real>(a: [T; 2], b: [T; 2]) -> T {
    a[0] * b[1] - a[1] * b[0]
}

fn dot<T: Real>(a: [T; 2], b: [T; 2]) -> T {
    a[0] * b[0] + a[1] * b[1]
}

fn rot<T: Real>(s: T, co: T, v: Vec2) -> [T; 2] {
    [co * v[0] - s * v[1], s * v[0] + co * v[1]]
}

/// Contact of a disk of `radius` with the face whose object-frame outward normal is
/// `normal_o` and which lies on `normal_o · p = offset`, for the box at pose `q` with
/// twist `qd` and the robot moving as `robot`.
pub fn face_terms<T: Real>(
    normal_o: Vec2,
    offset: f64,
    radius: f64,
    q: [T; 3],
    qd: [T; 3],
    robot: &RobotMotion<T>,
) -> ContactTerms<T> {
    face_terms_sc(normal_o, offset, radius, q[2].sin_cos(), q, qd, robot)
}

/// [`face_terms`] with `(sin θ_o, cos θ_o)` of the box heading q\[2\] given, for
/// callers that have them already (the World computes them once per stage for the
/// friction and the contact together).
#[inline]
pub fn face_terms_sc<T: Real>(
    normal_o: Vec2,
    offset: f64,
    radius: f64,
    (s, co): (T, T),
    q: [T; 3],
    qd: [T; 3],
    robot: &RobotMotion<T>,
) -> ContactTerms<T> {
    let n = rot(s, co, normal_o);
    let n_perp = [-n[1], n[0]];
    let delta = [robot.pos[0] - q[0], robot.pos[1] - q[1]];
    let delta_dot = [robot.vel[0] - qd[0], robot.vel[1] - qd[1]];
    let jac = [n[0], n[1], cross(delta, n)];
    let depth = c::<T>(offset + radius) - dot(n, delta);
    let rate = jac[0] * qd[0] + jac[1] * qd[1] + jac[2] * qd[2] - dot(n, robot.vel);
    let w = qd[2];
    let gamma = w * w * dot(n, delta) - w * dot(n_perp, delta_dot) * 2.0 - dot(n, robot.acc);
    ContactTerms {
        depth,
        rate,
        jac,
        gamma,
        normal: n,
    }
}

/// Contact of a disk of `radius` with the footprint corner at object-frame `corner_o`.
/// The robot centre must not sit exactly on the corner (the normal is undefined).
pub fn corner_terms<T: Real>(
    corner_o: Vec2,
    radius: f64,
    q: [T; 3],
    qd: [T; 3],
    robot: &RobotMotion<T>,
) -> ContactTerms<T> {
    corner_terms_sc(corner_o, radius, q[2].sin_cos(), q, qd, robot)
}

/// [`corner_terms`] with `(sin θ_o, cos θ_o)` of the box heading q\[2\] given.
#[inline]
pub fn corner_terms_sc<T: Real>(
    corner_o: Vec2,
    radius: f64,
    (s, co): (T, T),
    q: [T; 3],
    qd: [T; 3],
    robot: &RobotMotion<T>,
) -> ContactTerms<T> {
    let r = rot(s, co, corner_o);
    let w = qd[2];
    let u = [robot.pos[0] - q[0] - r[0], robot.pos[1] - q[1] - r[1]];
    // velocity of the corner: ṗ_o + θ̇ ẑ × r
    let u_dot = [
        robot.vel[0] - qd[0] + w * r[1],
        robot.vel[1] - qd[1] - w * r[0],
    ];
    let len = dot(u, u).sqrt();
    let n = [u[0] / len, u[1] / len];
    let jac = [n[0], n[1], cross(r, n)];
    let depth = c::<T>(radius) - len;
    let rate = -dot(n, u_dot);
    let nu = dot(n, u_dot);
    let gamma = -dot(n, robot.acc) - w * w * dot(n, r) - (dot(u_dot, u_dot) - nu * nu) / len;
    ContactTerms {
        depth,
        rate,
        jac,
        gamma,
        normal: n,
    }
}

/// Baumgarte stabilisation of the contact constraint: ḧ + 2α ḣ + β² h = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Baumgarte {
    /// Damping rate α, 1/s.
    pub alpha: f64,
    /// Stiffness rate β, 1/s.
    pub beta: f64,
}

impl Baumgarte {
    /// Critically damped drift correction with time constant `tau` seconds.
    pub fn critical(tau: f64) -> Self {
        Self {
            alpha: 1.0 / tau,
            beta: 1.0 / tau,
        }
    }

    /// No correction (for tests of the raw constraint).
    pub const NONE: Self = Self {
        alpha: 0.0,
        beta: 0.0,
    };
}

impl Default for Baumgarte {
    /// A 20 ms critically damped correction: fast against drift, slow enough for a
    /// 1 ms step and for the MPC's sub-steps to integrate stably.
    fn default() -> Self {
        Self::critical(0.02)
    }
}

/// The result of the KKT solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktSolution<T> {
    /// Box accelerations [ẍ_o, ÿ_o, θ̈_o].
    pub qdd: [T; 3],
    /// Push force λ, N: positive while the robot pushes. Negative means the box would
    /// have to be pulled to keep contact.
    pub lambda: T,
}

/// Mass matrix diagonal (m, m, I).
pub fn mass_diag(mass: f64, inertia: f64) -> [f64; 3] {
    [mass, mass, inertia]
}

/// The bilateral KKT solve: contact is kept whatever the sign of λ.
pub fn solve_kkt<T: Real>(
    mass: [f64; 3],
    wrench: [T; 3],
    terms: &ContactTerms<T>,
    stab: Baumgarte,
) -> KktSolution<T> {
    let cm = [
        terms.jac[0] / mass[0],
        terms.jac[1] / mass[1],
        terms.jac[2] / mass[2],
    ];
    let schur = cm[0] * terms.jac[0] + cm[1] * terms.jac[1] + cm[2] * terms.jac[2];
    let gamma =
        terms.gamma + terms.rate * (2.0 * stab.alpha) + terms.depth * (stab.beta * stab.beta);
    let lambda = (cm[0] * wrench[0] + cm[1] * wrench[1] + cm[2] * wrench[2] + gamma) / schur;
    let qdd = [
        (wrench[0] - terms.jac[0] * lambda) / mass[0],
        (wrench[1] - terms.jac[1] * lambda) / mass[1],
        (wrench[2] - terms.jac[2] * lambda) / mass[2],
    ];
    KktSolution { qdd, lambda }
}

/// The unilateral solve: λ = max(0, λ_kkt). For a single frictionless contact this is
/// the exact complementarity solution — when the bilateral λ is negative the box's
/// free motion already separates from the robot, so no force acts.
pub fn solve_unilateral<T: Real>(
    mass: [f64; 3],
    wrench: [T; 3],
    terms: &ContactTerms<T>,
    stab: Baumgarte,
) -> KktSolution<T> {
    let sol = solve_kkt(mass, wrench, terms, stab);
    if sol.lambda.re() >= 0.0 {
        sol
    } else {
        KktSolution {
            qdd: [
                wrench[0] / mass[0],
                wrench[1] / mass[1],
                wrench[2] / mass[2],
            ],
            lambda: T::zero(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Vector4};

    fn motion(t: f64) -> RobotMotion<f64> {
        // a robot on a curved, accelerating path
        let x = -0.9 + 0.3 * t + 0.1 * t * t;
        let y = 0.05 + 0.2 * t * t;
        let vx = 0.3 + 0.2 * t;
        let vy = 0.4 * t;
        RobotMotion {
            pos: [x, y],
            vel: [vx, vy],
            acc: [0.2, 0.4],
        }
    }

    fn box_at(t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let q = [
            0.1 * t + 0.05 * t * t,
            -0.2 * t,
            0.3 + 0.7 * t - 0.4 * t * t,
        ];
        let qd = [0.1 + 0.1 * t, -0.2, 0.7 - 0.8 * t];
        let qdd = [0.1, 0.0, -0.8];
        (q, qd, qdd)
    }

    /// h, ḣ and ḧ from the closed forms agree with finite differences of h(t) along a
    /// smooth trajectory, for a face and for a corner.
    #[test]
    fn constraint_derivatives_match_finite_differences() {
        type Terms = fn(f64) -> ContactTerms<f64>;
        let face: Terms = |t| {
            let (q, qd, _) = box_at(t);
            face_terms([-1.0, 0.0], 0.2825, 0.27, q, qd, &motion(t))
        };
        let corner: Terms = |t| {
            let (q, qd, _) = box_at(t);
            corner_terms([-0.2825, 0.3775], 0.27, q, qd, &motion(t))
        };
        for terms in [face, corner] {
            let t = 0.37;
            let e = 1e-4;
            let (h_m, h_0, h_p) = (terms(t - e).depth, terms(t).depth, terms(t + e).depth);
            let hd_fd = (h_p - h_m) / (2.0 * e);
            let hdd_fd = (h_p - 2.0 * h_0 + h_m) / (e * e);
            let k = terms(t);
            assert!((k.rate - hd_fd).abs() < 1e-7, "{} vs {}", k.rate, hd_fd);
            let (_, _, qdd) = box_at(t);
            let hdd = k.jac[0] * qdd[0] + k.jac[1] * qdd[1] + k.jac[2] * qdd[2] + k.gamma;
            assert!((hdd - hdd_fd).abs() < 1e-5, "{hdd} vs {hdd_fd}");
        }
    }

    #[test]
    fn face_terms_are_the_papers() {
        let (q, qd, _) = box_at(0.2);
        let m = motion(0.2);
        let k = face_terms([-1.0, 0.0], 0.2825, 0.27, q, qd, &m);
        let (s, co) = q[2].sin_cos();
        let (dx, dy) = (m.pos[0] - q[0], m.pos[1] - q[1]);
        let paper_c = [-co, -s, -s * dx + co * dy];
        for (mine, paper) in k.jac.iter().zip(paper_c) {
            assert!((mine - paper).abs() < 1e-14);
        }
        let (w, dxd, dyd) = (qd[2], m.vel[0] - qd[0], m.vel[1] - qd[1]);
        let paper_g =
            -co * w * w * dx + co * m.acc[0] + s * m.acc[1] - 2.0 * s * w * dxd - s * w * w * dy
                + 2.0 * co * w * dyd;
        assert!((k.gamma - paper_g).abs() < 1e-14);
        // the constraint ᴼx_r = −r_r − W_o/2 ⇔ depth 0
        let x_or = co * dx + s * dy;
        assert!((k.depth - (x_or + 0.27 + 0.2825)).abs() < 1e-14);
    }

    #[test]
    fn closed_form_matches_a_general_lu_solve() {
        let (q, qd, _) = box_at(0.5);
        let k = face_terms([-1.0, 0.0], 0.2825, 0.27, q, qd, &motion(0.5));
        let mass = mass_diag(1.5, 0.11);
        let w = [-2.0, 0.7, 0.05];
        let stab = Baumgarte::critical(0.05);
        let sol = solve_kkt(mass, w, &k, stab);
        let j = k.jac;
        let a = Matrix4::new(
            mass[0], 0.0, 0.0, j[0], //
            0.0, mass[1], 0.0, j[1], //
            0.0, 0.0, mass[2], j[2], //
            j[0], j[1], j[2], 0.0,
        );
        let g = k.gamma + 2.0 * stab.alpha * k.rate + stab.beta * stab.beta * k.depth;
        let x = a.lu().solve(&Vector4::new(w[0], w[1], w[2], -g)).unwrap();
        for i in 0..3 {
            assert!((x[i] - sol.qdd[i]).abs() < 1e-12);
        }
        assert!((x[3] - sol.lambda).abs() < 1e-12);
    }

    #[test]
    fn accelerating_into_a_resting_box_pushes_with_m_a() {
        let m = RobotMotion::<f64>::unicycle(-0.5525, 0.0, 0.0, 0.0, 0.0, 0.4);
        let k = face_terms([-1.0, 0.0], 0.2825, 0.27, [0.0; 3], [0.0; 3], &m);
        let sol = solve_unilateral(mass_diag(1.5, 0.11), [0.0; 3], &k, Baumgarte::default());
        assert!((sol.lambda - 1.5 * 0.4).abs() < 1e-12);
        assert!((sol.qdd[0] - 0.4).abs() < 1e-12);
        // backing away: the unilateral solve lets the box go
        let m = RobotMotion::<f64>::unicycle(-0.5525, 0.0, 0.0, 0.0, 0.0, -0.4);
        let k = face_terms([-1.0, 0.0], 0.2825, 0.27, [0.0; 3], [0.0; 3], &m);
        let sol = solve_unilateral(mass_diag(1.5, 0.11), [0.0; 3], &k, Baumgarte::default());
        assert_eq!(sol.lambda, 0.0);
        assert_eq!(sol.qdd, [0.0; 3]);
    }
}
