//! Every plot of a recording: the top view, push force and contact, φ and y_c against
//! their limits, solve time against the deadline.
//!
//! Sources, best first: the simulator's truth, then the perception topics
//! (RobotState/ObjectState), then the daemon's own per-cycle records. Time is the
//! receive time (`log_time`) in seconds since the recording's first message.

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};

use basepush_dynamics::wrap_angle;
use basepush_ipc_types::{
    ControllerStatus, LockstepTick, ObjectState, Plan, Pose2, PushGoal, RobotState, SimTruth,
};

use super::figure::{Figure, Panel, Series, SeriesKind, write_figure};
use super::trajectory::{Footprints, PredictedPlan, Trajectories, write_trajectory_plot};
use crate::cycle::{CycleRecord, RunInfo};
use crate::error::PlotError;
use crate::reader::{Recording, Stamped};

/// What the run plots need beyond the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlotOptions {
    /// Robot and box sizes.
    pub footprints: Footprints,
    /// |φ| limit of the contact constraint, rad (Eq. 1: below π/2).
    pub phi_limit: f64,
    /// How many predicted plans to overlay on the top view.
    pub plans_shown: usize,
    /// How many footprint snapshots the top view shows.
    pub snapshots: usize,
}

impl Default for RunPlotOptions {
    fn default() -> Self {
        Self {
            footprints: Footprints::default(),
            phi_limit: FRAC_PI_2,
            plans_shown: 10,
            snapshots: 8,
        }
    }
}

/// A pose track: times (s) and poses.
type Track = Vec<(f64, Pose2)>;

/// The data of a recording that the plots use.
#[derive(Debug, Clone, Default)]
pub struct RunData {
    /// Where the robot track came from.
    pub robot_source: &'static str,
    /// Robot poses.
    pub robot: Track,
    /// Box poses.
    pub object: Track,
    /// The last goal seen.
    pub goal: Option<Pose2>,
    /// Plans, in time order.
    pub plans: Vec<(f64, Plan)>,
    /// Push force λ from the simulator's truth, N.
    pub push_force: Vec<(f64, f64)>,
    /// Truth contact, 0/1.
    pub truth_contact: Vec<(f64, f64)>,
    /// The controller's contact state code.
    pub controller_contact: Vec<(f64, f64)>,
    /// Solve time per cycle, ms.
    pub solve_ms: Vec<(f64, f64)>,
    /// Control period, ms, when known.
    pub period_ms: Option<f64>,
    /// The MPC's wall-clock budget, ms, when the records carry one.
    pub budget_ms: Option<f64>,
}

fn secs(t0: u64, t: u64) -> f64 {
    t.saturating_sub(t0) as f64 * 1e-9
}

