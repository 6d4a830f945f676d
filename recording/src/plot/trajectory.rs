//! The top view of a run: footprints over time, the goal, paths and predicted plans.

use std::path::{Path, PathBuf};

use basepush_ipc_types::Pose2;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DEFAULT_SIZE, FONT_FAMILY, Picture, err, svg_and_png};
use crate::error::PlotError;

/// Sizes of the robot and the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprints {
    /// Robot disk radius r_r, m.
    pub robot_radius: f64,
    /// Box depth W_o along its x axis, m.
    pub box_depth: f64,
    /// Box width L_o along its y axis, m.
    pub box_width: f64,
}

impl Default for Footprints {
    /// The paper's box and the PMB2 base (docs/design.md §3).
    fn default() -> Self {
        Self {
            robot_radius: 0.27,
            box_depth: 0.565,
            box_width: 0.755,
        }
    }
}

/// One predicted plan: robot and box poses over the horizon.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PredictedPlan {
    /// Predicted robot poses.
    pub robot: Vec<Pose2>,
    /// Predicted box poses.
    pub object: Vec<Pose2>,
}

/// Everything the top view shows. Poses are samples in time order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectories {
    /// Title.
    pub title: String,
    /// Executed robot poses.
    pub robot: Vec<Pose2>,
    /// Executed box poses.
    pub object: Vec<Pose2>,
    /// Sizes.
    pub footprints: Footprints,
    /// The box's goal pose.
    pub goal: Option<Pose2>,
    /// Predicted plans to overlay (already thinned by the caller).
    pub plans: Vec<PredictedPlan>,
    /// How many footprint snapshots to draw along the run (0: a default of 8).
    pub snapshots: usize,
}

/// Writes the top view to `<stem>.svg` and `<stem>.png` and returns both paths.
///
/// ```no_run
/// use basepush_ipc_types::Pose2;
/// use basepush_recording::plot::{Footprints, Trajectories, write_trajectory_plot};
/// let t = Trajectories {
///     title: "demo".into(),
///     robot: vec![Pose2::new(-0.6, 0.0, 0.0), Pose2::new(0.4, 0.0, 0.0)],
///     object: vec![Pose2::new(0.0, 0.0, 0.0), Pose2::new(1.0, 0.0, 0.0)],
///     footprints: Footprints::default(),
///     goal: Some(Pose2::new(1.0, 0.0, 0.0)),
///     ..Trajectories::default()
/// };
/// let [svg, png] = write_trajectory_plot(&t, "out/trajectory".as_ref()).unwrap();
/// ```
pub fn write_trajectory_plot(t: &Trajectories, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    if t.robot.iter().chain(&t.object).all(|p| !finite(p)) {
        return Err(PlotError::NoData(format!(
            "{}: no finite robot or box pose",
            t.title
        )));
    }
    svg_and_png(stem, DEFAULT_SIZE, t)
}

fn finite(p: &Pose2) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()
}

/// The box footprint's corners in the world, counter-clockwise.
pub fn box_corners(pose: &Pose2, depth: f64, width: f64) -> [(f64, f64); 4] {
    let (s, c) = pose.theta.sin_cos();
    let (hx, hy) = (depth / 2.0, width / 2.0);
    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        .map(|(x, y)| (pose.x + c * x - s * y, pose.y + s * x + c * y))
}

fn disk(pose: &Pose2, r: f64) -> Vec<(f64, f64)> {
    (0..=36)
        .map(|i| {
            let a = std::f64::consts::TAU * f64::from(i) / 36.0;
            (pose.x + r * a.cos(), pose.y + r * a.sin())
        })
        .collect()
}

/// Indices of `n` samples spread evenly over `len`, first and last included.
fn spread(len: usize, n: usize) -> Vec<usize> {
    match (len, n) {
        (0, _) | (_, 0) => Vec::new(),
        (1, _) | (_, 1) => vec![len - 1],
        _ => {
            let mut v: Vec<usize> = (0..n).map(|k| k * (len - 1) / (n - 1)).collect();
            v.dedup();
            v
        }
    }
}

impl Trajectories {
    /// World bounds of everything drawn, padded, with the aspect ratio `ratio` = w/h.
    fn bounds(&self, ratio: f64) -> ((f64, f64), (f64, f64)) {
        let f = &self.footprints;
        let reach = f.robot_radius.max(0.5 * f.box_depth.hypot(f.box_width));
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let plans = self
            .plans
            .iter()
            .flat_map(|p| p.robot.iter().chain(&p.object));
        for p in self
            .robot
            .iter()
            .chain(&self.object)
            .chain(self.goal.iter())
            .chain(plans)
            .filter(|p| finite(p))
        {
            x0 = x0.min(p.x - reach);
            x1 = x1.max(p.x + reach);
            y0 = y0.min(p.y - reach);
            y1 = y1.max(p.y + reach);
        }
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let mut w = (x1 - x0) * 1.08;
        let mut h = (y1 - y0) * 1.08;
        if w / h > ratio {
            h = w / ratio;
        } else {
            w = h * ratio;
        }
        ((cx - w / 2.0, cx + w / 2.0), (cy - h / 2.0, cy + h / 2.0))
    }
}

