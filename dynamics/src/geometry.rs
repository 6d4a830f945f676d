//! Footprints, the robot's cylinder and their contact (docs/design.md §3).
//!
//! The box footprint is a convex polygon in the object frame O with its centroid at
//! the origin; [`Footprint::rectangle`] builds the W_o × L_o box of the paper. Contact
//! between the robot's disk and the footprint is found on **any** face or corner.

use thiserror::Error;

/// A 2-vector `[x, y]`.
pub type Vec2 = [f64; 2];

/// Why a footprint could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// Fewer than three vertices.
    #[error("a footprint needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    /// A dimension is not a positive finite number.
    #[error("footprint dimension `{name}` must be positive and finite, got {value}")]
    BadDimension {
        /// Which dimension.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The vertices are not in counter-clockwise order around a convex polygon.
    #[error("vertices must form a convex polygon in counter-clockwise order (vertex {0})")]
    NotConvex(usize),
    /// The centroid is not at the origin of the object frame.
    #[error("the footprint's centroid must be the object-frame origin, it is at ({0}, {1})")]
    NotCentred(f64, f64),
}

/// A feature of the footprint's boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The face from vertex `i` to vertex `i + 1` (mod n).
    Face(usize),
    /// Vertex `i`.
    Corner(usize),
}

/// The closest boundary point of a footprint to a query point, in the object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// The boundary feature the closest point lies on.
    pub feature: Feature,
    /// The closest boundary point.
    pub point: Vec2,
    /// Unit outward normal at that point (for a corner: towards the query point).
    pub normal: Vec2,
    /// Signed distance from the boundary: positive outside, negative inside.
    pub distance: f64,
}

/// A convex footprint in the object frame, centroid at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    vertices: Vec<Vec2>,
    normals: Vec<Vec2>,
    offsets: Vec<f64>,
    area: f64,
}

fn cross(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn sub(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] - b[0], a[1] - b[1]]
}

