//! `basepush eval`: closed-loop evaluation episodes, the simulator's truth against the
//! controller, both in-process and in lockstep (see [`episode`] for the task
//! distribution, the success definition and the violation checks).
//!
//! The controller side is `basepushd`'s own loop body (validation, staleness, stop
//! ramps, the task machine and the MPC, the HAL's limiter), so an episode's command
//! stream is the one `basepush-sim --mode lockstep` + `basepushd --lockstep` produce
//! for the same task: `--task I --print-task` prints the flags that run task `I` of
//! the seed through the processes, `--commands-out` writes the episode's commands in
//! the format of `basepush-sim --commands-out`.
//!
//! Task `i` of a run with seed S uses the seed splitmix64(S, i), so results do not
//! depend on `--jobs` (threads take tasks from a shared counter, results are stored
//! by index). Solve times are wall-clock and do vary.

pub mod episode;
pub mod ideal;
pub mod phases;

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use basepush_daemon::controller::ControllerConfig;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{COMMAND_LOG_HEADER, CommandLine};
use basepush_ipc_types::WheelCommand;
use serde_json::json;

use episode::{
    EpisodeResult, EpisodeSpec, GOAL_POS_TOL, GOAL_YAW_TOL_DEG, draw_task, process_args,
    run_episode_logged, task_seed,
};

/// Arguments of `basepush eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of tasks.
    #[arg(long, default_value_t = 20)]
    pub tasks: usize,
    /// Seed of the task distribution and the sensor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Base scenario (box, robot, sensors, simulation step).
    #[arg(long, default_value = "config/scenarios/tiago-box.toml")]
    pub scenario: PathBuf,
    /// A basepushd configuration whose `[mpc]` and `[controller]` tables (and
    /// `runtime.period_s`) the controller runs with instead of the defaults (to
    /// evaluate a tuning; the box and the base still come from the task and scenario).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Also draw box mass 1–10 kg, μ 0.2–0.6, sides 0.3–0.9 m.
    #[arg(long)]
    pub randomize: bool,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Simulated time limit per task, s.
    #[arg(long, default_value_t = 90.0)]
    pub time_limit: f64,
    /// Where to write the JSON report.
    #[arg(long, required_unless_present_any = ["print_task", "export_task"])]
    pub out: Option<PathBuf>,
    /// Print one line per task to stderr.
    #[arg(long)]
    pub verbose: bool,
    /// Run only task I of the seed (the report covers that task alone).
    #[arg(long, value_name = "I")]
    pub task: Option<usize>,
    /// With --task: print the task as JSON (its seed, poses, goal, and the
    /// basepush-sim and basepushd flags and configuration that run it through the
    /// processes, bit for bit) and exit without running it.
    #[arg(long, requires = "task")]
    pub print_task: bool,
    /// With --task: write that JSON to DIR/task.json, the basepush-sim flags one per
    /// line to DIR/sim.args (with `--duration`: the time limit, so the simulator
    /// ends the run by itself) and the basepushd configuration to DIR/basepushd.toml
    /// (run `basepushd --config DIR/basepushd.toml --lockstep` and `basepush-sim
    /// $(cat DIR/sim.args)`); then run the task if --out is given, else exit.
    #[arg(long, requires = "task", value_name = "DIR")]
    pub export_task: Option<PathBuf>,
    /// With --task: write the episode's wheel commands, one line per tick, in the
    /// format of `basepush-sim --commands-out`.
    #[arg(long, requires = "task", value_name = "FILE")]
    pub commands_out: Option<PathBuf>,
}

