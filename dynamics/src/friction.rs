//! Ground friction of the box (the paper's Eq. 2), as a wrench on the centroid.
//!
//! A point p of the footprint, at world offset r = R(θ) ᴼr from the centroid, moves
//! with v_p = (ẋ − θ̇ r_y, ẏ + θ̇ r_x). With normal load f_n the regularised Coulomb law
//! gives, using 2 sig(x) − 1 = tanh(x/2):
//!
//! * componentwise: f = −μ f_n (tanh(k v_px / 2), tanh(k v_py / 2));
//! * isotropic: f = −μ f_n tanh(k |v_p| / 2) v_p / |v_p|.
//!
//! The wrench is w_g = (Σ f_x, Σ f_y, Σ r × f) over the evaluation points: the
//! corners (m g / 4 each) or a midpoint grid over the footprint (m g / area per unit
//! area). The isotropic law's tanh(k s / 2) / s is evaluated by its series near s = 0,
//! so it stays smooth at rest and dual numbers get finite derivatives there.
//!
//! [`FrictionPoints::wrench`] is generic over [`Real`] (the MPC's dual numbers run
//! it); the simulator uses [`FrictionPoints::wrench_f64`], the same sums over fixed
//! lanes of [`LANES`] points with the branch-free [`tanh_fast`] so that they
//! vectorise (AVX2 when the CPU has it, with bit-identical results either way). Tests
//! hold the two paths together to 1e-13.
//!
//! ## Convergence of the patch quadrature
//!
//! Paper box (1.5 kg, 0.565 × 0.755 m, μ 0.4), isotropic law, k = 50 s/m, twist
//! (0.3 m/s, 0.1 m/s, 0.8 rad/s) at θ = 0.4 rad — the instantaneous centre of rotation
//! lies inside the footprint, the hard case for quadrature. Reference: resolution
//! 1024. Error = |w − w_ref| / |w_ref| with the torque scaled by the half-diagonal;
//! cost from `cargo run --release -p basepush-tools --bin basepush -- bench friction`:
//!
#![doc = include_str!("../docs/patch-convergence.md")]

mod fast;

pub use fast::{LANES, expm1_neg, tanh_fast, tanh_over_s_fast};

use crate::geometry::{Footprint, Vec2};
use crate::params::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, GRAVITY};
use crate::real::{Real, c};
use fast::FastPoints;

/// The points at which friction is evaluated, with their normal loads: built once
/// from a footprint, then evaluated any number of times without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionPoints {
    points: Vec<Vec2>,
    loads: Vec<f64>,
    law: FrictionLaw,
    k: f64,
    mu: f64,
    /// The points in the fast path's layout, for [`FrictionPoints::wrench_f64`].
    fast: FastPoints,
}

impl FrictionPoints {
    /// Evaluation points for `friction` over `footprint`, with the load of `body`.
    pub fn new(footprint: &Footprint, body: &BoxParams, friction: &FrictionParams) -> Self {
        let weight = body.mass * GRAVITY;
        let (points, loads) = match friction.model {
            FrictionModel::Corners => {
                let n = footprint.len();
                let pts = footprint.vertices().to_vec();
                (pts, vec![weight / n as f64; n])
            }
            FrictionModel::Patch { resolution } => {
                patch_points(footprint, resolution.max(1), weight)
            }
            FrictionModel::Gauss2 => gauss2_points(footprint, weight),
        };
        let fast = FastPoints::new(&points, &loads, body.mu);
        Self {
            points,
            loads,
            law: friction.law,
            k: friction.k,
            mu: body.mu,
            fast,
        }
    }

    /// The evaluation points, object frame.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// The normal load on each point, N; they sum to m g.
    pub fn loads(&self) -> &[f64] {
        &self.loads
    }

