//! The cost's pose references along the horizon: a path for the box from where it is
//! to the goal, and a speed profile along it.
//!
//! # Why a path
//!
//! Pushed through a frictionless contact, the box moves like a unicycle: the push
//! force lies along the face normal, so the box slides along its (re-labelled)
//! heading and turns by the contact's offset y_c. It cannot move sideways. A reference
//! that is one point for the whole horizon (the goal, or a carrot on the goal's
//! approach line) with the goal's heading weighted at every node asks the box to head
//! along the goal's heading *now*: a box that starts beside the goal's line is then
//! pushed parallel to it and passes beside the goal, and the push ends in the
//! no-progress rule with the heading right and the position wrong (issue 14: three
//! pushes per task). A path whose tangent is the reference heading lets the heading
//! leave the goal's where the path turns towards it.
//!
//! # The path
//!
//! A cubic Hermite curve from the box's position p₀ with its heading e₀ at the push's
//! start to the goal g with the goal's heading e₁, both tangents of length c·d
//! (d = |g − p₀|, c = `path_tangent`):
//!
//! ```text
//!  P(t) = h₀₀(t) p₀ + h₁₀(t) c d e₀ + h₀₁(t) g + h₁₁(t) c d e₁,   t ∈ [0, 1]
//!  h₀₀ = 2t³ − 3t² + 1, h₁₀ = t³ − 2t² + t, h₀₁ = −2t³ + 3t², h₁₁ = t³ − t²
//! ```
//!
//! Its heading is the tangent's angle, unwrapped continuously from the start's; at
//! t = 1 it is the goal's. A goal on the start's line gives the straight segment; one
//! beside it a gentle S whose curvature falls with the distance. The path stays put
//! over the push (the controller passes where it began): an error the box picks up is
//! then one the cost sees and corrects, where a path re-planned from the box every
//! cycle would absorb it (measured: that ends first pushes further from the goal).
//! Every cycle the box's progress s₀ is its projection on the path; arc length is
//! tabulated on [`SAMPLES`] chords.
//!
//! # The speed profile
//!
//! Node k (time k·dt) is at arc length s_k with s₀ = 0 and
//!
//! ```text
//!  v_k = min(v_{k−1} + a dt, v_cap(s_{k−1}), √(2 a (L − s_{k−1}))),   s_k = min(s_{k−1} + v_k dt, L)
//! ```
//!
//! from s₀ and v₀ the box's speed along its heading (a = `path_accel`, L the path's
//! length): it speeds up from the box's speed, cruises, and slows down to rest at the
//! goal. The cap follows the path's curvature κ(s), so that the box is never asked
//! to turn faster than ω_t = `path_turn_rate`:
//!
//! ```text
//!  v_cap(s) = min over s' ≥ s of √(c(s')² + 2 a (s' − s)),
//!  c(s) = min(v_ref, max(ω_t / |κ(s)|, v_floor))
//! ```
//!
//! (v_ref = min(`path_speed`, `v_push_max`), v_floor = `path_min_speed`: a short path
//! near the goal is a tight S whose bend limit alone would crawl; evaluated at the [`SAMPLES`] + 1 table
//! points by a backward pass, the smaller of a chord's two ends in between): it brakes
//! at `a` before a bend instead of in it. Every node's reference is the goal itself when the
//! box is within `d_stop` of it or of the path's end, when the goal is not ahead of the
//! push's start (an overshoot: the task logic re-approaches).

use super::linearisation::State;
use super::ocp::{MpcConfig, Target, ix};

/// Chords of the path's projection table.
pub const SAMPLES: usize = 64;

/// The references of one solve: a pose per node, and the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct References {
    /// Pose reference of nodes 0 … N (the cost does not use node 0's).
    pub nodes: Vec<Target>,
    /// The goal, heading unwrapped to within ±π of the box's (for v_min's fade and its
    /// overshoot test).
    pub goal: Target,
    /// The contact coordinate the `w_yc` term pulls y_c towards, m (0: the centre).
    pub yc: f64,
}

impl References {
    /// References for horizon `n`, all at the origin (filled by [`References::fill`]).
    pub fn new(n: usize) -> Self {
        Self {
            nodes: vec![Target::default(); n + 1],
            goal: Target::default(),
            yc: 0.0,
        }
    }