impl RunData {
    /// Extracts the plotted data from `rec`.
    pub fn from_recording(rec: &Recording) -> Result<Self, PlotError> {
        let t0 = rec
            .messages()
            .iter()
            .map(|m| m.log_time_ns)
            .min()
            .unwrap_or(0);
        let t = |s: u64| secs(t0, s);
        let truth: Vec<Stamped<SimTruth>> = rec.decode_all()?;
        let cycles: Vec<Stamped<CycleRecord>> = rec.decode_all()?;
        let status: Vec<Stamped<ControllerStatus>> = rec.decode_all()?;
        let mut d = RunData::default();

        if !truth.is_empty() {
            d.robot_source = "simulator truth";
            d.robot = truth
                .iter()
                .map(|m| (t(m.log_time_ns), m.msg.robot))
                .collect();
            d.object = truth
                .iter()
                .map(|m| (t(m.log_time_ns), m.msg.object))
                .collect();
            d.push_force = truth
                .iter()
                .map(|m| (t(m.log_time_ns), m.msg.push_force))
                .collect();
            d.truth_contact = truth
                .iter()
                .map(|m| (t(m.log_time_ns), f64::from(m.msg.in_contact)))
                .collect();
        } else {
            let robot = first_topic::<RobotState>(rec)?;
            let object = first_topic::<ObjectState>(rec)?;
            if !robot.is_empty() || !object.is_empty() {
                d.robot_source = "perception topics";
                d.robot = robot
                    .iter()
                    .map(|m| (t(m.log_time_ns), m.msg.pose))
                    .collect();
                d.object = object
                    .iter()
                    .filter(|m| m.msg.valid == 1)
                    .map(|m| (t(m.log_time_ns), m.msg.pose))
                    .collect();
            } else {
                d.robot_source = "daemon cycle records";
                for c in &cycles {
                    let tc = t(c.log_time_ns);
                    if let Some(r) = c.msg.input.robot {
                        d.robot.push((tc, r.pose));
                    }
                    if let Some(o) = c.msg.input.object {
                        d.object.push((tc, o.pose));
                    }
                }
            }
        }

        let goals: Vec<Stamped<PushGoal>> = rec.decode_all()?;
        d.goal = goals.last().map(|g| g.msg.pose).or_else(|| {
            cycles
                .iter()
                .rev()
                .find_map(|c| c.msg.input.goal)
                .map(|g| g.pose)
        });

        let plans: Vec<Stamped<Plan>> = rec.decode_all()?;
        d.plans = if plans.is_empty() {
            cycles
                .iter()
                .filter(|c| c.msg.output.plan.len > 0)
                .map(|c| (t(c.log_time_ns), c.msg.output.plan))
                .collect()
        } else {
            plans.iter().map(|m| (t(m.log_time_ns), m.msg)).collect()
        };

        if cycles.is_empty() {
            d.controller_contact = status
                .iter()
                .map(|m| (t(m.log_time_ns), f64::from(m.msg.contact_state)))
                .collect();
            d.solve_ms = status
                .iter()
                .map(|m| (t(m.log_time_ns), m.msg.last_solve_ns as f64 * 1e-6))
                .collect();
        } else {
            d.controller_contact = cycles
                .iter()
                .map(|c| (t(c.log_time_ns), f64::from(c.msg.output.contact)))
                .collect();
            d.solve_ms = cycles
                .iter()
                .map(|c| (t(c.log_time_ns), c.msg.output.solve_ns as f64 * 1e-6))
                .collect();
            d.budget_ms = cycles
                .iter()
                .find_map(|c| c.msg.input.solve_budget_ns)
                .map(|b| b as f64 * 1e-6);
        }

        let infos: Vec<Stamped<RunInfo>> = rec.decode_all()?;
        let ticks: Vec<Stamped<LockstepTick>> = rec.decode_all()?;
        d.period_ms = infos
            .first()
            .map(|i| i.msg.period_ns)
            .or_else(|| ticks.first().map(|k| k.msg.period_ns))
            .filter(|&p| p > 0)
            .map(|p| p as f64 * 1e-6);
        Ok(d)
    }
}

fn first_topic<T: crate::Payload>(rec: &Recording) -> Result<Vec<Stamped<T>>, PlotError> {
    match rec.topics_of::<T>().first() {
        Some(topic) => Ok(rec.decode::<T>(topic)?),
        None => Ok(Vec::new()),
    }
}

/// φ and y_c of the robot against the box face it is behind, and that face's half
/// width. The face is the one the robot centre lies farthest outside of (scaled by
/// the box's half sizes), so a push on any face is measured in its own frame.
pub fn contact_coordinates(robot: &Pose2, object: &Pose2, f: &Footprints) -> (f64, f64, f64) {
    let (s, c) = object.theta.sin_cos();
    let (dx, dy) = (robot.x - object.x, robot.y - object.y);
    let (px, py) = (c * dx + s * dy, -s * dx + c * dy);
    let (hx, hy) = (f.box_depth / 2.0, f.box_width / 2.0);
    // (score, face frame rotation, y_c in that frame, half width of that face)
    let faces = [
        (-px / hx, 0.0, py, hy),
        (px / hx, PI, -py, hy),
        (-py / hy, FRAC_PI_2, -px, hx),
        (py / hy, -FRAC_PI_2, px, hx),
    ];
    let mut best = faces[0];
    for face in &faces[1..] {
        if face.0 > best.0 {
            best = *face;
        }
    }
    let phi = wrap_angle(robot.theta - (object.theta + best.1));
    (phi, best.2, best.3)
}

/// Nearest sample of `track` at or before `t` (tracks are in time order).
fn at(track: &Track, t: f64) -> Option<Pose2> {
    let i = track.partition_point(|(ti, _)| *ti <= t);
    track.get(i.checked_sub(1)?).map(|x| x.1)
}

