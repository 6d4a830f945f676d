//! A push path that starts and ends straight: the box's heading along it is a quartic
//! in arc length.
//!
//! # Why
//!
//! Pushed through a frictionless contact, the box is a unicycle whose curvature is set
//! by the contact offset y_c. Quasi-statically (the push force balances the floor's
//! friction wrench), a box whose centre of rotation lies at distance R = 1/κ on its y
//! axis needs, for uniform pressure and isotropic Coulomb friction over its footprint
//! A,
//!
//! ```text
//!  y_c = −M_f(κ) / F_f(κ),   M_f = μ p ∫ (x v̂_y − y v̂_x) dA,  F_f = μ p ∫ v̂_x dA,
//!  v̂ = (1 − κ y, κ x) / |(1 − κ y, κ x)|
//! ```
//!
//! and for small curvature |y_c| ≈ κ E[x²] = κ D²/12 (D the depth along the push). For
//! the paper's box (D = 0.565 m) that is y_c ≈ 0.027 m per m⁻¹; the exact relation
//! grows faster (κ = 2 m⁻¹ needs |y_c| = 0.075 m, κ = 3 m⁻¹ 0.17 m, κ = 4 m⁻¹ 0.30 m,
//! the end of the face's usable part). A path's curvature is then a contact offset the
//! robot must have slid to *before* the box reaches that point: the box leaves the
//! push's start at rest and centred (y_c = 0, κ = 0), and the contact slides along
//! the face at a finite rate. The cubic Hermite of [`super::reference`] starts with its
//! largest curvature (median 0.95 m⁻¹ at its start over the eval's tasks, peaks above
//! 4 m⁻¹); the box then falls outside the curve and the push ends beside the goal.
//!
//! # The path
//!
//! Heading as a function of the normalised arc length u = s / L ∈ [0, 1]:
//!
//! ```text
//!  θ(u) = θ₀ + c₁ u² + c₂ u³ + c₃ u⁴,   c₂ = 4Δ − 2c₁,  c₃ = c₁ − 3Δ,  Δ = θ_g − θ₀
//!  P(u) = p₀ + L ∫₀ᵘ (cos θ, sin θ) du',   κ(u) = θ'(u) / L
//! ```
//!
//! so θ(0) = θ₀, θ(1) = θ_g and κ(0) = κ(1) = 0: the path starts along the box's
//! heading with zero curvature (the curvature ramps up as the contact can slide) and
//! arrives straight along the goal's. The free coefficient c₁ and the length L are the
//! two unknowns of P(1) = g, solved by Newton's method from several starts of c₁; of
//! the solutions the one with the smallest peak curvature is kept. Over the eval's
//! task distribution its peak curvature is lower than the Hermite's (median 1.1 vs
//! 1.3 m⁻¹, 90th percentile 2.6 vs 3.3 m⁻¹). Arc length is exact by construction, so
//! the point at arc length s is at u = s / L; positions are tabulated on [`SAMPLES`]
//! chords by Simpson's rule.

use super::reference::SAMPLES;

/// Simpson sub-intervals per chord of the table (even).
const SIMPSON: usize = 4;
/// Simpson sub-intervals of the Newton solve's end-point integral (even).
const SOLVE_NODES: usize = 48;
/// Newton iterations per start.
const NEWTON_ITERATIONS: usize = 30;
/// End-point miss accepted as solved, m.
const SOLVED: f64 = 1e-7;
/// Longest path accepted, as a multiple of the straight distance (longer: a loop).
const MAX_LENGTH_RATIO: f64 = 2.5;

/// The quartic-heading path of the module docs, with its position table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuarticPath {
    th0: f64,
    c: [f64; 3],
    length: f64,
    table: [[f64; 2]; SAMPLES + 1],
}

/// Heading coefficients (c₁, c₂, c₃) for the turn `delta` and the free `c1`.
fn coefficients(delta: f64, c1: f64) -> [f64; 3] {
    [c1, 4.0 * delta - 2.0 * c1, c1 - 3.0 * delta]
}