/// Writes wheel commands in the format of `basepush-sim --commands-out`: a header,
/// then per command `seq stamp_ns mode left_bits right_bits left right`, the bits
/// as 16 hex digits of the IEEE-754 doubles.
fn write_commands(path: &std::path::Path, cmds: &[WheelCommand]) -> Result<()> {
    let mut text = format!("{COMMAND_LOG_HEADER}\n");
    for c in cmds {
        text.push_str(&format!("{}\n", CommandLine(c)));
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The task JSON of `--print-task`, and how to run the task through the processes.
fn task_json(
    args: &Args,
    spec: &EpisodeSpec,
    index: usize,
) -> Result<(serde_json::Value, episode::ProcessArgs)> {
    let task = draw_task(spec, task_seed(args.seed, index as u64));
    let p = process_args(spec, &task, &args.scenario)?;
    let b = task.body;
    let v = json!({
        "index": index,
        "run_seed": args.seed,
        "seed": task.seed,
        "robot": task.robot,
        "box_pose": task.box_pose,
        "goal": task.goal,
        "goal_pos_tolerance_m": GOAL_POS_TOL,
        "goal_yaw_tolerance_deg": GOAL_YAW_TOL_DEG,
        "box": { "mass": b.mass, "depth": b.depth, "width": b.width, "mu": b.mu },
        "time_limit_s": args.time_limit,
        "sim_args": p.sim,
        "daemon_args": p.daemon,
        "daemon_config": p.config_toml,
    });
    Ok((v, p))
}

/// `--print-task` and `--export-task`.
fn show_task(args: &Args, spec: &EpisodeSpec, index: usize) -> Result<()> {
    let (v, p) = task_json(args, spec, index)?;
    let text = serde_json::to_string_pretty(&v).context("serialising the task")? + "\n";
    if args.print_task {
        print!("{text}");
    }
    if let Some(dir) = &args.export_task {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let write = |name: &str, body: String| {
            let path = dir.join(name);
            std::fs::write(&path, body).with_context(|| format!("writing {}", path.display()))
        };
        write("task.json", text)?;
        // the exported run ends by itself after the episode's time limit
        // (a whole number of periods, as the episode runs: the limit rounded up)
        let dt = spec.controller.dt;
        let ticks = (args.time_limit / dt).ceil();
        let whole = ((args.time_limit / dt).round() * dt - args.time_limit).abs() < 1e-9;
        let duration = if whole { args.time_limit } else { ticks * dt };
        let mut sim = p.sim.clone();
        sim.extend(["--duration".into(), format!("{duration}")]);
        write("sim.args", sim.join("\n") + "\n")?;
        write("basepushd.toml", p.config_toml)?;
    }
    Ok(())
}

/// Percentile by nearest rank (p in 0..=100) of sorted data; NaN when empty.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn stats(v: Vec<f64>, hi: f64) -> serde_json::Value {
    let s = sorted(v);
    json!({ "p50": num(percentile(&s, 50.0)), format!("p{hi}"): num(percentile(&s, hi)),
            "max": num(s.last().copied().unwrap_or(f64::NAN)) })
}

fn num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// Runs the evaluation.
pub fn run(args: Args) -> Result<ExitCode> {
    check_args(&args)?;
    let spec = episode_spec(&args)?;
    if args.print_task && args.out.is_some() {
        bail!("--print-task prints the task and exits: leave out --out");
    }
    if (args.print_task || args.export_task.is_some())
        && let Some(i) = args.task
    {
        show_task(&args, &spec, i)?;
    }
    let Some(out_path) = args.out.clone() else {
        if args.print_task || args.export_task.is_some() {
            return Ok(ExitCode::SUCCESS);
        }
        bail!("--out is required to run the evaluation");
    };

    let indices: Vec<usize> = match args.task {
        Some(i) => vec![i],
        None => (0..args.tasks).collect(),
    };
    let (eps, command_log) = run_tasks(&args, &spec, &indices)?;
    if let Some(path) = &args.commands_out {
        write_commands(path, &command_log)?;
    }
    let summary = Summary::of(&eps);
    let report = report_json(&args, &summary, &eps);
    let text = serde_json::to_string_pretty(&report).context("serialising the report")?;
    std::fs::write(&out_path, text + "\n")
        .with_context(|| format!("writing {}", out_path.display()))?;
    println!("{}", summary.line(&out_path));
    Ok(ExitCode::SUCCESS)
}

/// Rejects counts and limits that would make an empty or endless run.
fn check_args(args: &Args) -> Result<()> {
    if args.tasks == 0 {
        bail!("--tasks must be at least 1");
    }
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        bail!(
            "--time-limit must be a positive number of seconds, got {}",
            args.time_limit
        );
    }
    Ok(())
}