    /// Every node at `target` (tests and benchmarks that pose a fixed QP).
    pub fn constant(n: usize, target: Target) -> Self {
        Self {
            nodes: vec![target; n + 1],
            goal: target,
            yc: 0.0,
        }
    }

    /// Node k's reference.
    pub fn at(&self, k: usize) -> &Target {
        &self.nodes[k]
    }

    /// Fills the references for the box of state `x0` and `goal` (heading already
    /// unwrapped near the box's), nodes `dt` apart, on the path from `start` (the
    /// box's pose when the push began; `None`: x0's box pose), module docs. Does not
    /// allocate.
    pub fn fill(
        &mut self,
        cfg: &MpcConfig,
        goal: &Target,
        start: Option<[f64; 3]>,
        x0: &State,
        dt: f64,
    ) {
        self.goal = *goal;
        let p = [x0[ix::XO], x0[ix::YO]];
        let th = x0[ix::TO];
        let start = start.unwrap_or([p[0], p[1], th]);
        let (ss, cs) = start[2].sin_cos();
        let d_start = (goal.x - start[0]).hypot(goal.y - start[1]);
        let ahead = (goal.x - start[0]) * cs + (goal.y - start[1]) * ss;
        let d = (goal.x - p[0]).hypot(goal.y - p[1]);
        if d <= cfg.d_stop || ahead <= 0.0 {
            self.nodes.fill(*goal);
            return;
        }
        // the start's heading unwrapped near the box's: the path's headings then are
        let th_start = th + basepush_dynamics::wrap_angle(start[2] - th);
        let path = Hermite::new(
            [start[0], start[1]],
            th_start,
            goal,
            cfg.path_tangent * d_start,
        );
        let table = path.arc_lengths();
        let length = table[SAMPLES];
        let mut s = path.project(&table, p);
        if length - s <= cfg.d_stop {
            self.nodes.fill(*goal);
            return;
        }
        let a = cfg.path_accel;
        let (sn, cn) = th.sin_cos();
        let cruise = cfg.path_speed.min(cfg.v_push_max);
        let caps = path.speed_caps(&table, cruise, cfg.path_turn_rate, cfg.path_min_speed, a);
        let mut v = (x0[ix::VXO] * cn + x0[ix::VYO] * sn).clamp(0.0, cruise);
        let mut heading = th_start;
        for (k, node) in self.nodes.iter_mut().enumerate() {
            if k > 0 {
                let brake = (2.0 * a * (length - s).max(0.0)).sqrt();
                v = (v + a * dt).min(brake).min(cap_at(&table, &caps, s));
                s = (s + v * dt).min(length);
            }
            let t = path.parameter_at(&table, s);
            let (q, tangent) = path.at(t);
            // continuous unwrap: the path's heading follows its tangent
            heading += basepush_dynamics::wrap_angle(tangent - heading);
            *node = Target {
                x: q[0],
                y: q[1],
                theta: heading,
            };
        }
    }
}

/// The cubic Hermite curve of the module docs.
#[derive(Debug, Clone, Copy)]
struct Hermite {
    p0: [f64; 2],
    m0: [f64; 2],
    p1: [f64; 2],
    m1: [f64; 2],
}

impl Hermite {
    fn new(p0: [f64; 2], th0: f64, goal: &Target, tangent: f64) -> Self {
        let (s0, c0) = th0.sin_cos();
        let (s1, c1) = goal.theta.sin_cos();
        Self {
            p0,
            m0: [tangent * c0, tangent * s0],
            p1: [goal.x, goal.y],
            m1: [tangent * c1, tangent * s1],
        }
    }

    /// h₀₀ p₀ + h₁₀ m₀ + h₀₁ p₁ + h₁₁ m₁ for the basis weights `w` (or their
    /// derivatives).
    fn combine(&self, w: [f64; 4]) -> [f64; 2] {
        let mut p = [0.0; 2];
        for (i, v) in p.iter_mut().enumerate() {
            *v = w[0] * self.p0[i] + w[1] * self.m0[i] + w[2] * self.p1[i] + w[3] * self.m1[i];
        }
        p
    }

    /// The point at t and the tangent's angle there.
    fn at(&self, t: f64) -> ([f64; 2], f64) {
        let dp = self.derivative(t);
        (self.point(t), dp[1].atan2(dp[0]))
    }

    /// P(t).
    fn point(&self, t: f64) -> [f64; 2] {
        let (t2, t3) = (t * t, t * t * t);
        self.combine([
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ])
    }

