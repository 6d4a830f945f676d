//! The f64 fast path of the friction wrench: the points in fixed lanes, branch-free
//! kernels the compiler vectorises, one build per instruction set.
//!
//! The sums run in a fixed layout: a footprint of at most [`LANES`] points (the
//! corners model) is one group of [`LANES`] accumulators; a larger one (the patch) is
//! laid out in groups of `2 × LANES` points, one accumulator per slot, padded with
//! zero-load points. The result depends on this layout only, never on the machine:
//! the AVX-512, AVX2 and baseline builds below compile the same scalar code without
//! FMA (Rust never contracts a·b + c), so they agree to the bit (a test checks it).
//! Which build runs is chosen once per [`super::FrictionPoints`] from the CPU.
//!
//! Measured on the development VM (AMD EPYC, Zen 4), patch 16 isotropic, one
//! evaluation: AVX-512 with 8-wide registers 660 ns, AVX2 1140 ns, SSE2 1810 ns (the
//! 4-wide layout with AVX2 that preceded this one: 1070 ns).

use crate::geometry::Vec2;

/// Width of the accumulation lanes of a one-group footprint; larger footprints use
/// groups of twice as many. The sums always run in this layout, so the result does not
/// depend on the machine's SIMD width.
pub const LANES: usize = 4;

/// Slots per group of a many-point footprint.
const WIDE: usize = 2 * LANES;

/// One group of points: x, y and −μ × load per slot.
type Group<const N: usize> = [[f64; N]; 3];

/// Which build of the many-group kernels runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kernel {
    /// Portable (SSE2 on x86-64).
    Baseline,
    /// Compiled for AVX2.
    Avx2,
    /// Compiled for AVX-512F (one group per register).
    Avx512,
}

impl Kernel {
    /// The widest build this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Baseline
    }

    /// Every build this CPU runs (for the tests that hold them together).
    #[cfg(test)]
    pub(super) fn available() -> Vec<Self> {
        let mut all = vec![Self::Baseline];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                all.push(Self::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Self::Avx512);
            }
        }
        all
    }
}

/// The evaluation points in the fast path's layout.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct FastPoints {
    /// The one group of a footprint of at most [`LANES`] points (else unused).
    single: Group<LANES>,
    /// The groups of a larger footprint (empty for one group).
    wide: Vec<Group<WIDE>>,
    /// The build that runs `wide`.
    pub(super) kernel: Kernel,
}

/// Arguments of the isotropic kernel: object-frame centroid velocity (ux, uy), yaw rate
/// ω and k/2.
pub(super) type IsoArgs = (f64, f64, f64, f64);
/// Arguments of the componentwise kernel: sin θ, cos θ, the world twist and k/2.
pub(super) type CompArgs = (f64, f64, [f64; 3], f64);

impl FastPoints {
    /// The layout of `points` with loads `loads` and friction coefficient `mu`.
    pub(super) fn new(points: &[Vec2], loads: &[f64], mu: f64) -> Self {
        let mut single = [[0.0; LANES]; 3];
        let mut wide = Vec::new();
        if points.len() <= LANES {
            for (l, (p, &load)) in points.iter().zip(loads).enumerate() {
                single[0][l] = p[0];
                single[1][l] = p[1];
                single[2][l] = -mu * load;
            }
        } else {
            for (pts, lds) in points.chunks(WIDE).zip(loads.chunks(WIDE)) {
                let mut g = [[0.0; WIDE]; 3];
                for (l, (p, &load)) in pts.iter().zip(lds).enumerate() {
                    g[0][l] = p[0];
                    g[1][l] = p[1];
                    g[2][l] = -mu * load;
                }
                wide.push(g);
            }
        }
        Self {
            single,
            wide,
            kernel: Kernel::detect(),
        }
    }

    /// Σ f_x, Σ f_y, Σ p × f of the isotropic law, object frame.
    #[inline(always)]
    pub(super) fn isotropic(&self, args: IsoArgs) -> [f64; 3] {
        if self.wide.is_empty() {
            let mut acc = [[0.0; LANES]; 3];
            for l in 0..LANES {
                isotropic_slot(&mut acc, &self.single, l, args);
            }
            return acc.map(lane_sum);
        }
        let acc = match self.kernel {
            // SAFETY: the kernel is only chosen when the CPU reports the feature.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { isotropic_avx512(&self.wide, args) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { isotropic_avx2(&self.wide, args) },
            _ => isotropic_halves(&self.wide, args),
        };
        acc.map(wide_sum)
    }