/// The scenario and the controller (the defaults, or `--config`'s tuning) every task
/// of the run shares.
fn episode_spec(args: &Args) -> Result<EpisodeSpec> {
    let scenario = Scenario::load(&args.scenario)
        .with_context(|| format!("loading the scenario {}", args.scenario.display()))?;
    Ok(EpisodeSpec {
        scenario,
        randomize: args.randomize,
        time_limit_s: args.time_limit,
        controller: tuning(args.config.as_deref())?,
    })
}

/// The controller's defaults, or with `config` (a basepushd configuration) its
/// `[mpc]` and `[controller]` tables and `runtime.period_s`: the tuning `--config`
/// selects (here and in `basepush bench mpc`).
pub fn tuning(config: Option<&std::path::Path>) -> Result<ControllerConfig> {
    let mut controller = ControllerConfig::default();
    if let Some(path) = config {
        let c = basepush_daemon::config::Config::load(path)
            .and_then(|c| c.validate().map(|()| c))
            .with_context(|| format!("loading the configuration {}", path.display()))?;
        controller.mpc = c.mpc.clone();
        controller.task = c.controller;
        controller.dt = c.runtime.period_s;
    }
    Ok(controller)
}

/// A progress bar on a terminal; hidden otherwise, so that logs stay clean.
fn progress_bar(n_tasks: usize) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(n_tasks as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} tasks {msg}",
    ) {
        b.set_style(style);
    }
    b
}

/// What the worker threads share: the tasks to take, where to put the results.
struct Workers<'a> {
    args: &'a Args,
    spec: &'a EpisodeSpec,
    indices: &'a [usize],
    bar: indicatif::ProgressBar,
    next: AtomicUsize,
    succeeded: AtomicUsize,
    results: Mutex<Vec<Option<Result<EpisodeResult>>>>,
    command_log: Mutex<Vec<WheelCommand>>,
}

/// Runs the tasks `indices` on `--jobs` threads; the episodes come back in the order
/// of `indices` whatever thread ran them, with the commands of the last one (with
/// `--commands-out` there is one task).
fn run_tasks(
    args: &Args,
    spec: &EpisodeSpec,
    indices: &[usize],
) -> Result<(Vec<EpisodeResult>, Vec<WheelCommand>)> {
    let n_tasks = indices.len();
    let workers = Workers {
        args,
        spec,
        indices,
        bar: progress_bar(n_tasks),
        next: AtomicUsize::new(0),
        succeeded: AtomicUsize::new(0),
        results: Mutex::new((0..n_tasks).map(|_| None).collect()),
        command_log: Mutex::new(Vec::new()),
    };
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(n_tasks) {
            scope.spawn(|| workers.work());
        }
    });
    workers.bar.finish_and_clear();
    let results = workers
        .results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker thread panicked"))?;
    let mut eps = Vec::with_capacity(n_tasks);
    for (slot, r) in results.into_iter().enumerate() {
        let i = indices[slot];
        match r {
            Some(Ok(e)) => eps.push(e),
            Some(Err(e)) => return Err(e.context(format!("task {i}"))),
            None => bail!("task {i} did not run"),
        }
    }
    let log = if args.commands_out.is_some() {
        workers
            .command_log
            .into_inner()
            .map_err(|_| anyhow::anyhow!("a worker thread panicked"))?
    } else {
        Vec::new()
    };
    Ok((eps, log))
}

