//! The open-loop part of `basepush bench peers`: each peer built per orientation,
//! its model checked against ours, and timed on the same segments of states.

use std::time::Instant;

use anyhow::Result;
use basepush_daemon::mpc::Mpc;
use basepush_dynamics::prediction::{Input, State};

use super::peer::{Kind, Peer, PyEnv, shift};
use super::states::Sample;

/// One row of the open-loop table.
pub(super) struct Timing {
    /// The solver.
    pub(super) name: String,
    /// Solve times, ns.
    pub(super) times: Vec<u64>,
    /// What the solver said of its solves.
    pub(super) status: String,
}

/// The open-loop part of one peer: build, model check, timing on the segments.
pub(super) fn open_loop(
    kind: Kind,
    cfg: &basepush_daemon::controller::ControllerConfig,
    env: Option<&PyEnv>,
    samples: &[Sample],
    segs: &[Vec<usize>],
    checks: &[(usize, State, Input)],
    ours: &Mpc,
) -> Result<Timing> {
    let label = kind.label();
    let mut peer = Peer::new(kind, cfg, env)?;
    let mut orientations: Vec<usize> = segs
        .iter()
        .map(|s| samples[s[0]].orientation)
        .chain(checks.iter().map(|c| c.0))
        .collect();
    orientations.sort_unstable();
    orientations.dedup();
    for &o in &orientations {
        let t0 = Instant::now();
        let build = peer.start(o)?;
        if kind != Kind::Open {
            println!(
                "{label}: NLP of orientation {o} built in {:.1} s (peer-reported {build:.1} s)",
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let mut worst: f64 = 0.0;
    for (o, x, u) in checks {
        let f = peer.step(*o, x, u)?;
        worst = worst.max((f - ours.model(*o).step(x, u)).amax());
    }
    println!(
        "model check {label}: max |f_peer − f_ours| = {worst:.2e} over {} samples",
        checks.len()
    );
    if worst.is_nan() || worst > 1e-8 {
        eprintln!("warning: {label}'s model differs from ours by {worst:.2e} (> 1e-8)");
    }
    let mut times = Vec::new();
    let (mut usable, mut solves, mut errors) = (0usize, 0usize, 0usize);
    let mut statuses: std::collections::BTreeMap<String, usize> = Default::default();
    for seg in segs {
        peer.reset();
        let mut warm = samples[seg[0]].warm.clone();
        for (k, &i) in seg.iter().enumerate() {
            solves += 1;
            match peer.solve(&samples[i].request(), &warm, k > 0) {
                Ok(s) => {
                    times.push(s.solve_ns);
                    usable += usize::from(s.usable);
                    *statuses.entry(s.status).or_default() += 1;
                    warm = shift(&s.inputs);
                }
                Err(e) => {
                    if errors == 0 {
                        eprintln!("{label}: open-loop solve failed: {e:#}");
                    }
                    errors += 1;
                    break;
                }
            }
        }
    }
    let mut status = format!("{usable}/{solves} {}", kind.usable_word());
    let seen: Vec<String> = statuses.iter().map(|(s, k)| format!("{s} x{k}")).collect();
    if kind != Kind::Open {
        status.push_str(&format!(" [{}]", seen.join(", ")));
    }
    if errors > 0 {
        status.push_str(&format!(", {errors} errors"));
    }
    Ok(Timing {
        name: label.into(),
        times,
        status,
    })
}
