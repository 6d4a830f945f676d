//! Closed loops on `basepush eval`'s tasks: the eval episode (simulator truth, noise,
//! task logic, time limit) with our MPC or with a peer as the controller's push solver,
//! on `--jobs` threads, and their summary row.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use basepush_daemon::controller::ControllerConfig;
use basepush_daemon::mpc::MpcRequest;
use basepush_daemon::mpc::push_solver::PushSolver;

use super::peer::{ClosedLoopCounts, Pool};
use crate::cmd::eval::episode::{
    EpisodeResult, EpisodeSpec, PushSolverFactory, draw_task, run_episode_with, task_seed,
};

/// One finished episode.
#[derive(Debug)]
pub(super) struct Episode {
    /// The task's index in the run.
    pub(super) index: usize,
    /// What the eval episode gave.
    pub(super) result: EpisodeResult,
    /// Every MPC request of the episode and its simulated time, s (when recorded).
    pub(super) record: Vec<(MpcRequest, f64)>,
}

/// Runs tasks 0..`tasks` of `seed` on `jobs` threads. `pool` gives each thread its
/// peers (`None`: our MPC, as `basepush eval` runs it); `record` keeps the MPC
/// requests. One progress line per finished episode goes to stderr.
pub(super) fn run(
    spec: &EpisodeSpec,
    seed: u64,
    tasks: usize,
    jobs: usize,
    label: &str,
    record: bool,
    pool: &(dyn Fn() -> Option<Pool> + Sync),
) -> Result<Vec<Episode>> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Episode>>>> =
        Mutex::new((0..tasks).map(|_| None).collect());
    let t0 = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, tasks.max(1)) {
            scope.spawn(|| {
                let pool = pool();
                let make = |cfg: &ControllerConfig| -> Result<Box<dyn PushSolver>> {
                    match &pool {
                        Some(p) => p.solver(cfg),
                        None => bail!("no peer pool"),
                    }
                };
                let factory: Option<PushSolverFactory<'_>> = pool.as_ref().map(|_| &make as _);
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= tasks {
                        break;
                    }
                    let task = draw_task(spec, task_seed(seed, i as u64));
                    let mut rec = Vec::new();
                    let started = Instant::now();
                    let r =
                        run_episode_with(spec, &task, record.then_some(&mut rec), None, factory)
                            .map(|result| Episode {
                                index: i,
                                result,
                                record: rec,
                            });
                    let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if let Ok(e) = &r {
                        let (wall, total) = (started.elapsed(), t0.elapsed());
                        eprintln!(
                            "{}",
                            episode_line(label, (i, k, tasks), &e.result, wall, total)
                        );
                    }
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                }
            });
        }
    });
    collect(results, label, tasks)
}

/// The episodes in task order, or the first task's error.
fn collect(
    results: Mutex<Vec<Option<Result<Episode>>>>,
    label: &str,
    tasks: usize,
) -> Result<Vec<Episode>> {
    let results = results
        .into_inner()
        .map_err(|_| anyhow!("a worker thread panicked"))?;
    let mut eps = Vec::with_capacity(tasks);
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(e)) => eps.push(e),
            Some(Err(e)) => return Err(e.context(format!("{label}: task {i}"))),
            None => bail!("{label}: task {i} did not run"),
        }
    }
    Ok(eps)
}

/// The progress line of task `i`, the `k`th of `tasks` to finish.
fn episode_line(
    label: &str,
    (i, k, tasks): (usize, usize, usize),
    e: &EpisodeResult,
    wall: Duration,
    total: Duration,
) -> String {
    format!(
        "bench peers: {label:<26} task {i:3} ({k}/{tasks}) {} pos {:.3} m yaw {:4.1} deg, done@{} s, {} solves, {} fallbacks, losses {}, viol {}; {:.0} s wall ({:.0} s total)",
        if e.success { "ok  " } else { "FAIL" },
        e.final_pos_err,
        e.final_yaw_err_deg,
        e.time_to_goal_s
            .map_or_else(|| "-".to_string(), |t| format!("{t:.1}")),
        e.solve_ns.len(),
        e.fallbacks,
        e.contact_losses,
        e.violations,
        wall.as_secs_f64(),
        total.as_secs_f64(),
    )
}

/// Percentile by nearest rank (p in 0..=100) of sorted data; NaN when empty.
pub(super) fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// One solver's closed loop on the tasks.
#[derive(Debug, Clone)]
pub(super) struct Summary {
    /// The solver.
    pub(super) name: String,
    /// Tasks run.
    pub(super) tasks: usize,
    /// Successful episodes (`basepush eval`'s definition).
    pub(super) successes: usize,
    /// Median time to goal of the successful episodes, s.
    pub(super) median_time_s: f64,
    /// Contact losses, summed.
    pub(super) contact_losses: u64,
    /// Eq. 1 violations in contact, summed.
    pub(super) violations: u64,
    /// Push solves.
    pub(super) solves: usize,
    /// Solve time p50, µs.
    pub(super) p50_us: f64,
    /// Solve time p99, µs.
    pub(super) p99_us: f64,
    /// Cycles whose command was a fallback.
    pub(super) fallbacks: u64,
    /// Of those, solves that errored and solves that were not usable (peers only).
    pub(super) errors: Option<(u64, u64)>,
}

/// The summary of `eps` (the first `tasks` of them) under `name`.
pub(super) fn summarize(
    name: &str,
    eps: &[Episode],
    tasks: usize,
    counts: Option<&Arc<ClosedLoopCounts>>,
) -> Summary {
    let eps = &eps[..tasks.min(eps.len())];
    let mut times: Vec<f64> = eps
        .iter()
        .filter(|e| e.result.success)
        .filter_map(|e| e.result.time_to_goal_s)
        .collect();
    times.sort_by(f64::total_cmp);
    let mut solve: Vec<f64> = eps
        .iter()
        .flat_map(|e| e.result.solve_ns.iter().map(|&n| n as f64 / 1e3))
        .collect();
    solve.sort_by(f64::total_cmp);
    debug_assert!(eps.iter().enumerate().all(|(k, e)| e.index == k));
    Summary {
        name: name.into(),
        tasks: eps.len(),
        successes: eps.iter().filter(|e| e.result.success).count(),
        median_time_s: percentile(&times, 50.0),
        contact_losses: eps.iter().map(|e| e.result.contact_losses).sum(),
        violations: eps.iter().map(|e| e.result.violations).sum(),
        solves: solve.len(),
        p50_us: percentile(&solve, 50.0),
        p99_us: percentile(&solve, 99.0),
        fallbacks: eps.iter().map(|e| e.result.fallbacks).sum(),
        errors: counts.map(|c| {
            (
                c.errors.load(Ordering::Relaxed),
                c.unusable.load(Ordering::Relaxed),
            )
        }),
    }
}
