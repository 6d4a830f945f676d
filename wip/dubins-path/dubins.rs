//! Shortest forward paths of bounded curvature (Dubins paths): the box's path to the
//! goal.
//!
//! A box pushed through a frictionless contact moves like a unicycle that only drives
//! forwards: it slides along its (re-labelled) heading and turns by the contact's
//! offset, with a curvature bounded by how far the contact can sit off the face's
//! centre. Between two poses the shortest such path of curvature ≤ 1/R is one of six
//! words of arcs (L left, R right) of radius R and straight segments (S): LSL, RSR,
//! LSR, RSL, RLR, LRL (Dubins 1957). With the goal translated to the start's frame,
//! scaled by 1/R, d the distance and α, β the start's and end's headings relative to
//! the line between them, each word has closed-form segment lengths (t, p, q) in units
//! of R (Shkel & Lumelsky 2001; the formulas as in LaValle, *Planning Algorithms*,
//! §15.3.1); the shortest feasible word is the path.

use std::f64::consts::TAU;

/// The direction of one segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// Arc to the left (curvature +1/R).
    Left,
    /// Straight.
    Straight,
    /// Arc to the right (curvature −1/R).
    Right,
}

/// A path of up to four segments from `start`: three of a Dubins word and an optional
/// straight tail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Path {
    /// Start pose [x, y, θ].
    pub start: [f64; 3],
    /// Turning radius, m.
    pub radius: f64,
    /// The segments' directions.
    pub turns: [Turn; 4],
    /// The segments' lengths, m.
    pub lengths: [f64; 4],
}

fn modulo(a: f64) -> f64 {
    a.rem_euclid(TAU)
}

/// The six words' segment lengths (units of R) for normalised d, α, β; `None` where a
/// word does not exist.
fn words(d: f64, a: f64, b: f64) -> [([Turn; 3], Option<[f64; 3]>); 6] {
    use Turn::{Left as L, Right as R, Straight as S};
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let cab = (a - b).cos();
    let lsl = {
        let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb);
        (p2 >= 0.0).then(|| {
            let tmp = (cb - ca).atan2(d + sa - sb);
            [modulo(-a + tmp), p2.sqrt(), modulo(b - tmp)]
        })
    };
    let rsr = {
        let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa);
        (p2 >= 0.0).then(|| {
            let tmp = (ca - cb).atan2(d - sa + sb);
            [modulo(a - tmp), p2.sqrt(), modulo(-b + tmp)]
        })
    };
    let lsr = {
        let p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb);
        (p2 >= 0.0).then(|| {
            let p = p2.sqrt();
            let tmp = (-ca - cb).atan2(d + sa + sb) - (-2.0f64).atan2(p);
            [modulo(-a + tmp), p, modulo(-modulo(b) + tmp)]
        })
    };
    let rsl = {
        let p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb);
        (p2 >= 0.0).then(|| {
            let p = p2.sqrt();
            let tmp = (ca + cb).atan2(d - sa - sb) - 2.0f64.atan2(p);
            [modulo(a - tmp), p, modulo(b - tmp)]
        })
    };
    let rlr = {
        let tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0;
        (tmp.abs() <= 1.0).then(|| {
            let p = modulo(TAU - tmp.acos());
            let t = modulo(a - (ca - cb).atan2(d - sa + sb) + p / 2.0);
            [t, p, modulo(a - b - t + p)]
        })
    };
    let lrl = {
        let tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0;
        (tmp.abs() <= 1.0).then(|| {
            let p = modulo(TAU - tmp.acos());
            let t = modulo(-a + (-ca + cb).atan2(d + sa - sb) + p / 2.0);
            [t, p, modulo(b - a - t + p)]
        })
    };
    [
        ([L, S, L], lsl),
        ([R, S, R], rsr),
        ([L, S, R], lsr),
        ([R, S, L], rsl),
        ([R, L, R], rlr),
        ([L, R, L], lrl),
    ]
}

impl Path {
    /// The shortest Dubins path of radius `radius` from `start` to `end` (poses
    /// [x, y, θ]); `None` only for a non-finite input or radius ≤ 0.
    pub fn shortest(start: [f64; 3], end: [f64; 3], radius: f64) -> Option<Self> {
        if !(radius > 0.0 && start.iter().chain(&end).all(|v| v.is_finite())) {
            return None;
        }
        let dx = end[0] - start[0];
        let dy = end[1] - start[1];
        let d = dx.hypot(dy) / radius;
        let phi = if d > 0.0 { dy.atan2(dx) } else { 0.0 };
        let a = modulo(start[2] - phi);
        let b = modulo(end[2] - phi);
        let mut best: Option<([Turn; 3], [f64; 3])> = None;
        for (turns, lengths) in words(d, a, b) {
            let Some(l) = lengths else { continue };
            let total: f64 = l.iter().sum();
            if best.is_none_or(|(_, b)| total < b.iter().sum::<f64>()) {
                best = Some((turns, l));
            }
        }
        let (turns, l) = best?;
        Some(Self {
            start,
            radius,
            turns: [turns[0], turns[1], turns[2], Turn::Straight],
            lengths: [l[0] * radius, l[1] * radius, l[2] * radius, 0.0],
        })
    }

