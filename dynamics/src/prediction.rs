//! The MPC's prediction model (docs/design.md §4–5): the pushing dynamics with the contact
//! on the pushed face assumed closed, discretised over one control period.
//!
//! # State, input, continuous model
//!
//! ```text
//!   x = [x_r, y_r, θ_r, v, ω, x_o, y_o, θ_o, ẋ_o, ẏ_o, θ̇_o] ∈ R¹¹,   u = [a, α] ∈ R²
//!   ẋ_r = v cos θ_r,  ẏ_r = v sin θ_r,  θ̇_r = ω,  v̇ = a,  ω̇ = α
//!   [q̈_o; λ] from the bilateral KKT system of Eq. 5 with Baumgarte terms
//! ```
//!
//! The robot is velocity controlled, so u are the body accelerations the MPC integrates
//! into its (v, ω) commands. λ, the push force, is an output: the MPC constrains it to
//! λ ≥ 0 (linearised) on the sub-step grid, see [`PredictionModel::linearise`].
//!
//! # Discretisation: why implicit
//!
//! With k = 50 s/m the corners friction is stiff at low box speed (docs/design.md §4: fastest
//! mode ≈ −124 s⁻¹ at 0.04 m/s, −294 s⁻¹ for the rotation at rest), and the Baumgarte
//! correction adds a critically damped −1/τ pair (τ = 20 ms). Explicit RK4 over 0.1 s
//! needs ≥ 11 sub-steps, and their sensitivities are what makes an SQP iteration
//! expensive. This model keeps the stiff truth (the simulator's k, no softening) and
//! integrates the stiff part with an L-stable implicit scheme instead:
//!
//! * the robot's motion under constant (a, α) is integrated on its own (v, ω, θ exactly,
//!   x, y by 3-point Gauss–Legendre quadrature of v cos θ, v sin θ: error ~ h⁷);
//! * the box takes implicit stages q⁺ = c_q + η q̇⁺, q̇⁺ = c_w + η q̈(q⁺, q̇⁺, robot⁺).
//!   Substituting q⁺ leaves three unknowns, the box twist, found by Newton's method with
//!   dual-number Jacobians (`DualSVec64<3>`) and a backtracking line search (plain Newton
//!   cycles between the two saturated branches of tanh when a box comes to rest inside
//!   the step). [`Scheme::ImplicitEuler`] is one such stage per sub-step (first order);
//!   the default [`Scheme::Sdirk2`] is Alexander's two-stage SDIRK (γ = 1 − 1/√2,
//!   L-stable, stiffly accurate, second order), two stages per sub-step;
//! * a stage's Jacobians follow from the implicit function theorem at the converged
//!   twist: one `DualSVec64<13>` evaluation of the residual G gives ∂G/∂q̇⁺ and ∂G/∂(x, u),
//!   and ∂q̇⁺/∂(x, u) = −(∂G/∂q̇⁺)⁻¹ ∂G/∂(x, u). Newton runs until its full step is below
//!   1e-8 (relative) and takes that step, so with quadratic convergence the solution is at
//!   rounding level and these are the derivatives of exactly the function
//!   [`PredictionModel::step`] computes (tests: central differences agree to 1e-6
//!   relative, norm-wise, at rest, turning, sliding and off-manifold states).
//!
//! [`Scheme::Rk4`] (explicit, Jacobians by propagating `DualSVec64<13>` through every
//! stage) is kept as the reference and for comparison.
//!
//! The friction law is evaluated by this module's own copy of the corners/patch wrench
//! (same law as [`crate::friction::FrictionPoints::wrench`]): num-dual's `tanh` is
//! `sinh / cosh`, NaN beyond |k v / 2| ≈ 710 and twice as expensive; here tanh is taken
//! once on the real part and the derivative scaled by 1 − tanh².
//!
//! # Accuracy against the stiff truth
//!
//! Truth: RK4 with 64 sub-steps of the same k = 50 model. Worst one-period (0.1 s) box
//! position error over six cases (rest, 0.04 m/s, turning in place, 0.3/0.6/1 m/s with
//! turning and off-centre contact, each starting from a box riding rigidly on the robot,
//! the hardest transient) — `cargo test -p basepush-dynamics --test prediction
//! error_table -- --nocapture`:
//!
//! | scheme × sub-steps | worst error, mm |
//! |---|---|
//! | **SDIRK2 × 1 (default)** | 1.40 |
//! | SDIRK2 × 2 | 0.18 |
//! | SDIRK2 × 4 | 0.080 |
//! | implicit Euler × 1 | 8.9 |
//! | implicit Euler × 2 | 5.7 |
//! | implicit Euler × 8 | 1.6 |
//! | RK4 × 11 | 0.0003 |
//! | RK4 × 16 | 0.00007 |
//!
//! With the default model (other tests, printed with `--nocapture`): over the MPC's 3 s
//! horizon of a disturbed push at 0.05–1 m/s the box position stays within 0.44 mm and
//! its heading within 0.8 mrad of the truth; braking from up to 1 m/s to rest and standing
//! 30 s, within 1.3 mm, the box at rest at the end (twist < 1e-9); the spectral radius of
//! the box block of ∂x⁺/∂x never exceeds the truth's by more than 4.9e-3 (a physically
//! unstable mode of point pushing grows slightly faster) and is ≤ 1 at rest, where RK4
//! with 8 sub-steps exceeds 1.
//!
//! # Cost
//!
//! Jacobians come from forward-mode dual numbers through the generic model code (no
//! hand-written derivative to keep in step): through every RK4 stage that is 13
//! directions × 44 model evaluations; through the implicit function theorem it is one
//! 11-direction evaluation per implicit stage (the robot's position needs no direction
//! of its own: the model depends on it only through p_r − p_o).
//!
//! The implicit schemes no longer run the box model on dual numbers: `jacobian.rs` has
//! ∂(q̈, λ)/∂(q, q̇, robot motion) in closed form on f64 (values in the generic code's
//! operation order, so the same bits; derivatives checked against the dual-number
//! evaluation to 1e-12), used by Newton and the sensitivity pass alike; only the robot's
//! flow still takes a 5-direction dual pass. That halved `linearise` (MPC bench:
//! rollout + linearisation p50 ≈ 370 → 170 µs per step); the table below predates it.
//!
//! Instructions per call, load-independent (`valgrind --tool=callgrind basepush bench
//! prediction --configs sdirk:1 --count jac --calls 6000`, minus a `--calls 0` run,
//! divided by the calls; mean over the benchmark's six states), and wall time from
//! `basepush bench prediction` (release, fat LTO, fastest of five windows, on the shared
//! 2-vCPU machine at load average ≈ 4.3 from others' builds — repeated runs varied up
//! to 2×, unloaded figures are lower):
//!
//! | model | `step` | `step_with_jacobians` | `linearise` | 30 × 2 × `linearise` |
//! |---|---|---|---|---|
//! | **SDIRK2 × 1, k = 50** | 15.0 k instr, 2.3 µs | 40.2 k, 4.4 µs | 42.0 k, 6.5 µs | 0.39 ms |
//! | implicit Euler × 1 | 8.5 k, 2.1 µs | 23.6 k, 3.4 µs | 25.4 k, 6.3 µs | 0.38 ms |
//! | RK4 × 11 (stable explicit minimum) | 36.2 k, 7.9 µs | 502 k, 74 µs | 504 k, 68 µs | 4.1 ms |
//!
//! The implicit schemes' cost does not depend on k (measured at 10, 50, 200), so there is
//! nothing to gain from softening the friction inside the prediction model.