    /// The curve parameter at arc length `s` (on the chords of `table`): within its
    /// chord, the t at which the curve's distance from the chord's start is `s` less
    /// the chord's start (three Newton steps from the linear guess), so that a curve
    /// whose parameter speed varies (tangents longer than the distance) is still
    /// walked at the arc length asked for.
    fn parameter_at(&self, table: &[f64; SAMPLES + 1], s: f64) -> f64 {
        let i = chord_of(table, s);
        let (l0, l1) = (table[i - 1], table[i]);
        let n = SAMPLES as f64;
        let (t0, t1) = ((i - 1) as f64 / n, i as f64 / n);
        // (a NaN table, from a NaN state, must not reach clamp's bounds: it panics on
        // them; NaN then flows on to the solve, which rejects it)
        if l1 <= l0 || l1.is_nan() || l0.is_nan() {
            return t0;
        }
        let r = (s - l0).clamp(0.0, l1 - l0);
        let a = self.point(t0);
        let mut t = t0 + (t1 - t0) * r / (l1 - l0);
        for _ in 0..3 {
            let p = self.point(t);
            let v = self.derivative(t);
            let (dx, dy) = (p[0] - a[0], p[1] - a[1]);
            let dist = dx.hypot(dy);
            let slope = if dist > 1e-12 {
                (dx * v[0] + dy * v[1]) / dist
            } else {
                v[0].hypot(v[1])
            };
            if slope <= 1e-12 {
                break;
            }
            t = (t - (dist - r) / slope).clamp(t0, t1);
        }
        t
    }

    /// P′(t).
    fn derivative(&self, t: f64) -> [f64; 2] {
        let t2 = t * t;
        self.combine([
            6.0 * t2 - 6.0 * t,
            3.0 * t2 - 4.0 * t + 1.0,
            -6.0 * t2 + 6.0 * t,
            3.0 * t2 - 2.0 * t,
        ])
    }

    /// The curvature at t, 1/m: (x′y″ − y′x″) / |P′|³ (0 where P′ vanishes).
    fn curvature(&self, t: f64) -> f64 {
        let dp = self.derivative(t);
        let ddp = self.combine([
            12.0 * t - 6.0,
            6.0 * t - 4.0,
            -12.0 * t + 6.0,
            6.0 * t - 2.0,
        ]);
        let speed = dp[0].hypot(dp[1]);
        if speed < 1e-12 {
            return 0.0;
        }
        (dp[0] * ddp[1] - dp[1] * ddp[0]) / (speed * speed * speed)
    }

    /// The reference's speed cap at the samples t = i / SAMPLES (module docs):
    /// min(`cruise`, max(`turn_rate` / |κ|, `floor`)), lowered so that it brakes at
    /// `accel` ahead of every bend (a backward pass over the chords of `table`).
    fn speed_caps(
        &self,
        table: &[f64; SAMPLES + 1],
        cruise: f64,
        turn_rate: f64,
        floor: f64,
        accel: f64,
    ) -> [f64; SAMPLES + 1] {
        let mut caps = [cruise; SAMPLES + 1];
        let floor = floor.min(cruise);
        for (i, c) in caps.iter_mut().enumerate() {
            let k = self.curvature(i as f64 / SAMPLES as f64).abs();
            if k * cruise > turn_rate {
                *c = (turn_rate / k).max(floor);
            }
        }
        for i in (0..SAMPLES).rev() {
            let ds = table[i + 1] - table[i];
            caps[i] = caps[i].min((caps[i + 1] * caps[i + 1] + 2.0 * accel * ds).sqrt());
        }
        caps
    }

    /// Cumulative chord lengths at t = i / SAMPLES.
    fn arc_lengths(&self) -> [f64; SAMPLES + 1] {
        let mut table = [0.0; SAMPLES + 1];
        let mut prev = self.p0;
        for i in 1..=SAMPLES {
            let p = self.point(i as f64 / SAMPLES as f64);
            table[i] = table[i - 1] + (p[0] - prev[0]).hypot(p[1] - prev[1]);
            prev = p;
        }
        table
    }

