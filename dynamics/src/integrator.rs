//! Fixed-step integrators for the box's second-order dynamics q̈ = f(τ, q, q̇).
//!
//! The right-hand side also returns the push force λ of the stage, so the integrator
//! can report the step-mean force (the impulse over the step divided by dt) with the
//! same weights it gives the accelerations.

/// A second-order state: pose q = [x, y, θ] and twist q̇.
pub type SecondOrder = ([f64; 3], [f64; 3]);

/// The right-hand side result of one stage: accelerations q̈ and the push force λ.
pub type Stage = ([f64; 3], f64);

/// The fixed-step integrator of the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Semi-implicit (symplectic) Euler: q̇' = q̇ + dt q̈(q, q̇), q' = q + dt q̇'.
    /// First order, one evaluation per step.
    SemiImplicitEuler,
    /// Classical fourth-order Runge–Kutta, four evaluations per step.
    #[default]
    Rk4,
}

impl Integrator {
    /// The name used in scenario files and benchmark output.
    pub fn name(self) -> &'static str {
        match self {
            Self::SemiImplicitEuler => "semi-implicit-euler",
            Self::Rk4 => "rk4",
        }
    }

    /// Right-hand-side evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Self::SemiImplicitEuler => 1,
            Self::Rk4 => 4,
        }
    }

    /// Advances `(q, q̇)` by `dt`. `rhs(τ, q, q̇)` gives q̈ and λ at the time τ ∈ [0, dt]
    /// inside the step. Returns the new state and the step-mean push force.
    #[inline]
    pub fn step<F>(self, dt: f64, q: [f64; 3], qd: [f64; 3], mut rhs: F) -> (SecondOrder, f64)
    where
        F: FnMut(f64, [f64; 3], [f64; 3]) -> Stage,
    {
        match self {
            Self::SemiImplicitEuler => {
                let (a, lambda) = rhs(0.0, q, qd);
                let qd1 = axpy(qd, dt, a);
                ((axpy(q, dt, qd1), qd1), lambda)
            }
            Self::Rk4 => {
                let h = 0.5 * dt;
                let (a1, l1) = rhs(0.0, q, qd);
                let (q2, qd2) = (axpy(q, h, qd), axpy(qd, h, a1));
                let (a2, l2) = rhs(h, q2, qd2);
                let (q3, qd3) = (axpy(q, h, qd2), axpy(qd, h, a2));
                let (a3, l3) = rhs(h, q3, qd3);
                let (q4, qd4) = (axpy(q, dt, qd3), axpy(qd, dt, a3));
                let (a4, l4) = rhs(dt, q4, qd4);
                let w = dt / 6.0;
                let mut qn = [0.0; 3];
                let mut qdn = [0.0; 3];
                for i in 0..3 {
                    qn[i] = q[i] + w * (qd[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i]);
                    qdn[i] = qd[i] + w * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
                }
                ((qn, qdn), (l1 + 2.0 * l2 + 2.0 * l3 + l4) / 6.0)
            }
        }
    }
}

#[inline(always)]
fn axpy(y: [f64; 3], a: f64, x: [f64; 3]) -> [f64; 3] {
    [y[0] + a * x[0], y[1] + a * x[1], y[2] + a * x[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator q̈ = −q: RK4's error falls by ~16 per halving of dt, Euler's
    /// by ~2, and the symplectic Euler keeps the energy bounded.
    #[test]
    fn orders_of_convergence_on_an_oscillator() {
        let run = |int: Integrator, n: usize| {
            let dt = 1.0 / n as f64;
            let (mut q, mut qd) = ([1.0, 0.0, 0.0], [0.0; 3]);
            for _ in 0..n {
                ((q, qd), _) = int.step(dt, q, qd, |_, q, _| ([-q[0], 0.0, 0.0], 0.0));
            }
            (q[0] - 1.0_f64.cos()).abs()
        };
        let (e1, e2) = (run(Integrator::Rk4, 20), run(Integrator::Rk4, 40));
        assert!(e1 / e2 > 14.0 && e1 / e2 < 18.0, "{e1} {e2}");
        let (e1, e2) = (
            run(Integrator::SemiImplicitEuler, 200),
            run(Integrator::SemiImplicitEuler, 400),
        );
        assert!(e1 / e2 > 1.8 && e1 / e2 < 2.2, "{e1} {e2}");
    }

    #[test]
    fn mean_force_uses_the_stage_weights() {
        let (_, l) = Integrator::Rk4.step(1.0, [0.0; 3], [0.0; 3], |t, _, _| ([0.0; 3], t));
        assert!((l - 0.5).abs() < 1e-15);
    }
}
