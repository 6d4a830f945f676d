//! Contact coordinates and the constraint manifold: φ, y_c, and how a measured state
//! (which never satisfies the contact constraint exactly) becomes a consistent one.

use crate::contact::{RobotMotion, face_terms};
use crate::wrap_angle;

use super::{PredictionModel, State, idx};

/// φ = θ_r − θ_o wrapped to (−π, π].
pub fn phi(x: &State) -> f64 {
    wrap_angle(x[idx::THR] - x[idx::THO])
}

/// ∂φ/∂x (away from the wrap-around): +1 on θ_r, −1 on θ_o.
pub fn phi_gradient() -> State {
    let mut g = State::zeros();
    g[idx::THR] = 1.0;
    g[idx::THO] = -1.0;
    g
}

/// The contact coordinate y_c: the robot centre's y in the object frame,
/// −sin θ_o (x_r − x_o) + cos θ_o (y_r − y_o).
pub fn contact_y(x: &State) -> f64 {
    let (s, c) = x[idx::THO].sin_cos();
    -s * (x[idx::XR] - x[idx::XO]) + c * (x[idx::YR] - x[idx::YO])
}

/// ∂y_c/∂x.
pub fn contact_y_gradient(x: &State) -> State {
    let (s, c) = x[idx::THO].sin_cos();
    let (dx, dy) = (x[idx::XR] - x[idx::XO], x[idx::YR] - x[idx::YO]);
    let mut g = State::zeros();
    g[idx::XR] = -s;
    g[idx::YR] = c;
    g[idx::XO] = s;
    g[idx::YO] = -c;
    g[idx::THO] = -c * dx - s * dy;
    g
}

impl PredictionModel {
    /// The contact constraint's penetration depth h (0 on the manifold, negative for a
    /// gap) and its rate ḣ (0 on the manifold).
    pub fn contact_residual(&self, x: &State) -> (f64, f64) {
        let t = self.terms(x);
        (t.depth, t.rate)
    }

    fn terms(&self, x: &State) -> crate::contact::ContactTerms<f64> {
        let robot = RobotMotion::unicycle(
            x[idx::XR],
            x[idx::YR],
            x[idx::THR],
            x[idx::V],
            x[idx::W],
            0.0,
        );
        face_terms(
            self.core.normal_o,
            self.core.offset,
            self.core.radius,
            [x[idx::XO], x[idx::YO], x[idx::THO]],
            [x[idx::VXO], x[idx::VYO], x[idx::WO]],
            &robot,
        )
    }

    /// The nearest consistent state: the robot is kept (it is velocity controlled and
    /// measured best), the box is moved along the face normal until the disk touches the
    /// pushed face (keeping θ_o and y_c), and the box twist loses the normal relative
    /// velocity by the smallest correction in the kinetic-energy metric,
    /// q̇ ← q̇ − M⁻¹Cᵀ ḣ / (C M⁻¹ Cᵀ). Afterwards h = 0 and ḣ = 0 to rounding.
    pub fn project(&self, x: &State) -> State {
        let mut out = *x;
        let t = self.terms(x);
        // h = offset + r − n·(p_r − p_o): moving p_o by −h·n cancels it (|n| = 1).
        out[idx::XO] -= t.depth * t.normal[0];
        out[idx::YO] -= t.depth * t.normal[1];
        let t = self.terms(&out);
        let m = self.core.mass;
        let cm = [t.jac[0] / m[0], t.jac[1] / m[1], t.jac[2] / m[2]];
        let schur = cm[0] * t.jac[0] + cm[1] * t.jac[1] + cm[2] * t.jac[2];
        let mu = t.rate / schur;
        out[idx::VXO] -= cm[0] * mu;
        out[idx::VYO] -= cm[1] * mu;
        out[idx::WO] -= cm[2] * mu;
        out
    }

    /// A consistent state from measured parts: robot pose [x, y, θ], v, ω, box pose
    /// [x, y, θ] and twist [ẋ, ẏ, θ̇]; see [`PredictionModel::project`].
    pub fn contact_state(
        &self,
        robot_pose: [f64; 3],
        v: f64,
        omega: f64,
        box_pose: [f64; 3],
        box_twist: [f64; 3],
    ) -> State {
        let x = State::from([
            robot_pose[0],
            robot_pose[1],
            robot_pose[2],
            v,
            omega,
            box_pose[0],
            box_pose[1],
            box_pose[2],
            box_twist[0],
            box_twist[1],
            box_twist[2],
        ]);
        self.project(&x)
    }

    /// The state of a box riding rigidly on the robot: robot pose, v, ω, relative
    /// heading φ = θ_r − θ_o and contact coordinate y_c. The box twist is the robot's
    /// rigid-body motion at the box, so the state is on the manifold exactly.
    pub fn pushing_state(
        &self,
        robot_pose: [f64; 3],
        v: f64,
        omega: f64,
        phi: f64,
        y_c: f64,
    ) -> State {
        let th_o = robot_pose[2] - phi;
        let n = self.core.normal_o;
        // the robot centre in the object frame: on the face line offset by the radius
        let xc = (self.core.offset + self.core.radius - n[1] * y_c) / n[0];
        let (s, c) = th_o.sin_cos();
        let rel = [c * xc - s * y_c, s * xc + c * y_c];
        let p_o = [robot_pose[0] - rel[0], robot_pose[1] - rel[1]];
        let (sr, cr) = robot_pose[2].sin_cos();
        // v_o = v_r + ω ẑ × (p_o − p_r)
        let vo = [v * cr + omega * rel[1], v * sr - omega * rel[0]];
        State::from([
            robot_pose[0],
            robot_pose[1],
            robot_pose[2],
            v,
            omega,
            p_o[0],
            p_o[1],
            th_o,
            vo[0],
            vo[1],
            omega,
        ])
    }
}