mod explicit;
mod ground;
mod implicit;
mod jacobian;
mod manifold;
mod model;

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

use crate::contact::Baumgarte;
use crate::friction::FrictionPoints;
use crate::geometry::Footprint;
use crate::params::{BoxParams, FrictionLaw, FrictionModel, FrictionParams};

use model::Core;

pub use manifold::{contact_y, contact_y_gradient, phi, phi_gradient};

/// State dimension.
pub const NX: usize = 11;
/// Input dimension.
pub const NU: usize = 2;
/// Number of variables a step depends on: the state then the input.
pub const NP: usize = NX + NU;
/// Largest number of sub-steps per control period a model accepts.
pub const MAX_SUBSTEPS: usize = 64;
/// Size of the push-force buffers: the sub-step grid including its start.
pub const MAX_PUSH_POINTS: usize = MAX_SUBSTEPS + 1;

/// x = [x_r, y_r, θ_r, v, ω, x_o, y_o, θ_o, ẋ_o, ẏ_o, θ̇_o].
pub type State = SVector<f64, NX>;
/// u = [a, α]: robot forward and yaw acceleration, held over the control period.
pub type Input = SVector<f64, NU>;
/// ∂x⁺/∂x.
pub type JacobianX = SMatrix<f64, NX, NX>;
/// ∂x⁺/∂u.
pub type JacobianU = SMatrix<f64, NX, NU>;
/// A gradient with respect to (x, u), state entries first.
pub type Gradient = SVector<f64, NP>;

