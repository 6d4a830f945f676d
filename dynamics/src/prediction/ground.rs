//! The ground-friction wrench as the prediction model evaluates it: the same law as
//! [`crate::friction::FrictionPoints::wrench`] (a test checks agreement to rounding),
//! with a tanh that is safe and cheap on dual numbers.
//!
//! num-dual's `tanh` is `sinh / cosh`: two exponentials, a division, and NaN once
//! |k v / 2| exceeds about 710 — which a Newton trial iterate or a large k reaches.
//! Here tanh is evaluated once on the real part (branch-free `tanh_fast`) and the
//! derivative part is scaled by 1 − tanh², the chain rule in closed form.

use num_dual::DualSVec64;

use crate::friction::{FrictionPoints, tanh_fast};
use crate::params::FrictionLaw;
use crate::real::{Real, c};

/// A scalar with an overflow-free tanh.
pub(crate) trait Smooth: Real {
    /// tanh(self).
    fn tanh_safe(self) -> Self;
}

impl Smooth for f64 {
    #[inline(always)]
    fn tanh_safe(self) -> Self {
        tanh_fast(self)
    }
}

impl<const N: usize> Smooth for DualSVec64<N> {
    #[inline(always)]
    fn tanh_safe(self) -> Self {
        let t = tanh_fast(self.re);
        DualSVec64::new(t, self.eps * (1.0 - t * t))
    }
}

/// tanh(h s) / s for s = √s2 ≥ 0, by its series near s = 0 so it stays smooth there.
#[inline(always)]
fn tanh_over_s<T: Smooth>(s2: T, h: f64) -> T {
    let x2 = s2 * (h * h);
    if x2.re() < 1e-4 {
        // tanh(x)/x = 1 − x²/3 + 2x⁴/15 − 17x⁶/315 + O(x⁸); x⁸ < 1e-16 here.
        let series =
            T::one() - x2 * (1.0 / 3.0) + x2 * x2 * (2.0 / 15.0) - x2 * x2 * x2 * (17.0 / 315.0);
        series * h
    } else {
        let s = s2.sqrt();
        (s * h).tanh_safe() / s
    }
}

/// The friction law's constants, copied out of the configuration once.
#[derive(Debug, Clone)]
pub(crate) struct Ground {
    pub points: FrictionPoints,
    pub law: FrictionLaw,
    pub half_k: f64,
    pub mu: f64,
}

impl Ground {
    /// The friction wrench `[f_x, f_y, τ]` (world frame, about the centroid) for the
    /// box at heading `theta` with world twist `twist`.
    #[inline]
    pub fn wrench<T: Smooth>(&self, theta: T, twist: [T; 3]) -> [T; 3] {
        let (s, co) = theta.sin_cos();
        let (mut fx, mut fy, mut tau) = (T::zero(), T::zero(), T::zero());
        for (p, &load) in self.points.points().iter().zip(self.points.loads()) {
            let rx = co * p[0] - s * p[1];
            let ry = s * p[0] + co * p[1];
            let vx = twist[0] - twist[2] * ry;
            let vy = twist[1] + twist[2] * rx;
            let scale = c::<T>(-self.mu * load);
            let (px, py) = match self.law {
                FrictionLaw::Componentwise => (
                    (vx * self.half_k).tanh_safe(),
                    (vy * self.half_k).tanh_safe(),
                ),
                FrictionLaw::Isotropic => {
                    let g = tanh_over_s(vx * vx + vy * vy, self.half_k);
                    (g * vx, g * vy)
                }
            };
            let gx = scale * px;
            let gy = scale * py;
            fx += gx;
            fy += gy;
            tau += rx * gy - ry * gx;
        }
        [fx, fy, tau]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Footprint;
    use crate::params::{BoxParams, FrictionModel, FrictionParams};

    /// Same wrench and same derivatives as the library's friction points, for both
    /// laws and both models, from rest to fast sliding.
    #[test]
    fn agrees_with_friction_points_values_and_derivatives() {
        let b = BoxParams::paper();
        let f = Footprint::rectangle(b.depth, b.width).expect("paper box");
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for model in [
                FrictionModel::Corners,
                FrictionModel::Patch { resolution: 6 },
            ] {
                let params = FrictionParams {
                    law,
                    k: 50.0,
                    model,
                };
                let points = FrictionPoints::new(&f, &b, &params);
                let ground = Ground {
                    points: points.clone(),
                    law,
                    half_k: 25.0,
                    mu: b.mu,
                };
                for twist in [
                    [0.0, 0.0, 0.0],
                    [0.001, -0.002, 0.003],
                    [0.3, 0.1, 0.8],
                    [-1.0, 0.5, -0.2],
                ] {
                    let th = 0.4;
                    let d: [DualSVec64<4>; 3] =
                        core::array::from_fn(|i| DualSVec64::from_re(twist[i]).derivative(i));
                    let t = DualSVec64::<4>::from_re(th).derivative(3);
                    let (a, r) = (ground.wrench(t, d), points.wrench(t, d));
                    for i in 0..3 {
                        let scale = 1.0 + r[i].re.abs();
                        assert!(
                            (a[i].re - r[i].re).abs() < 1e-13 * scale,
                            "{law:?} {twist:?}"
                        );
                        let (ga, gr) = (
                            a[i].eps.unwrap_generic(nalgebra::Const::<4>, nalgebra::U1),
                            r[i].eps.unwrap_generic(nalgebra::Const::<4>, nalgebra::U1),
                        );
                        assert!(
                            (ga - gr).amax() < 1e-11 * (1.0 + gr.amax()),
                            "{law:?} {model:?} {twist:?}: {ga} vs {gr}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn dual_tanh_stays_finite_where_sinh_over_cosh_overflows() {
        let x = DualSVec64::<1>::from_re(800.0).derivative(0);
        let t = x.tanh_safe();
        assert_eq!(t.re, 1.0);
        assert_eq!(
            t.eps.unwrap_generic(nalgebra::Const::<1>, nalgebra::U1)[0],
            0.0
        );
    }
}