    /// The friction wrench `[f_x, f_y, τ]` (world frame, about the centroid) for a box
    /// at heading `theta` moving with world twist `twist = [ẋ, ẏ, θ̇]`.
    pub fn wrench<T: Real>(&self, theta: T, twist: [T; 3]) -> [T; 3] {
        let (s, co) = theta.sin_cos();
        let half_k = 0.5 * self.k;
        let (mut fx, mut fy, mut tau) = (T::zero(), T::zero(), T::zero());
        for (p, &load) in self.points.iter().zip(&self.loads) {
            let rx = co * p[0] - s * p[1];
            let ry = s * p[0] + co * p[1];
            let vx = twist[0] - twist[2] * ry;
            let vy = twist[1] + twist[2] * rx;
            let scale = c::<T>(-self.mu * load);
            let (px, py) = match self.law {
                FrictionLaw::Componentwise => (tanh_sat(vx * half_k), tanh_sat(vy * half_k)),
                FrictionLaw::Isotropic => {
                    let g = tanh_over_s(vx * vx + vy * vy, half_k);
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

impl FrictionPoints {
    /// The same wrench as [`FrictionPoints::wrench`] on `f64`, written for speed: the
    /// points are processed in lanes of [`LANES`] that the compiler vectorises, with the
    /// branch-free [`tanh_fast`] instead of libm's. The isotropic law is evaluated in the
    /// object frame (it is rotation invariant) and the force rotated back once. Agrees
    /// with the generic path to rounding (a test checks 1e-13 relative).
    #[inline]
    pub fn wrench_f64(&self, theta: f64, twist: [f64; 3]) -> [f64; 3] {
        let (s, co) = theta.sin_cos();
        self.wrench_f64_sc(s, co, twist)
    }

    /// [`FrictionPoints::wrench_f64`] with sin θ and cos θ given.
    #[inline]
    pub fn wrench_f64_sc(&self, s: f64, co: f64, twist: [f64; 3]) -> [f64; 3] {
        let h = 0.5 * self.k;
        match self.law {
            FrictionLaw::Isotropic => {
                // object-frame velocity of the centroid
                let ux = co * twist[0] + s * twist[1];
                let uy = -s * twist[0] + co * twist[1];
                let [fx, fy, tau] = self.fast.isotropic((ux, uy, twist[2], h));
                [co * fx - s * fy, s * fx + co * fy, tau]
            }
            FrictionLaw::Componentwise => self.fast.componentwise((s, co, twist, h)),
        }
    }
}

/// tanh(h s) / s for s = √s2 ≥ 0, smooth through s = 0.
#[inline]
pub fn tanh_over_s<T: Real>(s2: T, h: f64) -> T {
    let x2 = s2 * (h * h);
    if x2.re() < 1e-4 {
        // tanh(x)/x = 1 − x²/3 + 2x⁴/15 − 17x⁶/315 + O(x⁸); x⁸ < 1e-16 here.
        let series =
            T::one() - x2 * (1.0 / 3.0) + x2 * x2 * (2.0 / 15.0) - x2 * x2 * x2 * (17.0 / 315.0);
        series * h
    } else {
        let s = s2.sqrt();
        tanh_sat(s * h) / s
    }
}

/// Beyond this |x| tanh(x) rounds to ±1 in double precision (1 − tanh 20 ≈ 8.5e-18,
/// below half an ulp of 1) and its derivative 1 − tanh² ≈ 1.7e-17 is negligible.
const TANH_SATURATION: f64 = 20.0;

/// tanh(x) that saturates instead of overflowing: num-dual's `tanh` is sinh / cosh,
/// NaN on dual numbers once |x| > ~710 (both overflow). Past ±[`TANH_SATURATION`] the
/// result is the constant ±1 (zero derivative, wrong by < 2e-17); below it this is
/// num-dual's tanh unchanged, so f64 results are bit-identical to libm's.
#[inline]
pub fn tanh_sat<T: Real>(x: T) -> T {
    let r = x.re();
    if r > TANH_SATURATION {
        T::one()
    } else if r < -TANH_SATURATION {
        -T::one()
    } else {
        x.tanh()
    }
}

/// The footprint's bounding box (x0, x1, y0, y1), object frame.
fn bounds(footprint: &Footprint) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for v in footprint.vertices() {
        x0 = x0.min(v[0]);
        x1 = x1.max(v[0]);
        y0 = y0.min(v[1]);
        y1 = y1.max(v[1]);
    }
    (x0, x1, y0, y1)
}

/// [`FrictionModel::Gauss2`]'s points and loads.
fn gauss2_points(footprint: &Footprint, weight: f64) -> (Vec<Vec2>, Vec<f64>) {
    let (x0, x1, y0, y1) = bounds(footprint);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let s = 1.0 / 3f64.sqrt();
    let (a, b) = (0.5 * (x1 - x0) * s, 0.5 * (y1 - y0) * s);
    // the corners' order (counter-clockwise from −x, −y), scaled towards the centre
    let points = vec![
        [cx - a, cy - b],
        [cx + a, cy - b],
        [cx + a, cy + b],
        [cx - a, cy + b],
    ];
    (points, vec![weight / 4.0; 4])
}

fn patch_points(footprint: &Footprint, n: usize, weight: f64) -> (Vec<Vec2>, Vec<f64>) {
    let (x0, x1, y0, y1) = bounds(footprint);
    let (dx, dy) = ((x1 - x0) / n as f64, (y1 - y0) / n as f64);
    let mut points = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let p = [x0 + (i as f64 + 0.5) * dx, y0 + (j as f64 + 0.5) * dy];
            // A rectangle fills its bounding box; for other convex polygons the grid
            // keeps the cells whose midpoint lies inside (first-order accurate edges).
            if footprint.contains(p) {
                points.push(p);
            }
        }
    }
    let load = weight / points.len().max(1) as f64;
    let loads = vec![load; points.len()];
    (points, loads)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{BoxParams, FrictionParams};

    fn setup(law: FrictionLaw, model: FrictionModel, k: f64) -> FrictionPoints {
        let b = BoxParams::paper();
        let f = Footprint::rectangle(b.depth, b.width).unwrap();
        FrictionPoints::new(&f, &b, &FrictionParams { law, k, model })
    }

    fn rel_err(a: [f64; 3], b: [f64; 3], arm: f64) -> f64 {
        let d =
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + ((a[2] - b[2]) / arm).powi(2)).sqrt();
        let n = (b[0].powi(2) + b[1].powi(2) + (b[2] / arm).powi(2)).sqrt();
        d / n
    }

    #[test]
    fn loads_sum_to_weight() {
        for model in [
            FrictionModel::Corners,
            FrictionModel::Patch { resolution: 7 },
            FrictionModel::Gauss2,
        ] {
            let p = setup(FrictionLaw::Isotropic, model, 50.0);
            let total: f64 = p.loads().iter().sum();
            assert!((total - 1.5 * GRAVITY).abs() < 1e-12);
        }
    }

    /// The Gauss points carry a uniform load's second moments exactly (D²/12, W²/12
    /// about the centre; the corners' are D²/4, W²/4), and their friction torque in a
    /// spin about the centre is within 8 % of a fine patch's (measured 7 % above; the
    /// corners' 86 % above).
    #[test]
    fn gauss_points_have_the_uniform_loads_moments() {
        let b = BoxParams::paper();
        let moment = |p: &FrictionPoints, i: usize| {
            let w: f64 = p.loads().iter().sum();
            p.points()
                .iter()
                .zip(p.loads())
                .map(|(q, l)| l * q[i] * q[i])
                .sum::<f64>()
                / w
        };
        let g = setup(FrictionLaw::Isotropic, FrictionModel::Gauss2, 50.0);
        assert!((moment(&g, 0) - b.depth * b.depth / 12.0).abs() < 1e-12);
        assert!((moment(&g, 1) - b.width * b.width / 12.0).abs() < 1e-12);
        let fine = setup(
            FrictionLaw::Isotropic,
            FrictionModel::Patch { resolution: 64 },
            1000.0,
        );
        let g = setup(FrictionLaw::Isotropic, FrictionModel::Gauss2, 1000.0);
        let c = setup(FrictionLaw::Isotropic, FrictionModel::Corners, 1000.0);
        let spin = [0.0, 0.0, 0.5];
        let t_fine = fine.wrench(0.2_f64, spin)[2];
        let (tg, tc) = (g.wrench(0.2_f64, spin)[2], c.wrench(0.2_f64, spin)[2]);
        assert!(((tg - t_fine) / t_fine).abs() < 0.08, "{tg} vs {t_fine}");
        assert!(tc / t_fine > 1.8, "{tc} vs {t_fine}");
    }

    #[test]
    fn fast_translation_gives_mu_m_g_against_the_motion() {
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            let p = setup(law, FrictionModel::Patch { resolution: 8 }, 1000.0);
            let w = p.wrench(0.3_f64, [0.5, 0.0, 0.0]);
            assert!((w[0] + 0.4 * 1.5 * GRAVITY).abs() < 1e-6, "{w:?}");
            assert!(w[1].abs() < 1e-9 && w[2].abs() < 1e-9);
        }
    }