/// θ(u) − θ₀.
fn turn(c: &[f64; 3], u: f64) -> f64 {
    u * u * (c[0] + u * (c[1] + u * c[2]))
}

/// dθ/du.
fn turn_rate(c: &[f64; 3], u: f64) -> f64 {
    u * (2.0 * c[0] + u * (3.0 * c[1] + u * 4.0 * c[2]))
}

/// ∫ₐᵇ (cos θ, sin θ) du by Simpson's rule on `n` (even) sub-intervals.
fn integral(th0: f64, c: &[f64; 3], a: f64, b: f64, n: usize) -> [f64; 2] {
    let h = (b - a) / n as f64;
    let mut sum = [0.0; 2];
    for i in 0..=n {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let (s, co) = (th0 + turn(c, a + i as f64 * h)).sin_cos();
        sum[0] += w * co;
        sum[1] += w * s;
    }
    [sum[0] * h / 3.0, sum[1] * h / 3.0]
}

impl QuarticPath {
    /// The path from `p0` heading `th0` to `goal` heading `th_goal` (unwrapped near
    /// `th0`: Δ is taken as given), or `None` when Newton's method finds no solution
    /// shorter than [`MAX_LENGTH_RATIO`] times the distance.
    pub fn solve(p0: [f64; 2], th0: f64, goal: [f64; 2], th_goal: f64) -> Option<Self> {
        let delta = th_goal - th0;
        let d = (goal[0] - p0[0]).hypot(goal[1] - p0[1]);
        if d <= 0.0 || !d.is_finite() || !delta.is_finite() {
            return None;
        }
        let g = [goal[0] - p0[0], goal[1] - p0[1]];
        // the end point of (c1, L) minus the goal
        let miss = |c1: f64, len: f64| {
            let e = integral(th0, &coefficients(delta, c1), 0.0, 1.0, SOLVE_NODES);
            [len * e[0] - g[0], len * e[1] - g[1]]
        };
        let mut best: Option<(f64, f64, f64)> = None;
        for start in [0.0, delta, 2.0 * delta, -delta, 3.0 * delta, 4.0, -4.0] {
            let (mut c1, mut len) = (start, d);
            let mut f = miss(c1, len);
            for _ in 0..NEWTON_ITERATIONS {
                if f[0].hypot(f[1]) < SOLVED {
                    break;
                }
                let e = 1e-6;
                let fa = miss(c1 + e, len);
                let fl = miss(c1, len + e);
                let j = [
                    [(fa[0] - f[0]) / e, (fl[0] - f[0]) / e],
                    [(fa[1] - f[1]) / e, (fl[1] - f[1]) / e],
                ];
                let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                if det.abs() < 1e-12 {
                    break;
                }
                let dc = -(j[1][1] * f[0] - j[0][1] * f[1]) / det;
                let dl = -(-j[1][0] * f[0] + j[0][0] * f[1]) / det;
                // damped: the length never more than halves or grows by half a step
                let scale = if dl.abs() > 0.5 * len {
                    0.5 * len / dl.abs()
                } else {
                    1.0
                };
                c1 += scale * dc;
                len = (len + scale * dl).max(0.05 * d);
                f = miss(c1, len);
            }
            if f[0].hypot(f[1]) < 1e-6 && len >= d * (1.0 - 1e-9) && len <= MAX_LENGTH_RATIO * d {
                let peak = peak_curvature(&coefficients(delta, c1), len);
                if best.is_none_or(|b| peak < b.0) {
                    best = Some((peak, c1, len));
                }
            }
        }
        let (_, c1, length) = best?;
        let c = coefficients(delta, c1);
        let mut table = [p0; SAMPLES + 1];
        for i in 1..=SAMPLES {
            let (a, b) = ((i - 1) as f64 / SAMPLES as f64, i as f64 / SAMPLES as f64);
            let e = integral(th0, &c, a, b, SIMPSON);
            table[i] = [
                table[i - 1][0] + length * e[0],
                table[i - 1][1] + length * e[1],
            ];
        }
        // the table's end is the goal up to the solve's tolerance: pin it
        table[SAMPLES] = goal;
        Some(Self {
            th0,
            c,
            length,
            table,
        })
    }

