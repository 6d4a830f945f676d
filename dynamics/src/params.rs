//! Physical parameters of the box, the robot and the ground contact (docs/design.md §3).

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// The pushed box: a rectangle W_o (depth, along the object x axis) by L_o (width).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxParams {
    /// Mass m, kg.
    pub mass: f64,
    /// Depth W_o along the object x axis (the push direction), m.
    pub depth: f64,
    /// Width L_o along the object y axis, m.
    pub width: f64,
    /// Ground friction coefficient μ_g.
    pub mu: f64,
    /// Moment of inertia about the centroid, kg m².
    pub inertia: f64,
}

impl BoxParams {
    /// A uniform box: inertia m (W_o² + L_o²) / 12.
    pub fn uniform(mass: f64, depth: f64, width: f64, mu: f64) -> Self {
        Self {
            mass,
            depth,
            width,
            mu,
            inertia: mass * (depth * depth + width * width) / 12.0,
        }
    }

    /// The paper's box: 1.5 kg, 0.565 m × 0.755 m, μ_g = 0.4.
    pub fn paper() -> Self {
        Self::uniform(1.5, 0.565, 0.755, 0.4)
    }

    /// The deceleration ground friction alone gives a sliding box, μ_g g (m/s²).
    pub fn friction_deceleration(&self) -> f64 {
        self.mu * GRAVITY
    }
}

impl Default for BoxParams {
    fn default() -> Self {
        Self::paper()
    }
}

/// The differential-drive base: a kinematic cylinder that tracks its wheel commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Radius r_r of the base's cylinder, m.
    pub radius: f64,
    /// Wheel radius r_w, m.
    pub wheel_radius: f64,
    /// Wheel separation b, m.
    pub wheel_separation: f64,
    /// Time constant of the first-order wheel-speed response, s.
    pub wheel_lag: f64,
    /// Smallest forward velocity the base accepts, m/s (negative: reversing allowed).
    pub v_min: f64,
    /// Largest forward velocity, m/s.
    pub v_max: f64,
    /// Largest |forward acceleration|, m/s².
    pub a_max: f64,
    /// Largest |yaw rate|, rad/s.
    pub omega_max: f64,
    /// Largest |yaw acceleration|, rad/s².
    pub alpha_max: f64,
}

impl RobotParams {
    /// PAL's PMB2 base (Tiago): radius 0.27 m, URDF wheel geometry, humble controller limits.
    pub fn pmb2() -> Self {
        Self {
            radius: 0.27,
            wheel_radius: 0.0985,
            wheel_separation: 0.4044,
            wheel_lag: 0.05,
            v_min: -0.2,
            v_max: 1.0,
            a_max: 0.5,
            omega_max: 1.05,
            alpha_max: 1.05,
        }
    }

    /// Body velocities (v, ω) from wheel angular velocities (left, right), rad/s.
    pub fn body_from_wheels(&self, left: f64, right: f64) -> (f64, f64) {
        let v = self.wheel_radius * (right + left) / 2.0;
        let omega = self.wheel_radius * (right - left) / self.wheel_separation;
        (v, omega)
    }

    /// Wheel angular velocities (left, right) from body velocities (v, ω).
    pub fn wheels_from_body(&self, v: f64, omega: f64) -> (f64, f64) {
        let half = omega * self.wheel_separation / 2.0;
        (
            (v - half) / self.wheel_radius,
            (v + half) / self.wheel_radius,
        )
    }
}

impl Default for RobotParams {
    fn default() -> Self {
        Self::pmb2()
    }
}

/// How the sigmoid-regularised Coulomb law of the paper's Eq. 2 is applied to a
/// point's velocity v_p.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrictionLaw {
    /// Eq. 2 literally, per world axis: f_i = −μ f_n (2 sig(k v_i) − 1). Not rotation
    /// invariant: a diagonal slide meets more friction than an axis-aligned one.
    Componentwise,
    /// |f| = μ f_n (2 sig(k |v_p|) − 1) along −v_p/|v_p|: rotation invariant, the
    /// physically right regularisation of Coulomb friction.
    Isotropic,
}

/// Where the ground friction is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrictionModel {
    /// Midpoint quadrature over the footprint on a `resolution` × `resolution` grid,
    /// uniform normal load m g / area.
    Patch {
        /// Quadrature points per side.
        resolution: usize,
    },
    /// The four corners, m g / 4 each (the paper's real-time simplification).
    Corners,
    /// The 2 × 2 Gauss–Legendre points of the footprint's bounding rectangle,
    /// (c_x ± a/√3, c_y ± b/√3) for half-sides a, b, m g / 4 each: as cheap as the
    /// corners, and exact for the first and second moments of a uniform load
    /// (E[x²] = D²/12, against the corners' D²/4). The second moment along the push
    /// sets how fast a pushed box turns per contact offset: κ ≈ y_c / E[x²].
    Gauss2,
}

/// The ground contact: law, sigmoid steepness and quadrature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionParams {
    /// The law.
    pub law: FrictionLaw,
    /// Sigmoid steepness k, s/m. The paper prints k = 1; 50 makes the law close to Coulomb.
    pub k: f64,
    /// Where the friction is evaluated.
    pub model: FrictionModel,
}

impl Default for FrictionParams {
    fn default() -> Self {
        Self {
            law: FrictionLaw::Isotropic,
            k: 50.0,
            model: FrictionModel::Patch { resolution: 16 },
        }
    }
}
