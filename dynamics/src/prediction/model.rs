//! The continuous-time model, generic over the scalar so that f64 and dual numbers run
//! the same code, and the robot's flow over one sub-step.

use nalgebra::{Const, SVector, U1};
use num_dual::DualSVec64;

use crate::contact::{Baumgarte, RobotMotion, face_terms, solve_kkt};
use crate::geometry::Vec2;
use crate::real::{Real, c};

use super::ground::{Ground, Smooth};
use super::{NU, NX};

/// The parts of the model every scheme evaluates.
#[derive(Debug, Clone)]
pub(crate) struct Core {
    pub mass: [f64; 3],
    pub ground: Ground,
    /// Object-frame outward normal of the pushed face.
    pub normal_o: Vec2,
    /// The pushed face lies on normal_o · p = offset.
    pub offset: f64,
    pub radius: f64,
    pub stab: Baumgarte,
}

impl Core {
    /// Box accelerations and push force for the box at pose `q`, twist `qd`, the robot
    /// moving as `robot` (bilateral KKT solve on the pushed face).
    #[inline]
    pub fn box_accel<T: Smooth>(
        &self,
        robot: &RobotMotion<T>,
        q: [T; 3],
        qd: [T; 3],
    ) -> ([T; 3], T) {
        let w = self.ground.wrench(q[2], qd);
        let terms = face_terms(self.normal_o, self.offset, self.radius, q, qd, robot);
        let sol = solve_kkt(self.mass, w, &terms, self.stab);
        (sol.qdd, sol.lambda)
    }

    /// ẋ and λ.
    #[inline]
    pub fn derivative<T: Smooth>(&self, x: &[T; NX], u: &[T; NU]) -> ([T; NX], T) {
        let robot = RobotMotion::unicycle(x[0], x[1], x[2], x[3], x[4], u[0]);
        let q = [x[5], x[6], x[7]];
        let qd = [x[8], x[9], x[10]];
        let (qdd, lambda) = self.box_accel(&robot, q, qd);
        (
            [
                robot.vel[0],
                robot.vel[1],
                x[4],
                u[0],
                u[1],
                qd[0],
                qd[1],
                qd[2],
                qdd[0],
                qdd[1],
                qdd[2],
            ],
            lambda,
        )
    }
}

/// 3-point Gauss–Legendre nodes on [0, 1] and weights.
const GL3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

/// The robot [x, y, θ, v, ω] after `h` seconds of constant accelerations `u = [a, α]`:
/// v, ω and θ exactly, the position by 3-point Gauss–Legendre quadrature of v cos θ and
/// v sin θ (exact to degree 5 in t, error far below the box model's).
#[inline]
pub(crate) fn robot_flow<T: Real>(r: [T; 5], u: [T; 2], h: f64) -> [T; 5] {
    let (mut x, mut y) = (r[0], r[1]);
    for (node, weight) in GL3 {
        let t = node * h;
        let th = r[2] + r[4] * t + u[1] * (0.5 * t * t);
        let v = (r[3] + u[0] * t) * (weight * h);
        let (s, co) = th.sin_cos();
        x += v * co;
        y += v * s;
    }
    [
        x,
        y,
        r[2] + r[4] * h + u[1] * (0.5 * h * h),
        r[3] + u[0] * h,
        r[4] + u[1] * h,
    ]
}

/// A dual number with value `re` and unit derivative in direction `i`.
#[inline]
pub(crate) fn seed<const N: usize>(re: f64, i: usize) -> DualSVec64<N> {
    DualSVec64::from_re(re).derivative(i)
}

/// A dual number without derivative part.
#[inline]
pub(crate) fn konst<const N: usize>(re: f64) -> DualSVec64<N> {
    c(re)
}

/// The derivative part of a dual number (zero if it has none).
#[inline]
pub(crate) fn grad<const N: usize>(d: &DualSVec64<N>) -> SVector<f64, N> {
    d.eps.unwrap_generic(Const::<N>, U1)
}