    /// The path's length L, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The largest |κ| along the path, m⁻¹ (sampled on 200 points).
    pub fn peak_curvature(&self) -> f64 {
        peak_curvature(&self.c, self.length)
    }

    /// Curvature at arc length `s` (clamped to the path), m⁻¹.
    pub fn curvature(&self, s: f64) -> f64 {
        turn_rate(&self.c, (s / self.length).clamp(0.0, 1.0)) / self.length
    }

    /// Heading at arc length `s` (clamped to the path), rad, continuous from θ₀.
    pub fn heading(&self, s: f64) -> f64 {
        self.th0 + turn(&self.c, (s / self.length).clamp(0.0, 1.0))
    }

    /// The point at arc length `s` (clamped): linear between the table's points (the
    /// chord's sagitta, κ (L/64)²/8, is below 2 mm for κ ≤ 2 m⁻¹ and L ≤ 5 m).
    pub fn point(&self, s: f64) -> [f64; 2] {
        let x = (s / self.length).clamp(0.0, 1.0) * SAMPLES as f64;
        let i = (x.floor() as usize).min(SAMPLES - 1);
        let f = x - i as f64;
        let (a, b) = (self.table[i], self.table[i + 1]);
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }

    /// The arc length of the path's point nearest to `p` (on the table's chords).
    pub fn project(&self, p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        let step = self.length / SAMPLES as f64;
        for i in 1..=SAMPLES {
            let (a, b) = (self.table[i - 1], self.table[i]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len2 = ex * ex + ey * ey;
            let f = if len2 > 0.0 {
                (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let dist = (a[0] + f * ex - p[0]).hypot(a[1] + f * ey - p[1]);
            if dist < best.0 {
                best = (dist, ((i - 1) as f64 + f) * step);
            }
        }
        best.1
    }
}

/// max |θ'(u)| / L over 200 samples.
fn peak_curvature(c: &[f64; 3], length: f64) -> f64 {
    (0..=200)
        .map(|i| turn_rate(c, i as f64 / 200.0).abs())
        .fold(0.0, f64::max)
        / length
}

#[cfg(test)]
mod tests {
    use super::*;

    fn end_heading(p: &QuarticPath) -> f64 {
        p.heading(p.length())
    }

    #[test]
    fn a_goal_straight_ahead_is_the_straight_segment() {
        let p = QuarticPath::solve([0.0, 0.0], 0.0, [2.0, 0.0], 0.0).expect("solved");
        assert!((p.length() - 2.0).abs() < 1e-9, "{}", p.length());
        assert!(p.peak_curvature() < 1e-9);
        let q = p.point(0.7);
        assert!((q[0] - 0.7).abs() < 1e-9 && q[1].abs() < 1e-9, "{q:?}");
    }

    #[test]
    fn endpoints_headings_and_zero_end_curvatures_match() {
        let cases = [
            ([0.0, 0.0], 0.0, [2.0, 0.5], 0.0),
            ([1.0, -1.0], -1.57, [2.5, 0.2], -0.52),
            ([0.0, 0.0], 0.3, [1.0, 1.2], 1.2),
            ([0.0, 0.0], 0.0, [3.0, -0.8], 0.4),
        ];
        for (p0, th0, g, thg) in cases {
            let p = QuarticPath::solve(p0, th0, g, thg).expect("solved");
            let end = p.point(p.length());
            assert!((end[0] - g[0]).hypot(end[1] - g[1]) < 1e-6, "{end:?}");
            // the table's last chord integrates to the goal too (the pin moves it
            // by no more than the solve's tolerance)
            let before = p.point(p.length() * (SAMPLES - 1) as f64 / SAMPLES as f64);
            let chord = (g[0] - before[0]).hypot(g[1] - before[1]);
            assert!(
                (chord - p.length() / SAMPLES as f64).abs() < 1e-4,
                "{chord}"
            );
            assert!((p.heading(0.0) - th0).abs() < 1e-12);
            assert!((end_heading(&p) - thg).abs() < 1e-9);
            assert!(p.curvature(0.0).abs() < 1e-12 && p.curvature(p.length()).abs() < 1e-9);
            assert!(p.point(0.0) == p0);
        }
    }

    #[test]
    fn the_curvature_is_continuous_and_agrees_with_the_heading() {
        let p = QuarticPath::solve([0.0, 0.0], 0.0, [2.0, 0.6], -0.3).expect("solved");
        let n = 400;
        let h = p.length() / n as f64;
        let mut prev = p.curvature(0.0);
        for i in 1..n {
            let s = i as f64 * h;
            let k = p.curvature(s);
            // a quartic's derivative: steps bounded by its slope times h
            assert!((k - prev).abs() < 0.1, "{s}: {k} after {prev}");
            let fd = (p.heading(s + 1e-6) - p.heading(s - 1e-6)) / 2e-6;
            assert!((fd - k).abs() < 1e-6, "{s}: {fd} vs {k}");
            prev = k;
        }
        // the table's points lie along the heading: each chord points along the
        // heading at its middle
        let step = p.length() / SAMPLES as f64;
        for i in 1..=SAMPLES {
            let s = i as f64 * step;
            let (a, b) = (p.point(s - step), p.point(s));
            let chord = (b[1] - a[1]).atan2(b[0] - a[0]);
            let mid = p.heading(s - 0.5 * step);
            assert!((chord - mid).abs() < 2e-3, "{i}: {chord} vs {mid}");
        }
    }

    #[test]
    fn a_goal_beside_the_line_needs_less_peak_curvature_than_the_hermite_start() {
        // the issue's trace: heading −90°, goal 1.5 m away at −30°, goal heading −30°
        let th0 = -std::f64::consts::FRAC_PI_2;
        let thg = -30f64.to_radians();
        let g = [1.5 * thg.cos(), 1.5 * thg.sin()];
        let p = QuarticPath::solve([0.0, 0.0], th0, g, thg).expect("solved");
        assert!(p.curvature(0.0).abs() < 1e-12, "starts straight");
        assert!(p.peak_curvature() < 2.5, "{}", p.peak_curvature());
        assert!(p.length() > 1.5 && p.length() < 2.0, "{}", p.length());
    }

    #[test]
    fn a_projected_point_comes_back() {
        let p = QuarticPath::solve([0.0, 0.0], 0.2, [2.0, 1.0], 0.8).expect("solved");
        for s in [0.0, 0.3, 1.1, p.length()] {
            let q = p.point(s);
            assert!((p.project(q) - s).abs() < 1e-9, "{s}");
        }
    }

    #[test]
    fn mirroring_the_goal_mirrors_the_path() {
        let a = QuarticPath::solve([0.0, 0.0], 0.0, [2.0, 0.7], 0.2).expect("solved");
        let b = QuarticPath::solve([0.0, 0.0], 0.0, [2.0, -0.7], -0.2).expect("solved");
        assert!((a.length() - b.length()).abs() < 1e-9);
        for i in 0..=20 {
            let s = a.length() * i as f64 / 20.0;
            let (qa, qb) = (a.point(s), b.point(s));
            assert!((qa[0] - qb[0]).abs() < 1e-9 && (qa[1] + qb[1]).abs() < 1e-9);
            assert!((a.heading(s) + b.heading(s)).abs() < 1e-9);
        }
    }
}