impl Footprint {
    /// The rectangle of depth `depth` (W_o, along x) and width `width` (L_o, along y).
    /// Vertices start at (−W/2, −L/2) and run counter-clockwise, so face 3 is the
    /// pushed face x = −W_o/2 (see [`Footprint::push_face`]).
    pub fn rectangle(depth: f64, width: f64) -> Result<Self, GeometryError> {
        for (name, value) in [("depth", depth), ("width", width)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeometryError::BadDimension { name, value });
            }
        }
        let (hx, hy) = (depth / 2.0, width / 2.0);
        Self::convex(vec![[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    }

    /// A convex polygon from counter-clockwise vertices whose centroid is the origin.
    pub fn convex(vertices: Vec<Vec2>) -> Result<Self, GeometryError> {
        let n = vertices.len();
        if n < 3 {
            return Err(GeometryError::TooFewVertices(n));
        }
        let mut area2 = 0.0;
        let (mut cx, mut cy) = (0.0, 0.0);
        let mut normals = Vec::with_capacity(n);
        let mut offsets = Vec::with_capacity(n);
        for i in 0..n {
            let a = vertices[i];
            let b = vertices[(i + 1) % n];
            let c = vertices[(i + 2) % n];
            if cross(sub(b, a), sub(c, b)) <= 0.0 {
                return Err(GeometryError::NotConvex((i + 1) % n));
            }
            let e = sub(b, a);
            let len = dot(e, e).sqrt();
            let normal = [e[1] / len, -e[0] / len];
            normals.push(normal);
            offsets.push(dot(normal, a));
            let w = cross(a, b);
            area2 += w;
            cx += (a[0] + b[0]) * w;
            cy += (a[1] + b[1]) * w;
        }
        let area = area2 / 2.0;
        let (cx, cy) = (cx / (3.0 * area2), cy / (3.0 * area2));
        let scale = vertices
            .iter()
            .fold(0.0_f64, |m, v| m.max(v[0].abs()).max(v[1].abs()));
        if cx.abs() > 1e-9 * scale.max(1.0) || cy.abs() > 1e-9 * scale.max(1.0) {
            return Err(GeometryError::NotCentred(cx, cy));
        }
        Ok(Self {
            vertices,
            normals,
            offsets,
            area,
        })
    }

    /// Vertices, counter-clockwise, object frame.
    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices
    }

    /// Unit outward normal of face `i`.
    pub fn normal(&self, face: usize) -> Vec2 {
        self.normals[face]
    }

    /// Offset of face `i`: the face lies on the line `normal · p = offset`.
    pub fn offset(&self, face: usize) -> f64 {
        self.offsets[face]
    }

    /// Number of faces (= vertices).
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Always false: a footprint has at least three vertices.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Area, m².
    pub fn area(&self) -> f64 {
        self.area
    }

    /// The face whose outward normal is closest to −x: the face the paper pushes.
    pub fn push_face(&self) -> usize {
        let mut best = 0;
        for i in 1..self.len() {
            if self.normals[i][0] < self.normals[best][0] {
                best = i;
            }
        }
        best
    }

    /// The face whose outward normal is closest to the object-frame direction `dir`.
    pub fn face_facing(&self, dir: Vec2) -> usize {
        let mut best = 0;
        for i in 1..self.len() {
            if dot(self.normals[i], dir) > dot(self.normals[best], dir) {
                best = i;
            }
        }
        best
    }

    /// Whether the object-frame point `p` lies inside or on the boundary.
    pub fn contains(&self, p: Vec2) -> bool {
        (0..self.len()).all(|i| dot(self.normals[i], p) - self.offsets[i] <= 0.0)
    }

    /// The closest boundary point to the object-frame point `p`.
    pub fn closest(&self, p: Vec2) -> Closest {
        let n = self.len();
        // Inside: the nearest face is the one with the largest (least negative) distance.
        let mut best_face = 0;
        let mut best_d = f64::NEG_INFINITY;
        for i in 0..n {
            let d = dot(self.normals[i], p) - self.offsets[i];
            if d > best_d {
                best_d = d;
                best_face = i;
            }
        }
        if best_d <= 0.0 {
            let nrm = self.normals[best_face];
            return Closest {
                feature: Feature::Face(best_face),
                point: [p[0] - best_d * nrm[0], p[1] - best_d * nrm[1]],
                normal: nrm,
                distance: best_d,
            };
        }
        // Outside: nearest point over all edges (segments).
        let mut best = Closest {
            feature: Feature::Corner(0),
            point: self.vertices[0],
            normal: [1.0, 0.0],
            distance: f64::INFINITY,
        };
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % n];
            let e = sub(b, a);
            let t = dot(sub(p, a), e) / dot(e, e);
            let (feature, q) = if t <= 0.0 {
                (Feature::Corner(i), a)
            } else if t >= 1.0 {
                (Feature::Corner((i + 1) % n), b)
            } else {
                (Feature::Face(i), [a[0] + t * e[0], a[1] + t * e[1]])
            };
            let d = sub(p, q);
            let dist = dot(d, d).sqrt();
            if dist < best.distance {
                let normal = match feature {
                    Feature::Face(f) => self.normals[f],
                    Feature::Corner(_) if dist > 0.0 => [d[0] / dist, d[1] / dist],
                    Feature::Corner(_) => self.normals[i],
                };
                best = Closest {
                    feature,
                    point: q,
                    normal,
                    distance: dist,
                };
            }
        }
        best
    }
}

/// A planar pose `[x, y, θ]`.
pub type Pose = [f64; 3];