    /// The path with a straight tail of `length` appended.
    pub fn with_tail(mut self, length: f64) -> Self {
        self.lengths[3] = length.max(0.0);
        self
    }

    /// Total length, m.
    pub fn length(&self) -> f64 {
        self.lengths.iter().sum()
    }

    /// The pose [x, y, θ] at arc length `s` (clamped to [0, length]); θ is continuous
    /// from the start's heading (not wrapped).
    pub fn at(&self, s: f64) -> [f64; 3] {
        let mut rest = s.clamp(0.0, self.length());
        let mut q = self.start;
        for (turn, &len) in self.turns.iter().zip(&self.lengths) {
            let l = rest.min(len);
            q = advance(q, *turn, l, self.radius);
            rest -= l;
            if rest <= 0.0 {
                break;
            }
        }
        q
    }
}

/// The pose after `l` metres of segment `turn` of radius `r` from `q`.
fn advance(q: [f64; 3], turn: Turn, l: f64, r: f64) -> [f64; 3] {
    let [x, y, th] = q;
    match turn {
        Turn::Straight => [x + l * th.cos(), y + l * th.sin(), th],
        Turn::Left => {
            let t = l / r;
            [
                x + r * ((th + t).sin() - th.sin()),
                y + r * (th.cos() - (th + t).cos()),
                th + t,
            ]
        }
        Turn::Right => {
            let t = l / r;
            [
                x + r * (th.sin() - (th - t).sin()),
                y + r * ((th - t).cos() - th.cos()),
                th - t,
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_dynamics::wrap_angle;

    fn assert_reaches(start: [f64; 3], end: [f64; 3], r: f64) -> Path {
        let p = Path::shortest(start, end, r).expect("a path");
        let q = p.at(p.length());
        let e = (q[0] - end[0]).hypot(q[1] - end[1]);
        assert!(e < 1e-9, "{start:?} -> {end:?}: ends at {q:?} ({e})");
        assert!(wrap_angle(q[2] - end[2]).abs() < 1e-9, "{q:?} vs {end:?}");
        p
    }

    #[test]
    fn a_pose_straight_ahead_is_a_straight_line() {
        let p = assert_reaches([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.5);
        assert!((p.length() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn every_word_reaches_its_end_pose() {
        // a grid of end poses around the start, near (CCC words) and far (CSC)
        let mut lengths = 0.0;
        for i in 0..12 {
            for j in 0..8 {
                for k in 0..8 {
                    let r = 0.2 + 0.3 * i as f64;
                    let a = j as f64 * TAU / 8.0 + 0.1;
                    let end = [r * a.cos(), r * a.sin(), k as f64 * TAU / 8.0 - 0.3];
                    lengths += assert_reaches([0.0, 0.0, 0.0], end, 0.6).length();
                }
            }
        }
        assert!(lengths.is_finite());
    }

    #[test]
    fn no_path_is_shorter_than_the_straight_line_and_a_u_turn_costs_a_half_circle() {
        let r = 0.5;
        for end in [[1.0, 0.4, 0.5], [-1.0, 2.0, 2.0], [0.3, -0.2, -2.5]] {
            let p = assert_reaches([0.0, 0.0, 0.0], end, r);
            assert!(p.length() >= end[0].hypot(end[1]) - 1e-12);
        }
        // turning back onto a parallel lane 2R to the left: a half circle
        let p = assert_reaches([0.0, 0.0, 0.0], [0.0, 2.0 * r, std::f64::consts::PI], r);
        assert!((p.length() - std::f64::consts::PI * r).abs() < 1e-9);
    }

    #[test]
    fn the_path_commutes_with_rigid_motions_and_mirrors() {
        let r = 0.7;
        let end = [1.5, 0.6, -0.4];
        let p = assert_reaches([0.0, 0.0, 0.0], end, r);
        let (dx, dy, rot) = (0.4, -1.1, 2.2_f64);
        let (s, c) = rot.sin_cos();
        let mv = |q: [f64; 3]| [dx + c * q[0] - s * q[1], dy + s * q[0] + c * q[1], q[2] + rot];
        let m = assert_reaches(mv([0.0, 0.0, 0.0]), mv(end), r);
        assert!((p.length() - m.length()).abs() < 1e-9);
        for i in 0..=20 {
            let s = p.length() * i as f64 / 20.0;
            let (a, b) = (mv(p.at(s)), m.at(s));
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9 && (a[2] - b[2]).abs() < 1e-9);
        }
        let mirrored = assert_reaches([0.0, 0.0, 0.0], [end[0], -end[1], -end[2]], r);
        assert!((p.length() - mirrored.length()).abs() < 1e-9);
    }

    #[test]
    fn bad_input_gives_no_path() {
        assert!(Path::shortest([0.0; 3], [1.0, 0.0, 0.0], 0.0).is_none());
        assert!(Path::shortest([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0).is_none());
    }

    #[test]
    fn a_tail_extends_the_path_straight() {
        let p = Path::shortest([0.0; 3], [1.0, 1.0, 0.0], 0.5)
            .expect("a path")
            .with_tail(0.3);
        let (a, b) = (p.at(p.length() - 0.3), p.at(p.length()));
        assert!((b[0] - a[0] - 0.3).abs() < 1e-9 && (b[1] - a[1]).abs() < 1e-9);
    }
}
