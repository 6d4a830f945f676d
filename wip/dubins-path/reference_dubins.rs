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
//! The shortest forward path of curvature ≤ 1/`path_radius` ([`super::dubins`]) from
//! the box's pose at the push's start to the point `path_tail` before the goal on the
//! goal's approach line, heading along it, then straight to the goal: the box ends
//! its push on a straight, where a small lateral error is still corrected by a
//! gentle S. The path stays put over the push (the controller passes where it began),
//! so that an error the box picks up is one the cost sees and corrects; every cycle
//! the box's progress s₀ is its projection on the path (on [`SAMPLES`] chords).
//! Its heading is continuous from the start's (not wrapped).
//!
//! # The speed profile
//!
//! Node k (time k·dt) is at arc length s_k with s₀ = 0 and
//!
//! ```text
//!  v_k = min(v_{k−1} + a dt, v_ref, √(2 a (L − s_{k−1}))),   s_k = min(s_{k−1} + v_k dt, L)
//! ```
//!
//! from s₀ and v₀ the box's speed along its heading (a = `path_accel`, v_ref =
//! min(`path_speed`, `v_push_max`), L the path's length): it speeds up from the box's speed, cruises, and
//! slows down to rest at the goal. Every node's reference is the goal itself when the
//! box is within `d_stop` of it or of the path's end, when the goal is not ahead of the
//! push's start (an overshoot: the task logic re-approaches), or when the path would
//! be a detour (longer than the straight distance plus half a turn, π R: a short push
//! near the goal that the turning radius would send round a loop).

use super::dubins::Path;
use super::linearisation::State;
use super::ocp::{MpcConfig, Target, ix};

/// Chords of the path's projection table.
pub const SAMPLES: usize = 128;

/// The references of one solve: a pose per node, and the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct References {
    /// Pose reference of nodes 0 … N (the cost does not use node 0's).
    pub nodes: Vec<Target>,
    /// The goal, heading unwrapped to within ±π of the box's (for v_min's fade and its
    /// overshoot test).
    pub goal: Target,
}

impl References {
    /// References for horizon `n`, all at the origin (filled by [`References::fill`]).
    pub fn new(n: usize) -> Self {
        Self {
            nodes: vec![Target::default(); n + 1],
            goal: Target::default(),
        }
    }

    /// Every node at `target` (tests and benchmarks that pose a fixed QP).
    pub fn constant(n: usize, target: Target) -> Self {
        Self {
            nodes: vec![target; n + 1],
            goal: target,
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
        static REPLAN: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        let start = if *REPLAN.get_or_init(|| std::env::var("REPLAN").is_ok()) { None } else { start };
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
        let (sg, cg) = goal.theta.sin_cos();
        let tail = cfg.path_tail.min(0.5 * ahead);
        let pre_goal = [goal.x - tail * cg, goal.y - tail * sg, goal.theta];
        let Some(path) = Path::shortest([start[0], start[1], th_start], pre_goal, cfg.path_radius)
            .map(|p| p.with_tail(tail))
        else {
            self.nodes.fill(*goal);
            return;
        };
        let length = path.length();
        let mut s = project(&path, p);
        let detour = length > d_start + std::f64::consts::PI * cfg.path_radius;
        if detour || length - s <= cfg.d_stop {
            self.nodes.fill(*goal);
            return;
        }
        let a = cfg.path_accel;
        let (sn, cn) = th.sin_cos();
        let cruise = cfg.path_speed.min(cfg.v_push_max);
        let mut v = (x0[ix::VXO] * cn + x0[ix::VYO] * sn).clamp(0.0, cruise);
        for (k, node) in self.nodes.iter_mut().enumerate() {
            if k > 0 {
                let brake = (2.0 * a * (length - s).max(0.0)).sqrt();
                v = (v + a * dt).min(cruise).min(brake);
                s = (s + v * dt).min(length);
            }
            let q = path.at(s);
            *node = Target {
                x: q[0],
                y: q[1],
                theta: q[2],
            };
        }
    }
}

/// The arc length of the point of `path` nearest to `p`, on [`SAMPLES`] chords.
fn project(path: &Path, p: [f64; 2]) -> f64 {
    let length = path.length();
    let mut best = (f64::INFINITY, 0.0);
    let mut a = path.at(0.0);
    for i in 1..=SAMPLES {
        let (s0, s1) = (
            length * (i - 1) as f64 / SAMPLES as f64,
            length * i as f64 / SAMPLES as f64,
        );
        let b = path.at(s1);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len2 = ex * ex + ey * ey;
        let f = if len2 > 0.0 {
            (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let dist = (a[0] + f * ex - p[0]).hypot(a[1] + f * ey - p[1]);
        if dist < best.0 {
            best = (dist, s0 + f * (s1 - s0));
        }
        a = b;
    }
    best.1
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
            assert!(vk <= prev + cfg.path_accel * 0.1 + 1e-9, "{k}: {vk} after {prev}");
            prev = vk;
        }
        // from rest: the first step covers a dt² (it speeds up at path_accel)
        assert!((r.nodes[1].x - cfg.path_accel * 0.01).abs() < 1e-9);
        assert!((r.nodes[60].x - 1.0).abs() < 1e-6, "ends at the goal");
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
        assert!((end.x - 2.0).abs() < 1e-6 && (end.y - 0.5).abs() < 1e-6, "{end:?}");
        assert!(end.theta.abs() < 1e-9, "arrives with the goal's heading");
        // the last path_tail metres are straight along the goal's heading
        let straight = r.nodes.iter().filter(|n| n.x >= 2.0 - cfg.path_tail + 1e-9);
        for n in straight {
            assert!(n.theta.abs() < 1e-9 && (n.y - 0.5).abs() < 1e-9, "{n:?}");
        }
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
        let path = Path::shortest(
            [0.0; 3],
            [2.0 - cfg.path_tail, 0.5, 0.0],
            cfg.path_radius,
        )
        .expect("a path")
        .with_tail(cfg.path_tail);
        for n in &r.nodes {
            let s = project(&path, [n.x, n.y]);
            let q = path.at(s);
            assert!((q[0] - n.x).hypot(q[1] - n.y) < 1e-3, "{n:?} is on the path");
        }
        let s_box = project(&path, [off[ix::XO], off[ix::YO]]);
        let s_mid = project(&path, [mid.x, mid.y]);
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
    fn a_goal_behind_reached_or_round_a_loop_holds_every_node_at_the_goal() {
        let cfg = MpcConfig::default();
        let mut r = References::new(30);
        let goal = Target {
            x: -0.5,
            y: 0.1,
            theta: 0.1,
        };
        r.fill(&cfg, &goal, None, &box_state(0.0, 0.0, 0.0, 0.2), 0.1);
        assert!(r.nodes.iter().all(|n| *n == goal), "behind");
        let near = Target { x: 0.01, ..goal };
        r.fill(&cfg, &near, None, &box_state(0.0, 0.0, 0.0, 0.0), 0.1);
        assert!(r.nodes.iter().all(|n| *n == near), "reached");
        // 10 cm ahead and 5 cm aside: a radius of 0.8 m would go round a loop
        let aside = Target {
            x: 0.1,
            y: 0.05,
            theta: 0.0,
        };
        r.fill(&cfg, &aside, None, &box_state(0.0, 0.0, 0.0, 0.0), 0.1);
        assert!(r.nodes.iter().all(|n| *n == aside), "detour");
    }
}
