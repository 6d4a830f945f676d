//! Stacked time-series panels sharing one x axis.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{FONT_FAMILY, PALETTE, Picture, err, svg_and_png};
use crate::error::PlotError;

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeriesKind {
    /// Points joined by straight lines.
    Line,
    /// A value held until the next point (states, codes, counters).
    Step,
    /// Separate dots.
    Points,
    /// Bars centred on each x, `width` wide in x units, from 0 to y (histograms).
    Bars {
        /// Bar width, in x units.
        width: f64,
    },
}

/// One named data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// How it is drawn.
    pub kind: SeriesKind,
    /// `(x, y)` points; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from its parts.
    pub fn new(name: impl Into<String>, kind: SeriesKind, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            kind,
            points,
        }
    }
}

/// One panel: series and horizontal limit lines against one y axis.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Y axis label, with unit.
    pub y_label: String,
    /// The data.
    pub series: Vec<Series>,
    /// Horizontal dashed lines: `(legend text, y)`, e.g. limits and deadlines.
    pub limits: Vec<(String, f64)>,
}

/// A figure: a title, panels stacked top to bottom, one shared x axis.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    /// Title above the first panel.
    pub title: String,
    /// X axis label, with unit.
    pub x_label: String,
    /// The panels.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// Whether any series holds a finite point.
    pub fn has_data(&self) -> bool {
        self.panels.iter().any(|p| {
            p.series.iter().any(|s| {
                s.points
                    .iter()
                    .any(|&(x, y)| x.is_finite() && y.is_finite())
            })
        })
    }
}

/// Writes `figure` to `<stem>.svg` and `<stem>.png`.
pub fn write_figure(figure: &Figure, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    if figure.panels.is_empty() || !figure.has_data() {
        return Err(PlotError::NoData(format!("{} has no data", figure.title)));
    }
    let height = 120 + 300 * figure.panels.len() as u32;
    svg_and_png(stem, (1200, height.min(1500)), figure)
}

/// A range that holds `values` with a margin, never empty.
pub(crate) fn padded_range(values: impl Iterator<Item = f64>, include_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if include_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

impl Picture for Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(&self.title, (FONT_FAMILY, 26).into_font())
            .map_err(err)?;
        let xs = self
            .panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| {
                let half = match s.kind {
                    SeriesKind::Bars { width } => width / 2.0,
                    _ => 0.0,
                };
                s.points
                    .iter()
                    .flat_map(move |&(x, _)| [x - half, x + half])
            });
        let (x0, x1) = padded_range(xs, false);
        let areas = root.split_evenly((self.panels.len(), 1));
        for (i, (panel, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            let is_last = i + 1 == self.panels.len();
            draw_panel(panel, area, (x0, x1), is_last.then_some(&self.x_label))?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, Shift>,
    (x0, x1): (f64, f64),
    x_label: Option<&String>,
) -> Result<(), String> {
    let has_bars = panel
        .series
        .iter()
        .any(|s| matches!(s.kind, SeriesKind::Bars { .. }));
    let ys = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(panel.limits.iter().map(|l| l.1));
    let (y0, y1) = padded_range(ys, has_bars);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(if x_label.is_some() { 45 } else { 25 })
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_label.as_str())
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17));
    if let Some(label) = x_label {
        mesh.x_desc(label.as_str());
    }
    mesh.draw().map_err(err)?;

    for (k, s) in panel.series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let anno = match s.kind {
            SeriesKind::Line => chart
                .draw_series(std::iter::once(PathElement::new(
                    pts,
                    color.stroke_width(2),
                )))
                .map_err(err)?,
            SeriesKind::Step => {
                let mut stepped = Vec::with_capacity(2 * pts.len());
                for w in pts.windows(2) {
                    stepped.push(w[0]);
                    stepped.push((w[1].0, w[0].1));
                }
                stepped.extend(pts.last().copied());
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        stepped,
                        color.stroke_width(2),
                    )))
                    .map_err(err)?
            }
            SeriesKind::Points => chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 2, color.filled())))
                .map_err(err)?,
            SeriesKind::Bars { width } => chart
                .draw_series(pts.into_iter().map(|(x, y)| {
                    Rectangle::new(
                        [(x - width / 2.0, 0.0), (x + width / 2.0, y)],
                        color.mix(0.7).filled(),
                    )
                }))
                .map_err(err)?,
        };
        anno.label(s.name.as_str()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
        });
    }
    for (name, y) in &panel.limits {
        let color = RGBColor(60, 60, 60);
        let dashes = dashed((x0, x1), *y, 60);
        let anno = chart
            .draw_series(
                dashes
                    .into_iter()
                    .map(|seg| PathElement::new(seg, color.stroke_width(2))),
            )
            .map_err(err)?;
        // An empty name draws the line without a legend entry (the second of a ± pair).
        if !name.is_empty() {
            anno.label(name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
            });
        }
    }
    if !panel.series.is_empty() || !panel.limits.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_FAMILY, 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// A horizontal dashed line as `n` separate segments.
fn dashed((x0, x1): (f64, f64), y: f64, n: usize) -> Vec<Vec<(f64, f64)>> {
    let step = (x1 - x0) / n as f64;
    (0..n)
        .step_by(2)
        .map(|i| {
            let a = x0 + step * i as f64;
            vec![(a, y), (a + step, y)]
        })
        .collect()
}
