//! A fast, deterministic sin/cos for the simulator's hot path.
//!
//! libm's `sin` and `cos` are two calls of ~10–20 ns each here; a World step needs
//! about a dozen. This is fdlibm's algorithm without its large-argument path:
//! x = k π/2 + r with a three-part Cody–Waite split of π/2 (exact for |k| < 2²⁰),
//! fdlibm's minimax kernels on |r| ≤ π/4, and the quadrant swap. Accurate to about
//! one ulp; |x| ≥ 10⁵ (never a heading in practice) and non-finite x go to libm.

// fdlibm's literals digit for digit; each rounds to fdlibm's hexadecimal constant.
#![allow(clippy::excessive_precision)]

const MAGIC: f64 = 6755399441055744.0; // 1.5 × 2⁵²: adding it rounds to an integer
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
// π/2 = P1 + P2 + P3 + P3T, P1..P3 with 33 significant bits (fdlibm's pio2_1..3)
const P1: f64 = 1.570_796_326_734_125_614_17;
const P2: f64 = 6.077_100_506_303_965_976_60e-11;
const P3: f64 = 2.022_266_248_711_166_455_80e-21;
const P3T: f64 = 8.478_427_660_368_899_569_97e-32;

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

#[inline(always)]
fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x + v * (S1 + z * r)
}

#[inline(always)]
fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + z * r)
}

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() >= 1e5 {
        return x.sin_cos();
    }
    let kf = x * TWO_OVER_PI + MAGIC;
    let k = kf - MAGIC;
    let r = (((x - k * P1) - k * P2) - k * P3) - k * P3T;
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    // the low bits of kf hold k in two's complement
    match kf.to_bits() & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Below this |δ| [`rotate`] uses its series (truncation below δ⁸/8! < 2.5e-21).
const ROTATE_SERIES: f64 = 0.01;

/// (sin θ, cos θ) from `(sin θ₀, cos θ₀)` = `sc0` by the rotation through δ = θ − θ₀:
/// sin θ = sin θ₀ cos δ + cos θ₀ sin δ, cos θ = cos θ₀ cos δ − sin θ₀ sin δ, with sin δ
/// and cos δ by their series for the small δ of one step (a few multiplications
/// instead of a [`sin_cos`]); exact `sc0` at δ = 0, [`sin_cos`] for |δ| ≥ 0.01.
#[inline(always)]
pub fn rotate(sc0: (f64, f64), theta0: f64, theta: f64) -> (f64, f64) {
    let d = theta - theta0;
    if d == 0.0 {
        return sc0;
    }
    if d.is_nan() || d.abs() >= ROTATE_SERIES {
        return sin_cos(theta);
    }
    let d2 = d * d;
    // sin δ to δ⁷ and cos δ to δ⁶: the next terms are below 2.5e-21 here
    // reciprocal constants, not divisions: see `robot::RobotStep::eval_with`
    let sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))));
    let cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)));
    let (s0, c0) = sc0;
    (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_libm_to_an_ulp() {
        let mut worst: f64 = 0.0;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            worst = worst.max((s - ls).abs()).max((c - lc).abs());
        };
        for i in -200_000..=200_000 {
            check(i as f64 * 2.5e-4);
        }
        for x in [
            1e-300,
            1e-9,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            99999.0,
        ] {
            check(x);
            check(-x);
        }
        assert!(worst <= 2.3e-16, "worst absolute error {worst}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(2e5), 2e5_f64.sin_cos());
        assert!(sin_cos(f64::NAN).0.is_nan());
    }

    /// The series rotation agrees with sin_cos of the rotated angle to about an ulp,
    /// on both sides of the switch to sin_cos.
    #[test]
    fn rotation_by_small_angles_matches_sin_cos() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let theta0 = -7.0 + 0.007 * i as f64;
            let sc0 = sin_cos(theta0);
            for d in [0.0, 1e-12, -3e-7, 5e-4, -0.0099999, 0.0100001, 0.3] {
                let (s, c) = rotate(sc0, theta0, theta0 + d);
                let (ls, lc) = (theta0 + d).sin_cos();
                worst = worst.max((s - ls).abs()).max((c - lc).abs());
            }
        }
        assert!(worst <= 4.5e-16, "worst absolute error {worst}");
        assert_eq!(rotate((0.25, 0.5), 1.0, 1.0), (0.25, 0.5));
    }

    #[test]
    fn is_odd_and_even() {
        for x in [0.3, 1.9, -2.7, 40.0] {
            let (a, b) = (sin_cos(x), sin_cos(-x));
            assert_eq!(a.0, -b.0);
            assert_eq!(a.1, b.1);
        }
    }
}