/// Transforms the world point `p` into the frame with pose `frame`.
pub fn to_frame(frame: Pose, p: Vec2) -> Vec2 {
    let (s, c) = frame[2].sin_cos();
    let d = [p[0] - frame[0], p[1] - frame[1]];
    [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
}

/// Rotates the frame vector `v` into the world by the heading of `frame`.
pub fn rotate(theta: f64, v: Vec2) -> Vec2 {
    let (s, c) = theta.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Transforms the frame point `p` into the world.
pub fn from_frame(frame: Pose, p: Vec2) -> Vec2 {
    let r = rotate(frame[2], p);
    [frame[0] + r[0], frame[1] + r[1]]
}

/// Contact between the robot's disk and a footprint, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiskContact {
    /// The footprint feature closest to the disk's centre.
    pub feature: Feature,
    /// Gap between disk and footprint, m: positive apart, negative penetrating.
    pub gap: f64,
    /// Unit normal from the footprint towards the disk centre, world frame.
    pub normal: Vec2,
    /// The footprint's closest boundary point, world frame.
    pub point: Vec2,
}

/// The contact of a disk of `radius` centred at the world point `centre` with the
/// footprint placed at `pose`.
pub fn disk_contact(footprint: &Footprint, pose: Pose, centre: Vec2, radius: f64) -> DiskContact {
    let local = to_frame(pose, centre);
    let cl = footprint.closest(local);
    DiskContact {
        feature: cl.feature,
        gap: cl.distance - radius,
        normal: rotate(pose[2], cl.normal),
        point: from_frame(pose, cl.point),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_box() -> Footprint {
        Footprint::rectangle(0.565, 0.755).unwrap()
    }

    #[test]
    fn rectangle_faces_and_area() {
        let f = paper_box();
        assert!((f.area() - 0.565 * 0.755).abs() < 1e-12);
        assert_eq!(f.push_face(), 3);
        assert_eq!(f.normal(3), [-1.0, 0.0]);
        assert!((f.offset(3) - 0.2825).abs() < 1e-12);
        assert_eq!(f.face_facing([0.0, 1.0]), 2);
    }

    #[test]
    fn bad_polygons_are_rejected() {
        assert!(matches!(
            Footprint::rectangle(0.0, 1.0),
            Err(GeometryError::BadDimension { .. })
        ));
        assert!(matches!(
            Footprint::convex(vec![[0.0, 0.0], [1.0, 0.0]]),
            Err(GeometryError::TooFewVertices(2))
        ));
        // clockwise
        assert!(matches!(
            Footprint::convex(vec![[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]]),
            Err(GeometryError::NotConvex(_))
        ));
        assert!(matches!(
            Footprint::convex(vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]),
            Err(GeometryError::NotCentred(..))
        ));
    }

    #[test]
    fn disk_touches_every_face_and_corner() {
        let f = paper_box();
        let r = 0.27;
        let pose = [1.0, -2.0, 0.7];
        // behind the pushed face, just touching
        let c = from_frame(pose, [-0.2825 - r, 0.1]);
        let k = disk_contact(&f, pose, c, r);
        assert_eq!(k.feature, Feature::Face(3));
        assert!(k.gap.abs() < 1e-12);
        let n = rotate(pose[2], [-1.0, 0.0]);
        assert!((k.normal[0] - n[0]).abs() < 1e-12 && (k.normal[1] - n[1]).abs() < 1e-12);
        // each face, 1 cm apart
        for face in 0..4 {
            let nrm = f.normal(face);
            let p = [
                nrm[0] * (f.offset(face) + r + 0.01),
                nrm[1] * (f.offset(face) + r + 0.01),
            ];
            let k = disk_contact(&f, pose, from_frame(pose, p), r);
            assert_eq!(k.feature, Feature::Face(face));
            assert!((k.gap - 0.01).abs() < 1e-12);
        }
        // each corner, diagonally 2 cm apart
        for (i, v) in f.vertices().iter().enumerate() {
            let len = (v[0] * v[0] + v[1] * v[1]).sqrt();
            let u = [v[0] / len, v[1] / len];
            let p = [v[0] + u[0] * (r + 0.02), v[1] + u[1] * (r + 0.02)];
            let k = disk_contact(&f, pose, from_frame(pose, p), r);
            assert_eq!(k.feature, Feature::Corner(i));
            assert!((k.gap - 0.02).abs() < 1e-12);
            let uw = rotate(pose[2], u);
            assert!((k.normal[0] - uw[0]).abs() < 1e-12);
        }
        // penetrating: negative gap
        let c = from_frame(pose, [-0.2825 - r + 0.003, 0.0]);
        assert!((disk_contact(&f, pose, c, r).gap + 0.003).abs() < 1e-12);
        // centre inside the box
        let k = disk_contact(&f, pose, from_frame(pose, [-0.25, 0.0]), r);
        assert_eq!(k.feature, Feature::Face(3));
        assert!((k.gap - (-0.0325 - r)).abs() < 1e-12);
    }

    #[test]
    fn frames_round_trip() {
        let pose = [0.3, -1.2, 2.5];
        let p = [4.0, 5.0];
        let q = from_frame(pose, to_frame(pose, p));
        assert!((q[0] - p[0]).abs() < 1e-12 && (q[1] - p[1]).abs() < 1e-12);
    }
}
