//! The benchmark's initial states: the MPC requests of our closed-loop eval episodes,
//! their timing segments, a states file (`--save-states`, `--states`), and our own
//! shifted plan at each segment's start (the first warm start of every peer there).

use std::path::Path;

use anyhow::{Context, Result, bail};
use basepush_daemon::mpc::ocp::Target;
use basepush_daemon::mpc::{Mpc, MpcRequest};
use basepush_dynamics::prediction::{Input, State};
use serde::{Deserialize, Serialize};

use super::peer::shift;

/// What a states file says it is.
const FORMAT: &str = "basepush bench peers states v2";

/// One recorded MPC call of our closed loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Sample {
    /// Index of the task in the run.
    pub(super) task: usize,
    /// Simulated time of the call, s.
    pub(super) t: f64,
    /// 0: the box as given; 1: depth and width swapped.
    pub(super) orientation: usize,
    /// The state on the contact manifold of `orientation`.
    pub(super) x0: [f64; 11],
    /// The goal in the same frame (x, y, θ).
    pub(super) goal: [f64; 3],
    /// Where the push's path started (the request's `path_start`).
    #[serde(default)]
    pub(super) path_start: Option<[f64; 3]>,
    /// The contact reference (the request's `yc_ref`).
    #[serde(default)]
    pub(super) yc_ref: f64,
    /// The input applied the cycle before.
    pub(super) u_prev: [f64; 2],
    /// Our shifted plan at this state when it starts a timing segment (else empty).
    #[serde(skip)]
    pub(super) warm: Vec<Input>,
}

impl Sample {
    /// A recorded request (its budget and recorded stops dropped: every solver here
    /// runs without a clock).
    pub(super) fn from_request(task: usize, t: f64, r: &MpcRequest) -> Self {
        let mut x0 = [0.0; 11];
        x0.copy_from_slice(r.x0.as_slice());
        Self {
            task,
            t,
            orientation: r.orientation,
            x0,
            goal: [r.target.x, r.target.y, r.target.theta],
            path_start: r.path_start,
            yc_ref: r.yc_ref,
            u_prev: [r.u_prev[0], r.u_prev[1]],
            warm: Vec::new(),
        }
    }

    /// The request as the controller made it, without budget.
    pub(super) fn request(&self) -> MpcRequest {
        MpcRequest {
            orientation: self.orientation,
            x0: State::from_column_slice(&self.x0),
            target: Target {
                x: self.goal[0],
                y: self.goal[1],
                theta: self.goal[2],
            },
            path_start: self.path_start,
            yc_ref: self.yc_ref,
            u_prev: Input::new(self.u_prev[0], self.u_prev[1]),
            budget_ns: None,
            stops: None,
            now_ns: 0,
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct StatesFile {
    format: String,
    seed: u64,
    tasks: usize,
    scenario: String,
    samples: Vec<Sample>,
}

/// Writes `samples` (recorded from `tasks` tasks of `seed` on `scenario`) as JSON.
pub(super) fn save(
    path: &Path,
    seed: u64,
    tasks: usize,
    scenario: &Path,
    samples: &[Sample],
) -> Result<()> {
    let f = StatesFile {
        format: FORMAT.into(),
        seed,
        tasks,
        scenario: scenario.display().to_string(),
        samples: samples.to_vec(),
    };
    let text = serde_json::to_string(&f).context("serialising the states")?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Reads a file written by [`save`]: the samples, and the seed and task count they
/// were recorded with.
pub(super) fn load(path: &Path) -> Result<(Vec<Sample>, u64, usize)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let f: StatesFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a states file of `basepush bench peers --save-states`",
            path.display()
        )
    })?;
    if f.format != FORMAT {
        bail!(
            "{}: format {:?}, expected {FORMAT:?} (record it again with --save-states)",
            path.display(),
            f.format
        );
    }
    if f.samples.is_empty() {
        bail!("{}: no states", path.display());
    }
    if let Some(s) = f.samples.iter().find(|s| s.orientation > 1) {
        bail!(
            "{}: orientation {} (0 or 1 expected)",
            path.display(),
            s.orientation
        );
    }
    Ok((f.samples, f.seed, f.tasks))
}

/// For each sample, the index of the first sample of its push: consecutive calls of
/// one task and orientation, one control period apart (the controller resets its
/// solver whenever a push begins).
fn push_starts(samples: &[Sample], dt: f64) -> Vec<usize> {
    let mut starts = Vec::with_capacity(samples.len());
    for (i, s) in samples.iter().enumerate() {
        let continues = i > 0 && {
            let p = &samples[i - 1];
            p.task == s.task && p.orientation == s.orientation && (s.t - p.t - dt).abs() < 1e-6
        };
        starts.push(if continues { starts[i - 1] } else { i });
    }
    starts
}

