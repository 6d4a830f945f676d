//! Plots of runs, written as SVG and PNG side by side.
//!
//! Text is drawn with a font shipped in the crate (DejaVu Sans, `assets/`), through
//! plotters' `ab_glyph` backend, so plotting needs no system font or freetype.
//!
//! * [`write_trajectory_plot`]: robot disk and box footprint at intervals, the goal,
//!   the executed paths and predicted plans — also the demo's plot;
//! * [`write_figure`]: stacked time-series panels (lines, steps, limits, bars);
//! * [`run`]: every plot of a recording.

mod figure;
pub mod run;
mod trajectory;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;

pub use figure::{Figure, Panel, Series, SeriesKind, write_figure};
pub use trajectory::{Footprints, Trajectories, write_trajectory_plot};

use crate::error::PlotError;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// The family name every plot uses; registered on first use.
pub(crate) const FONT_FAMILY: &str = "sans-serif";

pub(crate) fn ensure_font() {
    REGISTER.call_once(|| {
        // The font is compiled in and known good; a failure would only mean text is
        // missing from the plots, which the plot tests would show.
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let _ = plotters::style::register_font(FONT_FAMILY, style, FONT);
        }
    });
}

/// Pixel size of the plots.
pub const DEFAULT_SIZE: (u32, u32) = (1200, 900);

/// A picture that can be drawn on any plotters backend.
pub(crate) trait Picture {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String>;
}

/// Draws the same picture into `<stem>.svg` and `<stem>.png`, creating the folder.
pub(crate) fn svg_and_png(
    stem: &Path,
    size: (u32, u32),
    picture: &impl Picture,
) -> Result<[PathBuf; 2], PlotError> {
    ensure_font();
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let svg = with_suffix(stem, "svg");
    let png = with_suffix(stem, "png");
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        picture.draw(&root).map_err(|detail| PlotError::Draw {
            path: svg.clone(),
            detail,
        })?;
        root.present().map_err(|e| PlotError::Draw {
            path: svg.clone(),
            detail: e.to_string(),
        })?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        picture.draw(&root).map_err(|detail| PlotError::Draw {
            path: png.clone(),
            detail,
        })?;
        root.present().map_err(|e| PlotError::Draw {
            path: png.clone(),
            detail: e.to_string(),
        })?;
    }
    Ok([svg, png])
}

/// `stem` + `.ext`, keeping dots already in the stem (`run.v2` → `run.v2.svg`).
fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Turns any drawing error into text (the backends' error types differ).
pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The colours of the plots, in series order.
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