    /// Σ f_x, Σ f_y, Σ r × f of the componentwise law, world frame.
    #[inline(always)]
    pub(super) fn componentwise(&self, args: CompArgs) -> [f64; 3] {
        if self.wide.is_empty() {
            let mut acc = [[0.0; LANES]; 3];
            for l in 0..LANES {
                componentwise_slot(&mut acc, &self.single, l, args);
            }
            return acc.map(lane_sum);
        }
        let acc = match self.kernel {
            // SAFETY: the kernel is only chosen when the CPU reports the feature.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { componentwise_avx512(&self.wide, args) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { componentwise_avx2(&self.wide, args) },
            _ => componentwise_halves(&self.wide, args),
        };
        acc.map(wide_sum)
    }
}

/// One slot of the isotropic law in the object frame.
#[inline(always)]
fn isotropic_slot<const N: usize>(
    acc: &mut Group<N>,
    g: &Group<N>,
    l: usize,
    (ux, uy, w, h): IsoArgs,
) {
    let (px, py, ml) = (g[0][l], g[1][l], g[2][l]);
    let vx = ux - w * py;
    let vy = uy + w * px;
    let k = ml * tanh_over_s_fast(vx * vx + vy * vy, h);
    let (fx, fy) = (k * vx, k * vy);
    acc[0][l] += fx;
    acc[1][l] += fy;
    acc[2][l] += px * fy - py * fx;
}

/// One slot of the componentwise law in the world frame.
#[inline(always)]
fn componentwise_slot<const N: usize>(
    acc: &mut Group<N>,
    g: &Group<N>,
    l: usize,
    (s, co, t, h): CompArgs,
) {
    let (px, py, ml) = (g[0][l], g[1][l], g[2][l]);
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

/// The many-group kernels, in two forms with the same sums: all `WIDE` slots of a
/// group in one loop (one AVX-512 register), or its two halves in turn (SSE2 and AVX2
/// run out of registers on the full width and spill).
macro_rules! kernels {
    ($slot:ident, $args:ty, $full:ident, $halves:ident, $avx512:ident, $avx2:ident) => {
        #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
        #[inline(always)]
        fn $full(groups: &[Group<WIDE>], args: $args) -> Group<WIDE> {
            let mut acc = [[0.0; WIDE]; 3];
            for g in groups {
                for l in 0..WIDE {
                    $slot(&mut acc, g, l, args);
                }
            }
            acc
        }

        #[inline(always)]
        fn $halves(groups: &[Group<WIDE>], args: $args) -> Group<WIDE> {
            let mut acc = [[0.0; WIDE]; 3];
            for g in groups {
                for l in 0..LANES {
                    $slot(&mut acc, g, l, args);
                }
                for l in LANES..WIDE {
                    $slot(&mut acc, g, l, args);
                }
            }
            acc
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $avx512(groups: &[Group<WIDE>], args: $args) -> Group<WIDE> {
            $full(groups, args)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2(groups: &[Group<WIDE>], args: $args) -> Group<WIDE> {
            $halves(groups, args)
        }
    };
}

kernels!(
    isotropic_slot,
    IsoArgs,
    isotropic_full,
    isotropic_halves,
    isotropic_avx512,
    isotropic_avx2
);
kernels!(
    componentwise_slot,
    CompArgs,
    componentwise_full,
    componentwise_halves,
    componentwise_avx512,
    componentwise_avx2
);

#[inline(always)]
fn lane_sum(a: [f64; LANES]) -> f64 {
    (a[0] + a[1]) + (a[2] + a[3])
}

/// The slots of a wide group folded onto [`LANES`] (slot l with slot l + LANES), then
/// [`lane_sum`].
#[inline(always)]
fn wide_sum(a: [f64; WIDE]) -> f64 {
    lane_sum([a[0] + a[4], a[1] + a[5], a[2] + a[6], a[3] + a[7]])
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