/// Draws every plot of `rec` into `out_dir` and returns the files written.
/// `progress` is told the name of each plot as it starts.
pub fn plot_recording(
    rec: &Recording,
    opts: &RunPlotOptions,
    out_dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, PlotError> {
    let d = RunData::from_recording(rec)?;
    let mut files = Vec::new();
    let name = rec
        .path()
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();

    progress("trajectory");
    let step = (d.plans.len() / opts.plans_shown.max(1)).max(1);
    let plans = d
        .plans
        .iter()
        .step_by(step)
        .map(|(_, p)| {
            let n = (p.len as usize).min(p.robot.len());
            PredictedPlan {
                robot: p.robot[..n].to_vec(),
                object: p.object[..n].to_vec(),
            }
        })
        .collect();
    let traj = Trajectories {
        title: format!("{name}: top view ({})", d.robot_source),
        robot: d.robot.iter().map(|x| x.1).collect(),
        object: d.object.iter().map(|x| x.1).collect(),
        footprints: opts.footprints,
        goal: d.goal,
        plans,
        snapshots: opts.snapshots,
    };
    files.extend(write_trajectory_plot(&traj, &out_dir.join("trajectory"))?);

    progress("contact");
    let contact = Figure {
        title: format!("{name}: push force and contact"),
        x_label: "time [s]".into(),
        panels: vec![
            Panel {
                y_label: "push force λ [N]".into(),
                series: vec![Series::new(
                    "λ (simulator truth)",
                    SeriesKind::Line,
                    d.push_force.clone(),
                )],
                limits: vec![],
            },
            Panel {
                y_label: "contact".into(),
                series: vec![
                    Series::new(
                        "truth: 1 = touching",
                        SeriesKind::Step,
                        d.truth_contact.clone(),
                    ),
                    Series::new(
                        "controller: 0 unknown, 1 open, 2 closed",
                        SeriesKind::Step,
                        d.controller_contact.clone(),
                    ),
                ],
                limits: vec![],
            },
        ],
    };
    if contact.has_data() {
        files.extend(write_figure(&contact, &out_dir.join("contact"))?);
    }

    progress("contact geometry");
    let mut phi = Vec::new();
    let mut yc = Vec::new();
    let mut half = opts.footprints.box_width / 2.0;
    for (t, r) in &d.robot {
        if let Some(o) = at(&d.object, *t) {
            let (p, y, h) = contact_coordinates(r, &o, &opts.footprints);
            phi.push((*t, p.to_degrees()));
            yc.push((*t, y));
            half = h;
        }
    }
    let lim = opts.phi_limit.to_degrees();
    let geometry = Figure {
        title: format!("{name}: contact geometry against its limits"),
        x_label: "time [s]".into(),
        panels: vec![
            Panel {
                y_label: "φ = θ_r − θ_face [deg]".into(),
                series: vec![Series::new("φ", SeriesKind::Line, phi)],
                limits: vec![(format!("±{lim:.0}°"), lim), (String::new(), -lim)],
            },
            Panel {
                y_label: "y_c [m]".into(),
                series: vec![Series::new("y_c", SeriesKind::Line, yc)],
                limits: vec![
                    (format!("±{half:.3} m (half face)"), half),
                    (String::new(), -half),
                ],
            },
        ],
    };
    if geometry.has_data() {
        files.extend(write_figure(&geometry, &out_dir.join("contact_geometry"))?);
    }

    progress("solve time");
    let mut limits = Vec::new();
    if let Some(p) = d.period_ms {
        limits.push((format!("deadline (period {p:.1} ms)"), p));
    }
    if let Some(b) = d.budget_ms {
        limits.push((format!("solve budget {b:.1} ms"), b));
    }
    let solve = Figure {
        title: format!("{name}: MPC solve time"),
        x_label: "time [s]".into(),
        panels: vec![Panel {
            y_label: "solve time [ms]".into(),
            series: vec![Series::new("solve", SeriesKind::Points, d.solve_ms.clone())],
            limits,
        }],
    };
    if solve.has_data() {
        files.extend(write_figure(&solve, &out_dir.join("solve_time"))?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_coordinates_on_each_face() {
        let f = Footprints::default();
        let o = Pose2::new(1.0, 1.0, 0.3);
        let (s, c) = o.theta.sin_cos();
        let world = |x: f64, y: f64| (o.x + c * x - s * y, o.y + s * x + c * y);
        // Behind the −x face, 0.1 m to the left, facing the box: φ = 0, y_c = 0.1.
        let (x, y) = world(-0.6, 0.1);
        let (phi, yc, h) = contact_coordinates(&Pose2::new(x, y, 0.3), &o, &f);
        assert!(phi.abs() < 1e-12 && (yc - 0.1).abs() < 1e-12 && h == f.box_width / 2.0);
        // Behind the +y face, facing −y in the box frame, turned 10° off.
        let (x, y) = world(0.05, 0.7);
        let th = 0.3 - FRAC_PI_2 + 10f64.to_radians();
        let (phi, yc, h) = contact_coordinates(&Pose2::new(x, y, th), &o, &f);
        assert!((phi - 10f64.to_radians()).abs() < 1e-12, "{phi}");
        assert!((yc - 0.05).abs() < 1e-12 && h == f.box_depth / 2.0, "{yc}");
        // Behind the +x face.
        let (x, y) = world(0.6, 0.2);
        let (phi, yc, _) = contact_coordinates(&Pose2::new(x, y, 0.3 + PI), &o, &f);
        assert!(phi.abs() < 1e-12 && (yc + 0.2).abs() < 1e-12, "{phi} {yc}");
    }
}