impl Workers<'_> {
    /// One thread's loop: takes the next task until none is left.
    fn work(&self) {
        loop {
            let slot = self.next.fetch_add(1, Ordering::Relaxed);
            if slot >= self.indices.len() {
                break;
            }
            self.run_slot(slot);
        }
    }

    /// Runs the task of `slot` and files its result.
    fn run_slot(&self, slot: usize) {
        let args = self.args;
        let i = self.indices[slot];
        let task = draw_task(self.spec, task_seed(args.seed, i as u64));
        let mut log = Vec::new();
        let r = run_episode_logged(
            self.spec,
            &task,
            None,
            args.commands_out.is_some().then_some(&mut log),
        );
        if args.commands_out.is_some()
            && let Ok(mut l) = self.command_log.lock()
        {
            *l = log;
        }
        if args.verbose
            && let Ok(e) = &r
        {
            self.bar
                .suspend(|| eprintln!("{}", verbose_line(i, e, &task)));
        }
        if r.as_ref().is_ok_and(|e| e.success) {
            self.succeeded.fetch_add(1, Ordering::Relaxed);
        }
        if let Ok(mut v) = self.results.lock() {
            v[slot] = Some(r);
        }
        self.bar.inc(1);
        let done = self.bar.position().max(1);
        self.bar.set_message(format!(
            "success {:.0}%",
            100.0 * self.succeeded.load(Ordering::Relaxed) as f64 / done as f64
        ));
    }
}

/// `--verbose`'s line for task `i`.
fn verbose_line(i: usize, e: &EpisodeResult, task: &episode::Task) -> String {
    format!(
        "task {i:3} seed {:20} {} pos {:.3} m yaw {:5.2} deg t {:5.1} s done@{:?} losses {} viol {}+{} touches {} state {:?} goal ({:.2},{:.2},{:.2}) robot ({:.2},{:.2},{:.2}) {}",
        e.seed,
        if e.success { "ok  " } else { "FAIL" },
        e.final_pos_err,
        e.final_yaw_err_deg,
        e.duration_s,
        e.time_to_goal_s,
        e.contact_losses,
        e.violations,
        e.release_violations,
        e.approach_touches,
        e.final_state,
        task.goal[0],
        task.goal[1],
        task.goal[2],
        task.robot[0],
        task.robot[1],
        task.robot[2],
        phases::verbose(e),
    )
}

/// The run's totals and distributions, shared by the report and the summary line.
struct Summary {
    n: usize,
    successes: usize,
    success_rate: f64,
    /// Times to goal of the successful episodes, sorted.
    times: Vec<f64>,
    /// Every MPC solve time of the run in µs, sorted.
    solve_us: Vec<f64>,
    contact_losses: u64,
    violations: u64,
    release_violations: u64,
    touches: u64,
    misses: u64,
    fallbacks: u64,
    failed: Vec<u64>,
}

impl Summary {
    fn of(eps: &[EpisodeResult]) -> Self {
        let n = eps.len();
        let successes = eps.iter().filter(|e| e.success).count();
        let times = sorted(
            eps.iter()
                .filter(|e| e.success)
                .filter_map(|e| e.time_to_goal_s)
                .collect(),
        );
        let solve_us = sorted(
            eps.iter()
                .flat_map(|e| e.solve_ns.iter().map(|&s| s as f64 / 1e3))
                .collect(),
        );
        Self {
            n,
            successes,
            success_rate: successes as f64 / n as f64,
            times,
            solve_us,
            contact_losses: eps.iter().map(|e| e.contact_losses).sum(),
            violations: eps.iter().map(|e| e.violations).sum(),
            release_violations: eps.iter().map(|e| e.release_violations).sum(),
            touches: eps.iter().map(|e| e.approach_touches).sum(),
            misses: eps.iter().map(|e| e.deadline_misses).sum(),
            fallbacks: eps.iter().map(|e| e.fallbacks).sum(),
            failed: eps.iter().filter(|e| !e.success).map(|e| e.seed).collect(),
        }
    }