    /// The arc length of the path's point nearest to `p` (on the chords of `table`).
    fn project(&self, table: &[f64; SAMPLES + 1], p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        let mut a = self.p0;
        for i in 1..=SAMPLES {
            let b = self.point(i as f64 / SAMPLES as f64);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len2 = ex * ex + ey * ey;
            let f = if len2 > 0.0 {
                (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let dist = (a[0] + f * ex - p[0]).hypot(a[1] + f * ey - p[1]);
            if dist < best.0 {
                best = (dist, table[i - 1] + f * (table[i] - table[i - 1]));
            }
            a = b;
        }
        best.1
    }
}

/// The chord i (1..=SAMPLES, from table point i − 1 to i) that holds arc length `s`.
fn chord_of(table: &[f64; SAMPLES + 1], s: f64) -> usize {
    table.partition_point(|&l| l <= s).clamp(1, SAMPLES)
}

/// The speed cap at arc length `s`: the smaller of its chord's end caps.
fn cap_at(table: &[f64; SAMPLES + 1], caps: &[f64; SAMPLES + 1], s: f64) -> f64 {
    let i = chord_of(table, s);
    caps[i - 1].min(caps[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_state(x: f64, y: f64, th: f64, speed: f64) -> State {
        let mut s = State::zeros();
        s[ix::XO] = x;
        s[ix::YO] = y;
        s[ix::TO] = th;
        s[ix::VXO] = speed * th.cos();
        s[ix::VYO] = speed * th.sin();
        s
    }

    fn speeds(r: &References, dt: f64) -> Vec<f64> {
        r.nodes
            .windows(2)
            .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y) / dt)
            .collect()
    }

    #[test]
    fn a_goal_straight_ahead_gives_a_straight_trapezoid() {
        let cfg = MpcConfig::default();
        let mut r = References::new(60);
        let goal = Target {
            x: 1.0,
            y: 0.0,
            theta: 0.0,
        };
        r.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.0, 0.0), 0.1);
        for (k, n) in r.nodes.iter().enumerate() {
            assert!(n.y.abs() < 1e-12 && n.theta.abs() < 1e-12, "{k}: {n:?}");
        }
        let v = speeds(&r, 0.1);
        let mut prev = 0.0;
        for (k, &vk) in v.iter().enumerate() {
            assert!(vk <= cfg.path_speed + 1e-9, "{k}: {vk}");
            assert!(
                vk <= prev + cfg.path_accel * 0.1 + 1e-9,
                "{k}: {vk} after {prev}"
            );
            prev = vk;
        }
        // from rest: the first step covers a dt² (it speeds up at path_accel)
        assert!((r.nodes[1].x - cfg.path_accel * 0.01).abs() < 1e-9);
        assert!((r.nodes[60].x - 1.0).abs() < 1e-6, "ends at the goal");
    }

    /// The reference's yaw rate (heading change per node over dt): v κ on the path.
    fn yaw_rates(r: &References, dt: f64) -> Vec<f64> {
        r.nodes
            .windows(2)
            .map(|w| (w[1].theta - w[0].theta).abs() / dt)
            .collect()
    }

    #[test]
    fn a_bend_slows_the_reference_to_the_turn_rate_and_a_straight_does_not() {
        // a goal 1 m to the side of a 2 m push: an S whose bends at 0.35 m/s would turn
        // the box faster than 0.25 rad/s
        let goal = Target {
            x: 2.0,
            y: 1.0,
            theta: 0.0,
        };
        let x0 = box_state(0.0, 0.0, 0.0, 0.0);
        let fast = MpcConfig {
            path_turn_rate: 10.0,
            ..MpcConfig::default()
        };
        let capped = MpcConfig::default();
        let (mut rf, mut rc) = (References::new(120), References::new(120));
        rf.fill(&fast, &goal, None, &x0, 0.1);
        rc.fill(&capped, &goal, None, &x0, 0.1);
        let wf = yaw_rates(&rf, 0.1).into_iter().fold(0.0, f64::max);
        let wc = yaw_rates(&rc, 0.1).into_iter().fold(0.0, f64::max);
        assert!(wf > 1.3 * capped.path_turn_rate, "uncapped: {wf}");
        // within the table's resolution (the cap is the smaller of a chord's ends)
        assert!(wc <= 1.1 * capped.path_turn_rate, "capped: {wc}");
        // the capped reference gets there later but still gets there
        let sf: f64 = speeds(&rf, 0.1).iter().sum();
        let sc: f64 = speeds(&rc, 0.1).iter().sum();
        assert!((sf - sc).abs() < 1e-3, "same path length: {sf} {sc}");
        let k_end = |r: &References| {
            r.nodes
                .iter()
                .position(|n| (n.x - 2.0).hypot(n.y - 1.0) < 1e-3)
                .expect("reaches the goal")
        };
        assert!(k_end(&rc) > k_end(&rf));
        // a straight path has no bend: the cap leaves it at the cruise speed
        let mut rs = References::new(60);
        let ahead = Target {
            x: 2.0,
            y: 0.0,
            theta: 0.0,
        };
        rs.fill(&capped, &ahead, None, &x0, 0.1);
        let top = speeds(&rs, 0.1).into_iter().fold(0.0, f64::max);
        assert!((top - capped.path_speed).abs() < 1e-9, "{top}");
    }