/// Indices into [`State`].
pub mod idx {
    /// Robot x, m.
    pub const XR: usize = 0;
    /// Robot y, m.
    pub const YR: usize = 1;
    /// Robot heading, rad.
    pub const THR: usize = 2;
    /// Robot forward velocity, m/s.
    pub const V: usize = 3;
    /// Robot yaw rate, rad/s.
    pub const W: usize = 4;
    /// Box x, m.
    pub const XO: usize = 5;
    /// Box y, m.
    pub const YO: usize = 6;
    /// Box heading, rad.
    pub const THO: usize = 7;
    /// Box ẋ, m/s.
    pub const VXO: usize = 8;
    /// Box ẏ, m/s.
    pub const VYO: usize = 9;
    /// Box θ̇, rad/s.
    pub const WO: usize = 10;
}

/// How one sub-step is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// Robot exact/quadrature, box implicit Euler solved by Newton (L-stable, first
    /// order; one Newton solve per sub-step).
    ImplicitEuler,
    /// Robot exact/quadrature, box by the 2-stage SDIRK of Alexander (γ = 1 − 1/√2;
    /// L-stable, stiffly accurate, second order; two Newton solves per sub-step).
    Sdirk2,
    /// Classical explicit RK4 on the whole state (stable only for small sub-steps at
    /// k = 50: about dt/11 or less).
    Rk4,
}

/// Everything the prediction model is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionConfig {
    /// The box.
    pub body: BoxParams,
    /// Its footprint; the pushed face is `footprint.push_face()`.
    pub footprint: Footprint,
    /// Radius r_r of the robot's cylinder, m.
    pub robot_radius: f64,
    /// Ground friction; the MPC's default is the corners model.
    pub friction: FrictionParams,
    /// Control period, s.
    pub dt: f64,
    /// Sub-steps per control period (1..=[`MAX_SUBSTEPS`]).
    pub substeps: usize,
    /// Drift correction of the contact constraint.
    pub baumgarte: Baumgarte,
    /// Integration scheme of one sub-step.
    pub scheme: Scheme,
}

impl PredictionConfig {
    /// The paper's box and the PMB2 base; corners friction with the simulator truth's
    /// isotropic law and k = 50 s/m; dt = 0.1 s; one SDIRK2 sub-step.
    pub fn paper_default() -> Self {
        let body = BoxParams::paper();
        // The paper's dimensions are positive constants, so the rectangle always exists;
        // a degenerate fallback would be worse than a panic that can never happen.
        let footprint = match Footprint::rectangle(body.depth, body.width) {
            Ok(f) => f,
            Err(e) => unreachable!("paper footprint: {e}"),
        };
        Self {
            body,
            footprint,
            robot_radius: 0.27,
            friction: FrictionParams {
                law: FrictionLaw::Isotropic,
                k: 50.0,
                model: FrictionModel::Corners,
            },
            dt: 0.1,
            substeps: 1,
            baumgarte: Baumgarte::default(),
            scheme: Scheme::Sdirk2,
        }
    }
}

