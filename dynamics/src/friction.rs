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

use crate::geometry::{Footprint, Vec2};
use crate::params::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, GRAVITY};
use crate::real::{Real, c};

/// The points at which friction is evaluated, with their normal loads: built once
/// from a footprint, then evaluated any number of times without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionPoints {
    points: Vec<Vec2>,
    loads: Vec<f64>,
    law: FrictionLaw,
    k: f64,
    mu: f64,
    /// The points in lanes of [`LANES`] for [`FrictionPoints::wrench_f64`]: x, y and
    /// −μ × load, padded with zero-load points.
    lanes: Vec<[[f64; LANES]; 3]>,
    /// Whether the CPU has AVX2 (the lanes then run in one register).
    avx2: bool,
}

/// Width of the fixed accumulation lanes of the fast f64 path. The sums always run in
/// this lane order, so the result does not depend on the machine's SIMD width.
pub const LANES: usize = 4;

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
        };
        let mut lanes = Vec::with_capacity(points.len().div_ceil(LANES));
        for (pts, lds) in points.chunks(LANES).zip(loads.chunks(LANES)) {
            let mut lane = [[0.0; LANES]; 3];
            for (l, (p, &load)) in pts.iter().zip(lds).enumerate() {
                lane[0][l] = p[0];
                lane[1][l] = p[1];
                lane[2][l] = -body.mu * load;
            }
            lanes.push(lane);
        }
        // A single lane group is latency bound: inlined, it overlaps with the caller's
        // work, which beats the wider registers of the out-of-line AVX2 call.
        let avx2 = has_avx2() && lanes.len() > 1;
        Self {
            points,
            loads,
            law: friction.law,
            k: friction.k,
            mu: body.mu,
            lanes,
            avx2,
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
                FrictionLaw::Componentwise => ((vx * half_k).tanh(), (vy * half_k).tanh()),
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
                let args = (ux, uy, twist[2], h);
                #[cfg(target_arch = "x86_64")]
                let acc = if self.avx2 {
                    // SAFETY: `avx2` is set only when the CPU reports AVX2.
                    unsafe { isotropic_lanes_avx2(&self.lanes, args) }
                } else {
                    isotropic_lanes(&self.lanes, args)
                };
                #[cfg(not(target_arch = "x86_64"))]
                let acc = isotropic_lanes(&self.lanes, args);
                let (fx, fy, tau) = (lane_sum(acc[0]), lane_sum(acc[1]), lane_sum(acc[2]));
                [co * fx - s * fy, s * fx + co * fy, tau]
            }
            FrictionLaw::Componentwise => {
                let args = (s, co, twist, h);
                #[cfg(target_arch = "x86_64")]
                let acc = if self.avx2 {
                    // SAFETY: `avx2` is set only when the CPU reports AVX2.
                    unsafe { componentwise_lanes_avx2(&self.lanes, args) }
                } else {
                    componentwise_lanes(&self.lanes, args)
                };
                #[cfg(not(target_arch = "x86_64"))]
                let acc = componentwise_lanes(&self.lanes, args);
                [lane_sum(acc[0]), lane_sum(acc[1]), lane_sum(acc[2])]
            }
        }
    }
}

type Lanes = [[f64; LANES]; 3];

/// The isotropic law in the object frame, lane by lane: `(ux, uy, ω, k/2)`.
#[inline(always)]
fn isotropic_lanes(lanes: &[Lanes], (ux, uy, w, h): (f64, f64, f64, f64)) -> Lanes {
    let mut acc = [[0.0; LANES]; 3];
    for lane in lanes {
        for l in 0..LANES {
            let (px, py, ml) = (lane[0][l], lane[1][l], lane[2][l]);
            let vx = ux - w * py;
            let vy = uy + w * px;
            let g = ml * tanh_over_s_fast(vx * vx + vy * vy, h);
            let (fx, fy) = (g * vx, g * vy);
            acc[0][l] += fx;
            acc[1][l] += fy;
            acc[2][l] += px * fy - py * fx;
        }
    }
    acc
}

/// The componentwise law in the world frame, lane by lane: `(sin θ, cos θ, twist, k/2)`.
#[inline(always)]
fn componentwise_lanes(lanes: &[Lanes], (s, co, t, h): (f64, f64, [f64; 3], f64)) -> Lanes {
    let mut acc = [[0.0; LANES]; 3];
    for lane in lanes {
        for l in 0..LANES {
            let (px, py, ml) = (lane[0][l], lane[1][l], lane[2][l]);
            let rx = co * px - s * py;
            let ry = s * px + co * py;
            let vx = t[0] - t[2] * ry;
            let vy = t[1] + t[2] * rx;
            let fx = ml * tanh_fast(vx * h);
            let fy = ml * tanh_fast(vy * h);
            acc[0][l] += fx;
            acc[1][l] += fy;
            acc[2][l] += rx * fy - ry * fx;
        }
    }
    acc
}