    #[test]
    fn a_tight_bend_near_the_goal_keeps_the_reference_at_the_floor_speed() {
        // 0.13 m to go, 3 cm to the side and 9° off (where a first push can leave the
        // box): an S so tight that 0.3 rad/s alone asks for about 2 cm/s
        let goal = Target {
            x: 0.13,
            y: 0.03,
            theta: -0.16,
        };
        let x0 = box_state(0.0, 0.0, 0.0, 0.0);
        let floored = MpcConfig::default();
        let bare = MpcConfig {
            path_min_speed: 0.0,
            ..MpcConfig::default()
        };
        let (mut rf, mut rb) = (References::new(60), References::new(60));
        rf.fill(&floored, &goal, None, &x0, 0.1);
        rb.fill(&bare, &goal, None, &x0, 0.1);
        let (vf, vb) = (speeds(&rf, 0.1), speeds(&rb, 0.1));
        let floor = floored.path_min_speed;
        // after the first step's acceleration and before the braking to the goal
        let mid = |v: &[f64]| {
            v.iter()
                .copied()
                .skip(1)
                .take_while(|&s| s > 1e-3)
                .collect::<Vec<_>>()
        };
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let (mf, mb) = (mid(&vf), mid(&vb));
        assert!(min(&mb) < 0.5 * floor, "bare: {vb:?}");
        // the nodes of the last braking from the floor to rest
        let braking = (floor / floored.path_accel / 0.1).ceil() as usize;
        let cruise_part = &mf[..mf.len().saturating_sub(braking)];
        assert!(
            !cruise_part.is_empty() && min(cruise_part) >= 0.99 * floor,
            "{vf:?}"
        );
        assert!(
            vf.iter().all(|&s| s <= floored.path_speed + 1e-12),
            "{vf:?}"
        );
        let reached = |r: &References| {
            r.nodes
                .iter()
                .position(|n| (n.x - goal.x).hypot(n.y - goal.y) < 1e-3)
        };
        let (kf, kb) = (reached(&rf), reached(&rb));
        assert!(
            kf.is_some() && kb.is_none_or(|kb| kf < Some(kb)),
            "{kf:?} {kb:?}"
        );
    }