/// A configuration the model cannot be built from.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PredictionError {
    /// A number out of its allowed range.
    #[error("prediction model: {name} = {value} is invalid; allowed: {allowed}")]
    Invalid {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What would be accepted.
        allowed: &'static str,
    },
}

fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), PredictionError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(PredictionError::Invalid {
            name,
            value,
            allowed,
        })
    }
}

/// One control period's linearisation: the successor state, its Jacobians, and the
/// push force on the sub-step grid with its gradients. Pre-sized, so filling it does
/// not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// x⁺ = F(x, u).
    pub x_next: State,
    /// ∂F/∂x.
    pub a: JacobianX,
    /// ∂F/∂u.
    pub b: JacobianU,
    /// λ at t + j·h for j = 0..=substeps, with the input u (entry 0 is λ just after the
    /// input switches to u). Only the first [`Linearisation::points`] entries are valid.
    pub lambda: [f64; MAX_PUSH_POINTS],
    /// ∂λ_j/∂(x, u), state entries first.
    pub lambda_grad: [Gradient; MAX_PUSH_POINTS],
    /// Number of valid push-force entries: substeps + 1.
    pub points: usize,
    /// Total Newton iterations over the sub-steps (0 for RK4).
    pub newton_iterations: usize,
    /// Whether every Newton solve converged to machine precision (always true for RK4).
    pub converged: bool,
}

impl Default for Linearisation {
    fn default() -> Self {
        Self {
            x_next: State::zeros(),
            a: JacobianX::zeros(),
            b: JacobianU::zeros(),
            lambda: [0.0; MAX_PUSH_POINTS],
            lambda_grad: [Gradient::zeros(); MAX_PUSH_POINTS],
            points: 0,
            newton_iterations: 0,
            converged: true,
        }
    }
}

impl Linearisation {
    /// The valid push forces.
    pub fn lambdas(&self) -> &[f64] {
        &self.lambda[..self.points]
    }

    /// The valid push-force gradients.
    pub fn lambda_grads(&self) -> &[Gradient] {
        &self.lambda_grad[..self.points]
    }
}

/// The discretised prediction model. Built once; every method after [`PredictionModel::new`]
/// works on the stack and does not allocate.
#[derive(Debug, Clone)]
pub struct PredictionModel {
    config: PredictionConfig,
    core: Core,
    h: f64,
}

impl PredictionModel {
    /// Validates `config` and precomputes the friction points and the pushed face.
    pub fn new(config: PredictionConfig) -> Result<Self, PredictionError> {
        let b = &config.body;
        check("body.mass", b.mass, b.mass > 0.0, "> 0 kg")?;
        check("body.inertia", b.inertia, b.inertia > 0.0, "> 0 kg m^2")?;
        check("body.mu", b.mu, b.mu >= 0.0, ">= 0")?;
        check(
            "robot_radius",
            config.robot_radius,
            config.robot_radius > 0.0,
            "> 0 m",
        )?;
        check(
            "friction.k",
            config.friction.k,
            config.friction.k > 0.0,
            "> 0 s/m",
        )?;
        check("dt", config.dt, config.dt > 0.0, "> 0 s")?;
        let s = config.substeps;
        check(
            "substeps",
            s as f64,
            (1..=MAX_SUBSTEPS).contains(&s),
            "1..=64",
        )?;
        let bg = config.baumgarte;
        check("baumgarte.alpha", bg.alpha, bg.alpha >= 0.0, ">= 0 1/s")?;
        check("baumgarte.beta", bg.beta, bg.beta >= 0.0, ">= 0 1/s")?;
        let face = config.footprint.push_face();
        let normal = config.footprint.normal(face);
        check(
            "footprint push-face normal x",
            normal[0],
            normal[0] < -1e-9,
            "< 0 (a face looking towards -x)",
        )?;
        let friction = FrictionPoints::new(&config.footprint, &config.body, &config.friction);
        let core = Core {
            mass: crate::contact::mass_diag(b.mass, b.inertia),
            ground: ground::Ground {
                points: friction,
                law: config.friction.law,
                half_k: 0.5 * config.friction.k,
                mu: b.mu,
            },
            normal_o: normal,
            offset: config.footprint.offset(face),
            radius: config.robot_radius,
            stab: bg,
        };
        Ok(Self {
            h: config.dt / s as f64,
            config,
            core,
        })
    }