// The same code compiled for AVX2 (one lane group per register). No FMA is enabled
// and Rust never contracts a·b + c, so the results are bit-identical to the SSE2 ones.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn isotropic_lanes_avx2(lanes: &[Lanes], args: (f64, f64, f64, f64)) -> Lanes {
    isotropic_lanes(lanes, args)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn componentwise_lanes_avx2(lanes: &[Lanes], args: (f64, f64, [f64; 3], f64)) -> Lanes {
    componentwise_lanes(lanes, args)
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[inline(always)]
fn lane_sum(a: [f64; LANES]) -> f64 {
    (a[0] + a[1]) + (a[2] + a[3])
}

/// e^y − 1 for y ≤ 0, branch-free (vectorisable) and accurate to a few ulp relative,
/// also near 0 where e^y − 1 would cancel.
///
/// y = n ln 2 + r with |r| ≤ ln 2 / 2 (Cody–Waite split of ln 2), e^r − 1 by its
/// Taylor series to r¹³ (remainder below 1.3e-17 relative) evaluated by Estrin's
/// scheme, then
/// e^y − 1 = 2ⁿ (e^r − 1) + (2ⁿ − 1) with 2ⁿ built from the exponent bits. Arguments
/// below −700 are clamped (e^y − 1 = −1 to double precision long before).
#[inline(always)]
pub fn expm1_neg(y: f64) -> f64 {
    const MAGIC: f64 = 6755399441055744.0; // 1.5 × 2⁵²: adding it rounds to an integer
    // ln 2 = LN2_HI + LN2_LO, LN2_HI with 32 significant bits so n LN2_HI is exact
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let y = y.max(-700.0);
    let kf = y * std::f64::consts::LOG2_E + MAGIC;
    let n = kf - MAGIC;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    // Estrin's scheme on the Taylor coefficients c_k = 1/(k+1)!, e^r − 1 = r Σ c_k r^k:
    // a short dependency chain, which matters for the four-point corners model where
    // there is no other work to overlap with.
    const C: [f64; 13] = [
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let s0 = (C[0] + C[1] * r) + (C[2] + C[3] * r) * r2;
    let s1 = (C[4] + C[5] * r) + (C[6] + C[7] * r) * r2;
    let s2 = (C[8] + C[9] * r) + (C[10] + C[11] * r) * r2;
    let p = (s0 + s1 * r4) + (s2 + C[12] * r4) * r8;
    let em = r * p;
    // 2ⁿ: the low bits of kf hold n (two's complement, MAGIC's low 12 bits are zero);
    // the clamp at −700 keeps n + 1023 ∈ [13, 1023], a normal exponent.
    let scale = f64::from_bits(kf.to_bits().wrapping_add(1023) << 52);
    scale * em + (scale - 1.0)
}

/// tanh(x), branch-free: tanh(|x|) = −m / (2 + m) with m = e^{−2|x|} − 1, sign restored.
#[inline(always)]
pub fn tanh_fast(x: f64) -> f64 {
    let m = expm1_neg(-2.0 * x.abs());
    (-m / (2.0 + m)).copysign(x)
}

/// tanh(h s) / s for s = √s2 ≥ 0, branch-free; h at s = 0 (s is floored at a tiny
/// value where tanh(h s) / s = h exactly in double precision).
#[inline(always)]
pub fn tanh_over_s_fast(s2: f64, h: f64) -> f64 {
    let x = (s2.sqrt() * h).max(1e-200);
    let m = expm1_neg(-2.0 * x);
    h * (-m / (x * (2.0 + m)))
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
        (s * h).tanh() / s
    }
}

fn patch_points(footprint: &Footprint, n: usize, weight: f64) -> (Vec<Vec2>, Vec<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for v in footprint.vertices() {
        x0 = x0.min(v[0]);
        x1 = x1.max(v[0]);
        y0 = y0.min(v[1]);
        y1 = y1.max(v[1]);
    }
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
        ] {
            let p = setup(FrictionLaw::Isotropic, model, 50.0);
            let total: f64 = p.loads().iter().sum();
            assert!((total - 1.5 * GRAVITY).abs() < 1e-12);
        }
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

    /// The AVX2 and the baseline builds of the lanes give bit-identical wrenches: the
    /// results do not depend on the machine the simulator runs on.
    #[test]
    fn simd_width_does_not_change_a_bit() {
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for model in [
                FrictionModel::Corners,
                FrictionModel::Patch { resolution: 16 },
                FrictionModel::Patch { resolution: 5 },
            ] {
                let mut p = setup(law, model, 50.0);
                if !p.avx2 {
                    continue; // one lane group, or no AVX2 on this CPU
                }
                for twist in [[0.3, 0.1, 0.8], [1e-4, 0.0, -0.2], [-0.7, 0.4, 0.0]] {
                    p.avx2 = true;
                    let a = p.wrench_f64(0.4, twist);
                    p.avx2 = false;
                    let b = p.wrench_f64(0.4, twist);
                    assert_eq!(
                        a.map(f64::to_bits),
                        b.map(f64::to_bits),
                        "{law:?} {model:?}"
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
