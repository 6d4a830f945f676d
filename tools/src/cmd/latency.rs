//! `basepush latency run.mcap`: replays a recording's inputs (RobotState, ObjectState,
//! PushGoal) through iceoryx2 into a live `basepushd` at the recorded rate (or
//! `--rate HZ`), and measures
//!
//! * publish → command latency: for each WheelCommand received, its receive time minus
//!   the publish time of the newest input sample published at or before the command's
//!   cycle stamp (what the cycle could have read);
//! * cycle jitter: |interval between consecutive commands − the median interval|.
//!
//! Samples are re-stamped with the publish time (monotonic) and renumbered, so that the
//! daemon's freshness and sequence checks accept them. Commands are polled every
//! `--poll-us` µs, which bounds the resolution of both figures; they are printed as
//! p50/p90/p99/p99.9/max, written as histogram plots (SVG and PNG), and with `--json`
//! as a JSON report. `--load` keeps a CPU-bound thread spinning meanwhile.

mod live;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use basepush_ipc_types::{ObjectState, PushGoal, RobotState, WheelCommand};
use basepush_recording::plot::{Figure, Panel, Series, SeriesKind, write_figure};
use basepush_recording::{CycleRecord, Recording, Stamped};
use serde_json::{Value, json};

/// Arguments of `basepush latency`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording whose inputs are replayed.
    pub file: PathBuf,
    /// Service prefix of the live basepushd.
    #[arg(long, default_value = basepush_ipc_types::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Publish the state samples at this rate instead of the recorded timing, Hz.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Command topic to listen on: `sim` or `tiago`.
    #[arg(long, default_value = "sim")]
    pub backend: String,
    /// Seconds to wait for the first command before giving up.
    #[arg(long, default_value_t = 5.0)]
    pub wait: f64,
    /// Polling interval of the command subscriber, µs (the figures' resolution).
    #[arg(long, default_value_t = 20)]
    pub poll_us: u64,
    /// Folder for the histogram plots.
    #[arg(long, default_value = "latency-out")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Keep a CPU hog spinning on another thread meanwhile.
    #[arg(long)]
    pub load: bool,
}

/// One input sample to publish, at `at_ns` after the start.
#[derive(Debug, Clone, Copy)]
enum Input {
    Robot(RobotState),
    Object(ObjectState),
}

/// Samples to publish: (offset from the start, ns; sample), in time order.
type Schedule = Vec<(u64, Input)>;

/// The inputs of a recording, as (offset ns, sample), in time order, and its goal.
fn schedule(rec: &Recording, rate: Option<f64>) -> Result<(Schedule, Option<PushGoal>)> {
    let first = |topics: Vec<&str>| topics.first().map(|t| (*t).to_owned());
    let mut out: Schedule = Vec::new();
    let mut goal = None;
    if let Some(t) = first(rec.topics_of::<RobotState>()) {
        let robot: Vec<Stamped<RobotState>> = rec.decode(&t)?;
        out.extend(robot.iter().map(|m| (m.log_time_ns, Input::Robot(m.msg))));
        let objects: Vec<Stamped<ObjectState>> = match first(rec.topics_of::<ObjectState>()) {
            Some(t) => rec.decode(&t)?,
            None => Vec::new(),
        };
        out.extend(
            objects
                .iter()
                .map(|m| (m.log_time_ns, Input::Object(m.msg))),
        );
        let goals: Vec<Stamped<PushGoal>> = rec.decode_all()?;
        goal = goals.last().map(|g| g.msg);
    } else {
        // A daemon recording: the inputs each cycle read.
        let cycles: Vec<Stamped<CycleRecord>> = rec.decode_all()?;
        for c in &cycles {
            if let Some(r) = c.msg.input.robot {
                out.push((c.log_time_ns, Input::Robot(r)));
            }
            if let Some(o) = c.msg.input.object {
                out.push((c.log_time_ns, Input::Object(o)));
            }
            goal = goal.or(c.msg.input.goal);
        }
    }
    if out.is_empty() {
        bail!(
            "{} holds no RobotState or ObjectState to replay",
            rec.path().display()
        );
    }
    // Stable sort: samples received at the same time keep their file order.
    out.sort_by_key(|x| x.0);
    let t0 = out[0].0;
    match rate {
        None => out.iter_mut().for_each(|x| x.0 -= t0),
        Some(hz) => {
            // Robot samples set the pace; an object sample goes out with the robot
            // sample that precedes it.
            let step = (1e9 / hz) as u64;
            let mut k = 0u64;
            for x in &mut out {
                if matches!(x.1, Input::Robot(_)) {
                    k += 1;
                }
                x.0 = k.saturating_sub(1) * step;
            }
        }
    }
    Ok((out, goal))
}

/// Percentiles of a sample of durations, ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// Number of values.
    pub count: usize,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Maximum.
    pub max: u64,
}