    /// The configuration the model was built from.
    pub fn config(&self) -> &PredictionConfig {
        &self.config
    }

    /// The sub-step length h = dt / substeps, s.
    pub fn substep(&self) -> f64 {
        self.h
    }

    /// Number of push-force grid points per period: substeps + 1.
    pub fn push_force_points(&self) -> usize {
        self.config.substeps + 1
    }

    /// The continuous-time model: ẋ and the push force λ.
    pub fn derivative(&self, x: &State, u: &Input) -> (State, f64) {
        let (d, l) = self.core.derivative(&to_arr(x), &[u[0], u[1]]);
        (State::from(d), l)
    }

    /// One control period.
    pub fn step(&self, x: &State, u: &Input) -> State {
        let mut xs = to_arr(x);
        let uu = [u[0], u[1]];
        for _ in 0..self.config.substeps {
            xs = self.advance(&xs, &uu);
        }
        State::from(xs)
    }

    /// One control period with ∂x⁺/∂x and ∂x⁺/∂u.
    pub fn step_with_jacobians(&self, x: &State, u: &Input) -> (State, JacobianX, JacobianU) {
        let mut lin = Linearisation::default();
        self.propagate(x, u, &mut lin, false);
        (lin.x_next, lin.a, lin.b)
    }

    /// One control period with Jacobians, push forces on the sub-step grid and their
    /// gradients, written into `out`.
    pub fn linearise(&self, x: &State, u: &Input, out: &mut Linearisation) {
        self.propagate(x, u, out, true);
    }

    /// The push force λ on the sub-step grid t + j·h, j = 0..=substeps, under input u.
    /// Writes `min(out.len(), substeps + 1)` entries.
    pub fn push_forces(&self, x: &State, u: &Input, out: &mut [f64]) {
        let uu = [u[0], u[1]];
        let mut xs = to_arr(x);
        let n = out.len().min(self.push_force_points());
        for (j, slot) in out.iter_mut().take(n).enumerate() {
            if j > 0 {
                xs = self.advance(&xs, &uu);
            }
            *slot = self.core.derivative(&xs, &uu).1;
        }
    }

    fn advance(&self, x: &[f64; NX], u: &[f64; NU]) -> [f64; NX] {
        match self.config.scheme {
            Scheme::Rk4 => explicit::rk4(&self.core, x, u, self.h),
            s => implicit::substep(&self.core, x, u, self.h, s).0,
        }
    }

    fn propagate(&self, x: &State, u: &Input, out: &mut Linearisation, lambdas: bool) {
        match self.config.scheme {
            Scheme::Rk4 => {
                explicit::propagate(&self.core, x, u, self.h, self.config.substeps, out, lambdas)
            }
            scheme => {
                let grid = implicit::Grid {
                    h: self.h,
                    substeps: self.config.substeps,
                    scheme,
                };
                implicit::propagate(&self.core, x, u, grid, out, lambdas)
            }
        }
    }
}

pub(crate) fn to_arr(x: &State) -> [f64; NX] {
    let mut a = [0.0; NX];
    a.copy_from_slice(x.as_slice());
    a
}