impl Picture for Trajectories {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err)?;
        let (w, h) = root.dim_in_pixel();
        // Plot area = picture less the label areas and margins set below.
        let ratio =
            f64::from(w.saturating_sub(100).max(1)) / f64::from(h.saturating_sub(110).max(1));
        let ((x0, x1), (y0, y1)) = self.bounds(ratio);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT_FAMILY, 26))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()
            .map_err(err)?;

        let f = self.footprints;
        let robot_c = RGBColor(31, 119, 180);
        let box_c = RGBColor(214, 39, 40);
        let goal_c = RGBColor(44, 160, 44);
        let plan_c = RGBColor(148, 103, 189);

        for (k, p) in self.plans.iter().enumerate() {
            let pts = |v: &[Pose2]| {
                v.iter()
                    .filter(|p| finite(p))
                    .map(|p| (p.x, p.y))
                    .collect::<Vec<(f64, f64)>>()
            };
            let a = chart
                .draw_series([
                    PathElement::new(pts(&p.object), plan_c.mix(0.6).stroke_width(1)),
                    PathElement::new(pts(&p.robot), plan_c.mix(0.35).stroke_width(1)),
                ])
                .map_err(err)?;
            if k == 0 {
                a.label("predicted plans").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], plan_c.stroke_width(2))
                });
            }
        }

        if let Some(g) = self.goal.filter(finite) {
            let mut outline = box_corners(&g, f.box_depth, f.box_width).to_vec();
            outline.push(outline[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    goal_c.stroke_width(3),
                )))
                .map_err(err)?
                .label("goal")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], goal_c.stroke_width(3))
                });
            let (s, c) = g.theta.sin_cos();
            let tip = (g.x + 0.5 * f.box_depth * c, g.y + 0.5 * f.box_depth * s);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(g.x, g.y), tip],
                    goal_c.stroke_width(2),
                )))
                .map_err(err)?;
        }

        let n = if self.snapshots == 0 {
            8
        } else {
            self.snapshots
        };
        for (k, i) in spread(self.object.len(), n).into_iter().enumerate() {
            let p = self.object[i];
            if !finite(&p) {
                continue;
            }
            let alpha = 0.15 + 0.6 * (k as f64 + 1.0) / n as f64;
            let mut outline = box_corners(&p, f.box_depth, f.box_width).to_vec();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    box_c.mix(alpha * 0.25).filled(),
                )))
                .map_err(err)?;
            outline.push(outline[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    box_c.mix(alpha).stroke_width(1),
                )))
                .map_err(err)?;
        }
        for (k, i) in spread(self.robot.len(), n).into_iter().enumerate() {
            let p = self.robot[i];
            if !finite(&p) {
                continue;
            }
            let alpha = 0.15 + 0.6 * (k as f64 + 1.0) / n as f64;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    disk(&p, f.robot_radius),
                    robot_c.mix(alpha).stroke_width(1),
                )))
                .map_err(err)?;
            let (s, c) = p.theta.sin_cos();
            let tip = (p.x + f.robot_radius * c, p.y + f.robot_radius * s);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(p.x, p.y), tip],
                    robot_c.mix(alpha).stroke_width(1),
                )))
                .map_err(err)?;
        }

        for (poses, color, name) in [
            (&self.object, box_c, "box path"),
            (&self.robot, robot_c, "robot path"),
        ] {
            let pts: Vec<(f64, f64)> = poses
                .iter()
                .filter(|p| finite(p))
                .map(|p| (p.x, p.y))
                .collect();
            if pts.is_empty() {
                continue;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    color.stroke_width(2),
                )))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }

        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_FAMILY, 15))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_of_a_turned_box() {
        let c = box_corners(&Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2), 2.0, 4.0);
        // Depth now runs along +y, width along −x.
        let want = [(3.0, 1.0), (3.0, 3.0), (-1.0, 3.0), (-1.0, 1.0)];
        for (a, b) in c.iter().zip(want) {
            assert!(
                (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12,
                "{c:?}"
            );
        }
    }

    #[test]
    fn snapshots_spread_over_the_run() {
        assert_eq!(spread(10, 3), vec![0, 4, 9]);
        assert_eq!(spread(2, 8), vec![0, 1]);
        assert_eq!(spread(1, 8), vec![0]);
        assert!(spread(0, 8).is_empty());
    }

    #[test]
    fn bounds_keep_the_aspect_ratio_and_hold_everything() {
        let t = Trajectories {
            robot: vec![Pose2::new(-1.0, 0.0, 0.0)],
            object: vec![Pose2::new(3.0, 0.5, 0.0)],
            ..Trajectories::default()
        };
        let ((x0, x1), (y0, y1)) = t.bounds(2.0);
        assert!(((x1 - x0) / (y1 - y0) - 2.0).abs() < 1e-9);
        assert!(x0 < -1.27 && x1 > 3.0 + 0.47);
    }
}
