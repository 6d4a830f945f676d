//! `basepush plot`: the plots of a recording (top view with footprints, goal, paths and
//! predicted plans; push force and contact; φ and y_c against their limits; solve time
//! against the deadline), as SVG and PNG.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use basepush_recording::Recording;
use basepush_recording::plot::Footprints;
use basepush_recording::plot::run::{RunPlotOptions, plot_recording};

/// Arguments of `basepush plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Output folder (default: `<file stem>-plots` beside the file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Robot disk radius, m.
    #[arg(long, default_value_t = 0.27)]
    pub robot_radius: f64,
    /// Box depth W_o (along its x axis), m.
    #[arg(long, default_value_t = 0.565)]
    pub box_depth: f64,
    /// Box width L_o (along its y axis), m.
    #[arg(long, default_value_t = 0.755)]
    pub box_width: f64,
    /// |φ| limit drawn on the contact-geometry plot, degrees.
    #[arg(long, default_value_t = 90.0)]
    pub phi_limit_deg: f64,
    /// Predicted plans overlaid on the top view.
    #[arg(long, default_value_t = 10)]
    pub plans: usize,
}

fn positive(name: &str, x: f64) -> Result<f64> {
    if !(x.is_finite() && x > 0.0) {
        bail!("--{name} must be a positive number, got {x}");
    }
    Ok(x)
}

/// Runs `basepush plot`.
pub fn run(a: Args) -> Result<ExitCode> {
    let opts = RunPlotOptions {
        footprints: Footprints {
            robot_radius: positive("robot-radius", a.robot_radius)?,
            box_depth: positive("box-depth", a.box_depth)?,
            box_width: positive("box-width", a.box_width)?,
        },
        phi_limit: positive("phi-limit-deg", a.phi_limit_deg)?.to_radians(),
        plans_shown: a.plans,
        ..RunPlotOptions::default()
    };
    let rec = Recording::open(&a.file)?;
    if let Some(d) = rec.damage() {
        eprintln!(
            "basepush plot: warning: {} is {d}; plotting what was read",
            a.file.display()
        );
    }
    let out = match a.out {
        Some(o) => o,
        None => {
            let stem = a
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".to_owned());
            a.file.with_file_name(format!("{stem}-plots"))
        }
    };
    let bar = std::io::stdout().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(4);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let mut started = 0;
    let files = plot_recording(&rec, &opts, &out, &mut |name| {
        if let Some(b) = &bar {
            b.set_position(started);
            b.set_message(name.to_owned());
        }
        started += 1;
    })
    .with_context(|| format!("cannot plot {}", a.file.display()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    for f in &files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
