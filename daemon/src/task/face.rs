//! Which face to push, and the box re-labelled so that face is its −x face.
//!
//! The rectangle's faces (`Footprint::rectangle` order): 0 normal −y, 1 normal +x,
//! 2 normal +y, 3 normal −x (the paper's pushed face). Pushing face f moves the box
//! along −n_f; the re-labelled box has heading θ_o + δ_f with δ = (π/2, π, −π/2, 0),
//! and depth and width swapped for faces 0 and 2 (`orientation` 1).

use std::f64::consts::{FRAC_PI_2, PI};

use basepush_dynamics::wrap_angle;

use super::approach::BoxView;

/// One face of the box and its re-labelling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face(pub usize);

impl Face {
    /// The paper's face (−x).
    pub const PAPER: Face = Face(3);

    /// Heading offset δ_f of the re-labelled box, rad.
    pub fn heading_offset(self) -> f64 {
        match self.0 {
            0 => FRAC_PI_2,
            1 => PI,
            2 => -FRAC_PI_2,
            _ => 0.0,
        }
    }

    /// 0: depth and width as given; 1: swapped.
    pub fn orientation(self) -> usize {
        if self.0.is_multiple_of(2) { 1 } else { 0 }
    }

    /// (depth, width) of the re-labelled box.
    pub fn dims(self, depth: f64, width: f64) -> (f64, f64) {
        if self.orientation() == 1 {
            (width, depth)
        } else {
            (depth, width)
        }
    }

    /// The re-labelled heading of a box at heading `theta`.
    pub fn heading(self, theta: f64) -> f64 {
        theta + self.heading_offset()
    }

    /// The box at `pose` (x, y, θ) of `depth` × `width` re-labelled so this face is its
    /// −x face, to be touched at `offset` along it.
    pub fn view(self, pose: [f64; 3], depth: f64, width: f64, offset: f64) -> BoxView {
        let (depth, width) = self.dims(depth, width);
        BoxView {
            pose: [pose[0], pose[1], self.heading(pose[2])],
            depth,
            width,
            offset,
        }
    }
}

/// Picks the face whose push best serves moving the box at `pose` to `goal`.
///
/// The box moves roughly along its re-labelled heading and ends up heading along its
/// path, so a face is good when its push direction points at the goal (ψ, the bearing
/// of the goal) and the goal's re-labelled heading agrees with ψ; close to the goal
/// (d < 0.5 m) the heading change itself counts more. Ties go to the lower index.
pub fn choose_face(pose: [f64; 3], goal: [f64; 3]) -> Face {
    let dx = goal[0] - pose[0];
    let dy = goal[1] - pose[1];
    let d = dx.hypot(dy);
    let psi = dy.atan2(dx);
    let w = (d / 0.5).clamp(0.0, 1.0);
    let mut best = Face::PAPER;
    let mut best_score = f64::INFINITY;
    for f in [3, 0, 1, 2] {
        let face = Face(f);
        let th = face.heading(pose[2]);
        let thg = face.heading(goal[2]);
        let score = w * (wrap_angle(psi - th).abs() + wrap_angle(thg - psi).abs())
            + (1.0 - w) * wrap_angle(thg - th).abs();
        if score < best_score - 1e-9 {
            best = face;
            best_score = score;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_ahead_pushes_the_paper_face() {
        assert_eq!(choose_face([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]), Face(3));
    }

    #[test]
    fn each_direction_picks_the_face_behind_it() {
        // goal straight along +y of a box at heading 0: push face 0 (normal −y)
        assert_eq!(choose_face([0.0, 0.0, 0.0], [0.0, 2.0, 0.0]), Face(0));
        assert_eq!(choose_face([0.0, 0.0, 0.0], [0.0, -2.0, 0.0]), Face(2));
        assert_eq!(choose_face([0.0, 0.0, 0.0], [-2.0, 0.0, 0.0]), Face(1));
        // rotated box: the same goal in its frame
        let th: f64 = 0.8;
        let g = [2.0 * th.cos(), 2.0 * th.sin(), th];
        assert_eq!(choose_face([0.0, 0.0, th], g), Face(3));
    }

    #[test]
    fn relabelling_swaps_dimensions_for_the_side_faces() {
        assert_eq!(Face(0).dims(0.5, 0.7), (0.7, 0.5));
        assert_eq!(Face(1).dims(0.5, 0.7), (0.5, 0.7));
        assert_eq!(Face(2).orientation(), 1);
        assert!((Face(1).heading(0.1) - (0.1 + PI)).abs() < 1e-15);
    }
}