    #[test]
    fn laws_agree_on_axis_translation_and_differ_diagonally() {
        let iso = setup(FrictionLaw::Isotropic, FrictionModel::Corners, 50.0);
        let cw = setup(FrictionLaw::Componentwise, FrictionModel::Corners, 50.0);
        for v in [[0.02, 0.0, 0.0], [0.0, -0.3, 0.0]] {
            let (a, b) = (iso.wrench(0.0_f64, v), cw.wrench(0.0, v));
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() < 1e-12, "{a:?} {b:?}");
            }
        }
        let d = [0.5, 0.5, 0.0];
        let (a, b) = (iso.wrench(0.0_f64, d), cw.wrench(0.0, d));
        let (na, nb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
        assert!(
            nb > na * 1.3,
            "componentwise {nb} should exceed isotropic {na}"
        );
    }

    #[test]
    fn isotropic_law_is_rotation_invariant() {
        let p = setup(
            FrictionLaw::Isotropic,
            FrictionModel::Patch { resolution: 10 },
            50.0,
        );
        let (th, v, w) = (0.0_f64, [0.2, 0.05], 0.3);
        let base = p.wrench(th, [v[0], v[1], w]);
        let rot = 0.9_f64;
        let (s, co) = rot.sin_cos();
        let vr = [co * v[0] - s * v[1], s * v[0] + co * v[1]];
        let turned = p.wrench(th + rot, [vr[0], vr[1], w]);
        let expect = [
            co * base[0] - s * base[1],
            s * base[0] + co * base[1],
            base[2],
        ];
        for i in 0..3 {
            assert!(
                (turned[i] - expect[i]).abs() < 1e-9,
                "{turned:?} {expect:?}"
            );
        }
    }

    #[test]
    fn friction_opposes_rotation_and_vanishes_at_rest() {
        let p = setup(
            FrictionLaw::Isotropic,
            FrictionModel::Patch { resolution: 12 },
            50.0,
        );
        assert_eq!(p.wrench(0.2_f64, [0.0, 0.0, 0.0]), [0.0, 0.0, 0.0]);
        let w = p.wrench(0.2_f64, [0.0, 0.0, 1.0]);
        assert!(w[2] < 0.0 && w[0].abs() < 1e-9 && w[1].abs() < 1e-9);
    }

    #[test]
    fn tanh_over_s_is_continuous_at_the_series_switch() {
        let h = 25.0;
        let s2 = 1e-4 / (h * h);
        let a = tanh_over_s(s2 * (1.0 - 1e-9), h);
        let b = tanh_over_s(s2 * (1.0 + 1e-9), h);
        assert!((a - b).abs() < 1e-12 * h);
        assert!((tanh_over_s(0.0, h) - h).abs() < 1e-15);
    }

    #[test]
    fn fast_tanh_matches_libm() {
        let mut worst: f64 = 0.0;
        let mut x = 1e-12;
        while x < 40.0 {
            for v in [x, -x] {
                let (a, b) = (tanh_fast(v), v.tanh());
                worst = worst.max((a - b).abs() / b.abs());
            }
            x *= 1.001;
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert_eq!(tanh_fast(0.0), 0.0);
        assert_eq!(tanh_fast(1e4), 1.0);
        assert!((tanh_over_s_fast(0.0, 25.0) - 25.0).abs() < 1e-15);
        for s in [1e-9, 1e-4, 0.01, 0.3, 2.0] {
            let (a, b) = (tanh_over_s_fast(s * s, 25.0), (25.0 * s).tanh() / s);
            assert!((a - b).abs() < 1e-15 * b, "{s}: {a} {b}");
        }
    }

    /// The fast f64 path and the generic one agree to rounding for both laws, both
    /// models, padded and unpadded lanes.
    #[test]
    fn fast_wrench_matches_the_generic_one() {
        let arm = 0.5 * (0.565_f64.powi(2) + 0.755_f64.powi(2)).sqrt();
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for model in [
                FrictionModel::Corners,
                FrictionModel::Patch { resolution: 16 },
                FrictionModel::Patch { resolution: 7 },
            ] {
                let p = setup(law, model, 50.0);
                for (i, twist) in [
                    [0.3, 0.1, 0.8],
                    [0.0, 0.0, 0.0],
                    [1e-5, -2e-6, 1e-4],
                    [-0.5, 0.2, -2.0],
                    [0.0, 0.0, 0.3],
                    [2.0, 0.0, 0.0],
                ]
                .into_iter()
                .enumerate()
                {
                    let th = -1.0 + 0.7 * i as f64;
                    let (a, b) = (p.wrench_f64(th, twist), p.wrench(th, twist));
                    let scale = 1.5 * GRAVITY * 0.4;
                    for j in 0..3 {
                        let d = if j == 2 {
                            (a[j] - b[j]) / arm
                        } else {
                            a[j] - b[j]
                        };
                        assert!(
                            d.abs() < 1e-13 * scale,
                            "{law:?} {model:?} {twist:?}: {a:?} {b:?}"
                        );
                    }
                }
            }
        }
    }

    /// Every build of the kernels this CPU runs (baseline, AVX2, AVX-512) gives
    /// bit-identical wrenches: the results do not depend on the machine.
    #[test]
    fn simd_width_does_not_change_a_bit() {
        let kernels = fast::Kernel::available();
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for model in [
                FrictionModel::Corners,
                FrictionModel::Patch { resolution: 16 },
                FrictionModel::Patch { resolution: 5 },
                FrictionModel::Patch { resolution: 3 },
            ] {
                let mut p = setup(law, model, 50.0);
                for twist in [[0.3, 0.1, 0.8], [1e-4, 0.0, -0.2], [-0.7, 0.4, 0.0]] {
                    let bits: Vec<_> = kernels
                        .iter()
                        .map(|&k| {
                            p.fast.kernel = k;
                            p.wrench_f64(0.4, twist).map(f64::to_bits)
                        })
                        .collect();
                    assert!(
                        bits.windows(2).all(|w| w[0] == w[1]),
                        "{law:?} {model:?} {kernels:?}: {bits:?}"
                    );
                }
            }
        }
    }

    /// The generic path on dual numbers stays finite where num-dual's own tanh
    /// (sinh / cosh) overflows to NaN, |k v / 2| > 710, and its derivatives there
    /// match central finite differences of the f64 wrench.
    #[test]
    fn dual_wrench_is_finite_at_large_k_v() {
        use num_dual::{Dual64, DualNum};
        let raw = Dual64::new(800.0, 1.0).tanh();
        assert!(
            raw.eps.is_nan(),
            "num-dual's tanh no longer overflows: {raw:?}"
        );
        let t = tanh_sat(Dual64::new(800.0, 1.0));
        assert_eq!((t.re, t.eps), (1.0, 0.0));
        let t = tanh_sat(Dual64::new(-800.0, 1.0));
        assert_eq!((t.re, t.eps), (-1.0, 0.0));
        // below the saturation the values are libm's, bit for bit
        assert_eq!(tanh_sat(Dual64::new(3.0, 1.0)).re, 3.0_f64.tanh());
        let k = 1e5;
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            let p = setup(law, FrictionModel::Patch { resolution: 6 }, k);
            // |k v / 2| up to 5e4 at the points
            let (th, twist) = (0.3, [0.8, -0.4, 1.5]);
            for j in 0..3 {
                let mut dual = twist.map(Dual64::from);
                dual[j].eps = 1.0;
                let w = p.wrench(Dual64::from(th), dual);
                let e = 1e-6;
                let (mut up, mut down) = (twist, twist);
                up[j] += e;
                down[j] -= e;
                let (a, b) = (p.wrench(th, up), p.wrench(th, down));
                for i in 0..3 {
                    assert!(w[i].re.is_finite() && w[i].eps.is_finite(), "{law:?} {w:?}");
                    let fd = (a[i] - b[i]) / (2.0 * e);
                    let tol = 1e-6 * (1.0 + fd.abs());
                    assert!(
                        (w[i].eps - fd).abs() < tol,
                        "{law:?} d{i}/d{j}: {} vs {fd}",
                        w[i].eps
                    );
                }
            }
        }
    }

    /// The patch wrench converges as the resolution grows, at about second order.
    #[test]
    fn patch_quadrature_converges() {
        let arm = 0.5 * (0.565_f64.powi(2) + 0.755_f64.powi(2)).sqrt();
        let twist = [0.3, 0.1, 0.8];
        let reference = setup(
            FrictionLaw::Isotropic,
            FrictionModel::Patch { resolution: 512 },
            50.0,
        )
        .wrench(0.4_f64, twist);
        let errs: Vec<f64> = [4, 8, 16, 32, 64]
            .iter()
            .map(|&n| {
                let w = setup(
                    FrictionLaw::Isotropic,
                    FrictionModel::Patch { resolution: n },
                    50.0,
                )
                .wrench(0.4_f64, twist);
                rel_err(w, reference, arm)
            })
            .collect();
        for pair in errs.windows(2) {
            assert!(pair[1] < pair[0], "errors must fall: {errs:?}");
        }
        assert!(errs[4] < 1e-3, "{errs:?}");
        assert!(errs[0] / errs[4] > 50.0, "{errs:?}");
    }
}