    fn solve_max(&self) -> f64 {
        self.solve_us.last().copied().unwrap_or(f64::NAN)
    }

    /// The line printed at the end of the run.
    fn line(&self, out_path: &std::path::Path) -> String {
        let (n, successes) = (self.n, self.successes);
        let (contact_losses, violations) = (self.contact_losses, self.violations);
        let (release_violations, touches, misses) =
            (self.release_violations, self.touches, self.misses);
        format!(
            "eval: {successes}/{n} succeeded ({:.1}%), time to goal p50/p95 {:.1}/{:.1} s, contact losses {contact_losses}, violations {violations} (+{release_violations} while releasing), approach touches {touches}, solve p50/p99/max {:.0}/{:.0}/{:.0} us, deadline misses {misses} -> {}",
            100.0 * self.success_rate,
            percentile(&self.times, 50.0),
            percentile(&self.times, 95.0),
            percentile(&self.solve_us, 50.0),
            percentile(&self.solve_us, 99.0),
            self.solve_max(),
            out_path.display()
        )
    }
}

/// The JSON report of `--out`.
fn report_json(args: &Args, s: &Summary, eps: &[EpisodeResult]) -> serde_json::Value {
    let mut report = json!({
        "tasks": s.n,
        "seed": args.seed,
        "randomize": args.randomize,
        "time_limit_s": args.time_limit,
        "success_definition": "true box within 0.05 m and 5 deg of the goal at the end of the episode (controller done or given up and box at rest, or the time limit), no Eq. 1 violation in contact, no approach touch",
        "success_rate": s.success_rate,
        "median_time_to_goal_s": num(percentile(&s.times, 50.0)),
        "time_to_goal_s": {
            "p50": num(percentile(&s.times, 50.0)),
            "p95": num(percentile(&s.times, 95.0)),
            "max": num(s.times.last().copied().unwrap_or(f64::NAN)),
        },
        "contact_losses": s.contact_losses,
        "constraint_violations": s.violations,
        "release_violations": s.release_violations,
        "approach_touches": s.touches,
        "final_pos_err_m": stats(eps.iter().map(|e| e.final_pos_err).collect(), 95.0),
        "final_yaw_err_deg": stats(eps.iter().map(|e| e.final_yaw_err_deg).collect(), 95.0),
        "solve_us": {
            "p50": num(percentile(&s.solve_us, 50.0)),
            "p99": num(percentile(&s.solve_us, 99.0)),
            "max": num(s.solve_max()),
        },
        "mpc_solves": s.solve_us.len(),
        "mpc_fallbacks": s.fallbacks,
        "deadline_misses": s.misses,
        "failed_seeds": s.failed,
    });
    if let Some(m) = report.as_object_mut() {
        m.extend(phases::report_keys(eps));
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tuning_file_replaces_the_controller_tables_and_a_bad_one_is_refused() {
        assert_eq!(tuning(None).unwrap(), ControllerConfig::default());
        let dir = std::env::temp_dir().join(format!("eval-tuning-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(
            &good,
            "[runtime]\nperiod_s = 0.01\n[mpc]\npath_turn_rate = 0.4\n[controller]\nstall_cycles = 400\n",
        )
        .unwrap();
        let c = tuning(Some(&good)).unwrap();
        assert_eq!(c.mpc.path_turn_rate, 0.4);
        assert_eq!(c.task.stall_cycles, 400);
        assert_eq!(c.dt, 0.01);
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, "[mpc]\nhorizon = 0\n").unwrap();
        let err = format!("{:#}", tuning(Some(&bad)).unwrap_err());
        assert!(err.contains("bad.toml") && err.contains("horizon"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