/// Timing segments: `len` consecutive calls inside one push, `per_task` per task spread
/// over its calls (fewer when its pushes are short). Returns the segments (sample
/// indices) and the push start of each sample.
pub(super) fn segments(
    samples: &[Sample],
    len: usize,
    per_task: usize,
    dt: f64,
) -> (Vec<Vec<usize>>, Vec<usize>) {
    let starts = push_starts(samples, dt);
    let mut segs: Vec<Vec<usize>> = Vec::new();
    let mut tasks: Vec<usize> = samples.iter().map(|s| s.task).collect();
    tasks.dedup();
    for t in tasks {
        // segment starts whose `len` calls lie in one push of task t
        let valid: Vec<usize> = (0..samples.len())
            .filter(|&i| {
                samples[i].task == t && i + len <= samples.len() && starts[i + len - 1] == starts[i]
            })
            .collect();
        let mut last_end = 0;
        for k in 0..per_task {
            let Some(&i) = valid.get((valid.len().saturating_sub(1)) * (k + 1) / (per_task + 1))
            else {
                break;
            };
            if i < last_end {
                continue;
            }
            segs.push((i..i + len).collect());
            last_end = i + len;
        }
    }
    (segs, starts)
}

/// Replays our MPC from each segment's push start up to the segment's end: stores our
/// shifted plan at the segment's first state in that sample's `warm` (at a push start
/// our push-start template, [`Mpc::push_start_inputs`], which our MPC starts from
/// too), and returns our solve times on the segments' states, ns.
pub(super) fn our_warm_starts(
    mpc: &mut Mpc,
    samples: &mut [Sample],
    segs: &[Vec<usize>],
    starts: &[usize],
) -> Vec<u64> {
    let mut times = Vec::new();
    for seg in segs {
        let (first, last) = (seg[0], seg[seg.len() - 1]);
        let start = starts[first];
        mpc.reset();
        for (i, s) in samples.iter_mut().enumerate().take(last + 1).skip(start) {
            if i == first {
                s.warm = if i == start {
                    mpc.push_start_inputs().to_vec()
                } else {
                    shift(mpc.plan_inputs())
                };
            }
            let r = mpc.solve(&s.request());
            if i >= first {
                times.push(r.solve_ns);
            }
        }
    }
    times
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(task: usize, t: f64, orientation: usize) -> Sample {
        Sample {
            task,
            t,
            orientation,
            x0: [0.0; 11],
            goal: [0.0; 3],
            path_start: None,
            yc_ref: 0.0,
            u_prev: [0.0; 2],
            warm: Vec::new(),
        }
    }

    #[test]
    fn segments_stay_inside_one_push() {
        // task 0: a push of 4 calls, a gap (re-approach), a push of 6 on the other face
        let mut s: Vec<Sample> = (0..4).map(|k| sample(0, 1.0 + 0.1 * k as f64, 0)).collect();
        s.extend((0..6).map(|k| sample(0, 5.0 + 0.1 * k as f64, 1)));
        // task 1: one push of 3 calls, shorter than a segment
        s.extend((0..3).map(|k| sample(1, 2.0 + 0.1 * k as f64, 0)));
        let (segs, starts) = segments(&s, 5, 2, 0.1);
        assert_eq!(starts[3], 0);
        assert_eq!(starts[4], 4);
        assert_eq!(starts[9], 4);
        assert_eq!(starts[10], 10);
        assert!(!segs.is_empty());
        for seg in &segs {
            assert_eq!(seg.len(), 5);
            assert!(seg.iter().all(|&i| starts[i] == starts[seg[0]]), "{seg:?}");
        }
    }

    #[test]
    fn a_states_file_reads_back() {
        let dir = std::env::temp_dir().join(format!("bench-peers-states-{}", std::process::id()));
        let mut s = vec![sample(0, 1.0, 1), sample(0, 1.1, 1)];
        s[1].x0[3] = 0.123_456_789_012_345_67;
        if let Err(e) = save(&dir, 7, 1, Path::new("x.toml"), &s) {
            panic!("save: {e:#}");
        }
        let (back, seed, tasks) = match load(&dir) {
            Ok(v) => v,
            Err(e) => panic!("load: {e:#}"),
        };
        let _ = std::fs::remove_file(&dir);
        assert_eq!((seed, tasks, back.len()), (7, 1, 2));
        assert_eq!(back[1].orientation, 1);
        assert_eq!(back[1].x0[3].to_bits(), s[1].x0[3].to_bits());
    }
}