impl Percentiles {
    /// Nearest-rank percentiles of `values` (sorted here); `None` when empty.
    pub fn of(values: &mut [u64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        values.sort_unstable();
        // Per-mille ranks in integers: 0.999 · n in floats can land just above n·999/1000.
        let n = values.len();
        let at = |per_mille: usize| values[(per_mille * n).div_ceil(1000).clamp(1, n) - 1];
        Some(Self {
            count: n,
            p50: at(500),
            p90: at(900),
            p99: at(990),
            p999: at(999),
            max: values[values.len() - 1],
        })
    }

    fn to_json_us(self) -> Value {
        let us = |ns: u64| ns as f64 / 1e3;
        json!({
            "count": self.count,
            "p50": us(self.p50),
            "p90": us(self.p90),
            "p99": us(self.p99),
            "p99_9": us(self.p999),
            "max": us(self.max),
        })
    }
}

/// Publish → command latencies and cycle jitters from the publish times of the inputs
/// (in order) and the received commands `(receive time, command)`.
pub fn measure(published: &[u64], commands: &[(u64, WheelCommand)]) -> (Vec<u64>, Vec<u64>) {
    let mut latency = Vec::with_capacity(commands.len());
    for (recv, cmd) in commands {
        let i = published.partition_point(|&p| p <= cmd.stamp_ns);
        if let Some(&p) = i.checked_sub(1).and_then(|i| published.get(i)) {
            latency.push(recv.saturating_sub(p));
        }
    }
    let mut intervals: Vec<u64> = commands
        .windows(2)
        .map(|w| w[1].0.saturating_sub(w[0].0))
        .collect();
    let median = {
        let mut s = intervals.clone();
        s.sort_unstable();
        s.get(s.len() / 2).copied().unwrap_or(0)
    };
    let jitter = intervals.drain(..).map(|d| d.abs_diff(median)).collect();
    (latency, jitter)
}

/// A histogram as bars: `bins` equal bins over [0, max], x in µs.
fn histogram(values: &[u64], bins: usize) -> Vec<(f64, f64)> {
    let max = values.iter().copied().max().unwrap_or(0).max(1) as f64 / 1e3;
    let w = max / bins as f64;
    let mut counts = vec![0u64; bins];
    for &v in values {
        let i = ((v as f64 / 1e3) / w) as usize;
        counts[i.min(bins - 1)] += 1;
    }
    counts
        .iter()
        .enumerate()
        .map(|(i, &c)| ((i as f64 + 0.5) * w, c as f64))
        .collect()
}

fn plot(latency: &[u64], jitter: &[u64], out: &Path, title: &str) -> Result<Vec<PathBuf>> {
    const BINS: usize = 60;
    let lat = histogram(latency, BINS);
    let jit = histogram(jitter, BINS);
    let panel = |label: &str, name: &str, bars: Vec<(f64, f64)>| {
        let width = bars.first().map_or(1.0, |b| 2.0 * b.0);
        Panel {
            y_label: "count".into(),
            series: vec![Series::new(
                format!("{name} [{label}]"),
                SeriesKind::Bars { width },
                bars,
            )],
            limits: vec![],
        }
    };
    let mut files = Vec::new();
    files.extend(write_figure(
        &Figure {
            title: format!("{title}: publish → command latency"),
            x_label: "latency [µs]".into(),
            panels: vec![panel("µs", "latency", lat)],
        },
        &out.join("latency_histogram"),
    )?);
    if !jitter.is_empty() {
        files.extend(write_figure(
            &Figure {
                title: format!("{title}: cycle jitter"),
                x_label: "|interval − median| [µs]".into(),
                panels: vec![panel("µs", "jitter", jit)],
            },
            &out.join("jitter_histogram"),
        )?);
    }
    Ok(files)
}

/// Runs `basepush latency`.
pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(r) = a.rate
        && !(r.is_finite() && r > 0.0 && r <= 10_000.0)
    {
        bail!("--rate must be in (0, 10000] Hz, got {r}");
    }
    if !(a.wait.is_finite() && a.wait > 0.0) {
        bail!(
            "--wait must be a positive number of seconds, got {}",
            a.wait
        );
    }
    let rec = Recording::open(&a.file)?;
    if let Some(d) = rec.damage() {
        eprintln!(
            "basepush latency: warning: {} is {d}; using what was read",
            a.file.display()
        );
    }
    let (plan, goal) = schedule(&rec, a.rate)?;
    let report = live::measure_live(&a, &plan, goal)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(r: &Value) {
    println!(
        "{} samples published, {} commands received over {:.1} s (load: {}, poll {} µs)",
        r["samples_published"],
        r["commands_received"],
        r["duration_s"].as_f64().unwrap_or(0.0),
        r["load"],
        r["poll_interval_us"]
    );
    for key in ["latency_us", "jitter_us"] {
        let p = &r[key];
        println!(
            "{key:>11}: p50 {} p90 {} p99 {} p99.9 {} max {} (n = {})",
            p["p50"], p["p90"], p["p99"], p["p99_9"], p["max"], p["count"]
        );
    }
    if let Some(files) = r["plots"].as_array() {
        for f in files {
            println!("{}", f.as_str().unwrap_or_default());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut v: Vec<u64> = (1..=1000).rev().collect();
        let p = Percentiles::of(&mut v).unwrap();
        assert_eq!(
            (p.count, p.p50, p.p90, p.p99, p.p999, p.max),
            (1000, 500, 900, 990, 999, 1000)
        );
        assert_eq!(Percentiles::of(&mut []), None);
    }

    #[test]
    fn latency_is_measured_from_the_newest_sample_before_the_cycle() {
        let published = [100, 200, 300];
        let cmd = |stamp| WheelCommand {
            stamp_ns: stamp,
            ..WheelCommand::default()
        };
        // A cycle at 250 could read the sample of 200; one at 50 had none.
        let commands = [
            (260, cmd(250)),
            (40, cmd(50)),
            (420, cmd(350)),
            (560, cmd(450)),
        ];
        let (lat, jit) = measure(&published, &commands);
        assert_eq!(lat, vec![60, 120, 260]);
        // Intervals: 40-260 saturates to 0, 380, 140; median 140.
        assert_eq!(jit, vec![140, 240, 0]);
    }

    #[test]
    fn histograms_count_everything() {
        let v = [0, 1000, 2000, 2999, 60_000];
        let h = histogram(&v, 60);
        assert_eq!(h.iter().map(|b| b.1).sum::<f64>(), 5.0);
        assert_eq!(h.len(), 60);
        assert_eq!(h[59].1, 1.0);
    }
}