    #[test]
    fn a_goal_beside_the_line_turns_the_heading_towards_it_and_back() {
        let cfg = MpcConfig::default();
        let mut r = References::new(80);
        let goal = Target {
            x: 2.0,
            y: 0.5,
            theta: 0.0,
        };
        r.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.0, 0.3), 0.1);
        let peak = r.nodes.iter().map(|n| n.theta).fold(0.0, f64::max);
        assert!(peak > 0.2, "the path heads towards the goal: {peak}");
        let end = r.nodes.last().expect("nodes");
        assert!(
            (end.x - 2.0).abs() < 1e-3 && (end.y - 0.5).abs() < 1e-3,
            "{end:?}"
        );
        assert!(end.theta.abs() < 1e-2, "arrives with the goal's heading");
        // mirror symmetry: the goal on the other side mirrors every node
        let mut m = References::new(80);
        let mirrored = Target { y: -0.5, ..goal };
        m.fill(&cfg, &mirrored, None, &box_state(0.0, 0.0, 0.0, 0.3), 0.1);
        for (a, b) in r.nodes.iter().zip(&m.nodes) {
            assert!((a.x - b.x).abs() < 1e-9 && (a.y + b.y).abs() < 1e-9);
            assert!((a.theta + b.theta).abs() < 1e-9);
        }
    }

    #[test]
    fn a_box_off_the_path_is_projected_onto_it_and_the_path_stays_put() {
        let cfg = MpcConfig::default();
        let goal = Target {
            x: 2.0,
            y: 0.5,
            theta: 0.0,
        };
        let mut fresh = References::new(30);
        fresh.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.0, 0.0), 0.1);
        // the box half a metre along, 5 cm to the right of the path: with the push's
        // start given, the references lie on the first path, ahead of the box
        let mid = fresh.nodes[20];
        let (s, c) = mid.theta.sin_cos();
        let off = box_state(mid.x + 0.05 * s, mid.y - 0.05 * c, mid.theta, 0.0);
        let mut r = References::new(30);
        r.fill(&cfg, &goal, Some([0.0, 0.0, 0.0]), &off, 0.1);
        let path = Hermite::new(
            [0.0; 2],
            0.0,
            &goal,
            cfg.path_tangent * goal.x.hypot(goal.y),
        );
        let table = path.arc_lengths();
        for n in &r.nodes {
            let s = path.project(&table, [n.x, n.y]);
            let (q, _) = path.at(path.parameter_at(&table, s));
            assert!(
                (q[0] - n.x).hypot(q[1] - n.y) < 1e-3,
                "{n:?} is on the path"
            );
        }
        let s_box = path.project(&table, [off[ix::XO], off[ix::YO]]);
        let s_mid = path.project(&table, [mid.x, mid.y]);
        assert!((s_box - s_mid).abs() < 0.01, "{s_box} vs {s_mid}");
    }

    #[test]
    fn the_references_commute_with_a_rigid_motion() {
        let cfg = MpcConfig::default();
        let (dx, dy, rot) = (1.3, -0.7, 2.5_f64);
        let (s, c) = rot.sin_cos();
        let move_xy = |x: f64, y: f64| (dx + c * x - s * y, dy + s * x + c * y);
        let goal = Target {
            x: 1.5,
            y: -0.4,
            theta: -0.3,
        };
        let mut a = References::new(30);
        a.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.2, 0.1), 0.1);
        let (gx, gy) = move_xy(goal.x, goal.y);
        let moved = Target {
            x: gx,
            y: gy,
            theta: goal.theta + rot,
        };
        let mut b = References::new(30);
        b.fill(&cfg, &moved, None, &box_state(dx, dy, 0.2 + rot, 0.1), 0.1);
        for (na, nb) in a.nodes.iter().zip(&b.nodes) {
            let (x, y) = move_xy(na.x, na.y);
            assert!((x - nb.x).abs() < 1e-9 && (y - nb.y).abs() < 1e-9);
            assert!((na.theta + rot - nb.theta).abs() < 1e-9);
        }
    }

    #[test]
    fn a_goal_behind_the_start_or_reached_holds_every_node_at_the_goal() {
        let cfg = MpcConfig::default();
        let mut r = References::new(30);
        let goal = Target {
            x: -0.5,
            y: 0.1,
            theta: 0.1,
        };
        r.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.0, 0.2), 0.1);
        assert!(r.nodes.iter().all(|n| *n == goal), "behind");
        let near = Target {
            x: 0.01,
            y: 0.005,
            theta: 0.1,
        };
        r.fill(&cfg, &near, None, &box_state(0.0, 0.0, 0.0, 0.0), 0.1);
        assert!(r.nodes.iter().all(|n| *n == near), "reached");
        // at the end of the path from where the push began, beside the goal
        let ahead = Target {
            x: 1.0,
            y: 0.0,
            theta: 0.0,
        };
        r.fill(
            &cfg,
            &ahead,
            Some([0.0, 0.0, 0.0]),
            &box_state(1.0, 0.03, 0.0, 0.0),
            0.1,
        );
        assert!(r.nodes.iter().all(|n| *n == ahead), "end of the path");
    }

    #[test]
    fn arc_length_lookup_inverts_the_table() {
        let goal = Target {
            x: 2.0,
            y: 1.0,
            theta: 0.8,
        };
        let h = Hermite::new([0.0, 0.0], 0.0, &goal, 2.2);
        let t = h.arc_lengths();
        for i in 0..=SAMPLES {
            let u = h.parameter_at(&t, t[i]);
            assert!((u - i as f64 / SAMPLES as f64).abs() < 1e-12, "{i}: {u}");
        }
        let line = Hermite::new(
            [0.0, 0.0],
            0.0,
            &Target {
                x: 2.0,
                y: 0.0,
                theta: 0.0,
            },
            2.0,
        );
        assert!((line.arc_lengths()[SAMPLES] - 2.0).abs() < 1e-12);
    }
}
