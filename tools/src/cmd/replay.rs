//! `basepush replay run.mcap --check`: feeds the per-cycle inputs and clock that
//! `basepushd --record` wrote into the controller in-process, and compares every
//! output (command, task/contact state, counters, plan) with the recording, bit for bit.
//!
//! The comparison walks the lossless JSON forms of the recorded and the replayed
//! output side by side, so "equal" means equal bits for every number (NaN payloads
//! included). `solve_ns` is a wall-clock measurement and is not compared. The first
//! divergence is printed with its cycle, field and both values; exit status 1 then,
//! 0 when every cycle is identical.
//!
//! The replay uses the recorded clock (`now_ns`), never the wall clock, so a realtime
//! run replays like a lockstep one. The wall-clock solve budget a realtime daemon
//! gives the MPC is replaced by where the recorded solve stopped ([`replay_input`]):
//! QPs started and the interior-point iteration at which the deadline cut the last
//! one, so a budget-limited solve stops at the same place without any clock.
//! Before replaying it says so when the version or the configuration differs from the
//! recorded one. A recording with a hole in its cycle numbers (records the daemon's
//! telemetry ring dropped) cannot be replayed past the hole: the controller's state
//! there is unknown. The replay then stops at the gap and says so (exit 2) instead of
//! reporting the divergence that would follow.
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use basepush_daemon::config::Config;
use basepush_daemon::controller::{Controller, CycleInput, CycleOutput};
use basepush_daemon::mpc::SolveStops;
use basepush_daemon::runtime::law;
use basepush_daemon::runtime::telemetry::record::{input_of, output_record};
use basepush_recording::codec::JsonField;
use basepush_recording::{CycleRecord, Recording, RunInfo, Stamped};
use serde_json::Value;

/// Arguments of `basepush replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording made with `basepushd --record`.
    pub file: PathBuf,
    /// Compare every replayed output with the recording (the only mode so far).
    #[arg(long)]
    pub check: bool,
    /// Replay with this configuration instead of the recorded one.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Output fields that are measurements, not results: never compared.
const NOT_COMPARED: &[&str] = &["solve_ns"];

/// The first place two JSON trees differ: `(path, recorded, replayed)`.
fn first_difference(path: &str, a: &Value, b: &Value) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                if path.is_empty() && NOT_COMPARED.contains(&k.as_str()) {
                    continue;
                }
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(&p, va, vb) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, va.to_string(), "(missing)".into())),
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| first_difference(&format!("{path}[{i}]"), va, vb)),
        _ => {
            // Compare the texts, not the values: serde_json's number equality is float
            // equality (0.0 == -0.0), and the text is the lossless form of the bits.
            let (ta, tb) = (a.to_string(), b.to_string());
            (ta != tb).then(|| (path.to_owned(), ta, tb))
        }
    }
}

/// Where a replay first differs from its recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Divergence {
    /// The daemon's cycle number.
    pub cycle: u64,
    /// Position among the recorded cycles, from 0.
    pub index: usize,
    /// The output field, e.g. `plan.object[3].x`.
    pub field: String,
    /// Its recorded value.
    pub recorded: String,
    /// Its replayed value.
    pub replayed: String,
}

/// How a replay ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Every recorded cycle replayed bit for bit.
    Identical {
        /// Cycles compared.
        cycles: usize,
    },
    /// The first cycle whose output differs.
    Diverged(Divergence),
    /// The cycle numbers jump (records lost while recording): identical up to the
    /// gap, and nothing can be said after it.
    Gap {
        /// Cycles compared (all identical) before the gap.
        compared: usize,
        /// The cycle number that should have come next.
        expected: u64,
        /// The one that came.
        found: u64,
    },
}

/// The controller input a replay feeds for a recorded cycle: the same, with the
/// wall-clock solve budget replaced by where the recorded solve stopped. A budget
/// bounds the MPC by the wall clock; given to the replay it would make the replay
/// depend on the desk's clock and load. The recorded stop points (QPs started, the
/// interior-point iteration at which the deadline cut the last one) make the replayed
/// solve stop at exactly the same place, so budget-limited realtime cycles replay bit
/// for bit too. Lockstep cycles (no budget) replay as they are.
pub fn replay_input(c: &CycleRecord) -> CycleInput {
    let recorded = input_of(&c.input);
    let stops = recorded.solve_budget_ns.map(|_| SolveStops {
        qps: c.output.qps_started,
        cut: c.output.qp_cut,
        cut_at: c.output.qp_cut_at,
    });
    CycleInput {
        solve_budget_ns: None,
        solve_stops: stops,
        ..recorded
    }
}

/// Replays `cycles` through `ctrl` until the first divergence or gap.
pub fn replay(
    ctrl: &mut Controller,
    cycles: &[Stamped<CycleRecord>],
    progress: &mut dyn FnMut(usize),
) -> Outcome {
    let mut out = CycleOutput::default();
    let mut expected = 1u64;
    for (index, c) in cycles.iter().enumerate() {
        if c.msg.cycle != expected {
            return Outcome::Gap {
                compared: index,
                expected,
                found: c.msg.cycle,
            };
        }
        expected = expected.saturating_add(1);
        ctrl.cycle(&replay_input(&c.msg), &mut out);
        let replayed = output_record(&out).to_json();
        let recorded = c.msg.output.to_json();
        if let Some((field, recorded, replayed)) = first_difference("", &recorded, &replayed) {
            return Outcome::Diverged(Divergence {
                cycle: c.msg.cycle,
                index,
                field,
                recorded,
                replayed,
            });
        }
        progress(index + 1);
    }
    Outcome::Identical {
        cycles: cycles.len(),
    }
}

/// Builds the controller `config` describes.
pub fn controller_for(config: &Config, origin: &str) -> Result<Controller> {
    config
        .validate()
        .with_context(|| format!("the configuration of {origin} is invalid"))?;
    law::build(config).with_context(|| format!("cannot build the controller of {origin}"))
}

/// The first key where two configurations differ: `(key, recorded, given)`.
pub fn config_difference(recorded: &Config, given: &Config) -> Option<(String, String, String)> {
    let a = serde_json::to_value(recorded).ok()?;
    let b = serde_json::to_value(given).ok()?;
    first_difference("", &a, &b).or_else(|| {
        // Keys only the given one has (an option set there, absent in the recording).
        first_difference("", &b, &a).map(|(k, given, recorded)| (k, recorded, given))
    })
}

/// Runs `basepush replay`: exit 0 when identical, 1 at a divergence, 2 when the replay
/// could not run or not to the end (unreadable file, no per-cycle records, bad
/// configuration, a gap in the recording), so that scripts can tell "different" from
/// "could not compare".
pub fn run(a: Args) -> Result<ExitCode> {
    match check(a) {
        Ok(code) => Ok(code),
        Err(e) => {
            eprintln!("basepush replay: {e:#}");
            Ok(ExitCode::from(2))
        }
    }
}

/// Says how the replay's version and configuration differ from the recording's and
/// returns the configuration to replay with.
fn choose_config(a: &Args, recorded: Option<&RunInfo>) -> Result<Config> {
    let ours = env!("CARGO_PKG_VERSION");
    let our_rev = option_env!("BASEPUSH_GIT_REVISION").unwrap_or_default();
    let recorded_config = match recorded {
        Some(info) => {
            if info.version != ours {
                println!(
                    "note: recorded with basepushd {}, replaying with {ours}: differences may come from the version",
                    info.version
                );
            } else if !info.git_revision.is_empty()
                && !our_rev.is_empty()
                && info.git_revision != our_rev
            {
                println!(
                    "note: recorded at revision {}, replaying at {our_rev}: differences may come from the code",
                    info.git_revision
                );
            }
            if info.config_toml.trim().is_empty() {
                println!("note: the recording holds no configuration: replaying with the defaults");
                Config::default()
            } else {
                Config::from_toml_str(
                    &info.config_toml,
                    &format!("{} (recorded configuration)", a.file.display()),
                )
                .context("the recorded configuration does not parse with this version")?
            }
        }
        None => {
            println!(
                "note: the recording has no run info (version, configuration): replaying with the defaults"
            );
            Config::default()
        }
    };
    let Some(path) = &a.config else {
        return Ok(recorded_config);
    };
    let given = Config::load(path)?;
    match config_difference(&recorded_config, &given) {
        None => println!("note: {} is the recorded configuration", path.display()),
        Some((key, rec, giv))
            if recorded_config.controller_config() != given.controller_config() =>
        {
            println!(
                "note: replaying with {}, which differs from the recorded configuration: {key} is {giv} there, {rec} in the recording; differences may come from it",
                path.display()
            );
        }
        Some((key, rec, giv)) => println!(
            "note: {} differs from the recorded configuration only outside the controller ({key} is {giv} there, {rec} in the recording): the replay is unaffected",
            path.display()
        ),
    }
    Ok(given)
}

/// `--check`: replays the recording and reports whether it is identical.
fn check(a: Args) -> Result<ExitCode> {
    if !a.check {
        bail!(
            "say what to do: `basepush replay FILE --check` compares the replay with the recording"
        );
    }
    let (info, cycles) = read_recording(&a)?;
    let recorded = info.as_ref();
    let config = choose_config(&a, recorded)?;
    let origin = match &a.config {
        Some(p) => p.display().to_string(),
        None => format!("{} (recorded configuration)", a.file.display()),
    };
    let mut ctrl = controller_for(&config, &origin)?;
    if let Some(info) = recorded {
        println!(
            "replaying {} cycles of a {} run at {} ms (basepushd {}) on its recorded clock",
            cycles.len(),
            info.clock,
            info.period_ns as f64 / 1e6,
            info.version
        );
    }
    let outcome = replay_with_progress(&mut ctrl, &cycles);
    Ok(report(outcome, cycles.len()))
}

/// The first run info and the per-cycle records of `a.file`; an error when it holds
/// no cycle, since there is nothing to compare then.
fn read_recording(a: &Args) -> Result<(Option<RunInfo>, Vec<Stamped<CycleRecord>>)> {
    let rec = Recording::open(&a.file)?;
    if let Some(d) = rec.damage() {
        println!(
            "warning: {} is {d}; replaying the cycles read before it",
            a.file.display()
        );
    }
    let infos: Vec<Stamped<RunInfo>> = rec.decode_all()?;
    let cycles: Vec<Stamped<CycleRecord>> = rec.decode_all()?;
    if cycles.is_empty() {
        bail!(
            "{} holds no per-cycle records: record with `basepushd --record FILE`",
            a.file.display()
        );
    }
    Ok((infos.into_iter().next().map(|i| i.msg), cycles))
}

/// [`replay`] with a progress bar on a terminal.
fn replay_with_progress(ctrl: &mut Controller, cycles: &[Stamped<CycleRecord>]) -> Outcome {
    let bar = std::io::stdout().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(cycles.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("replay {bar:40} {pos}/{len} cycles")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let outcome = replay(ctrl, cycles, &mut |n| {
        if let Some(b) = &bar
            && n % 64 == 0
        {
            b.set_position(n as u64);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    outcome
}

/// Prints how the replay of `n_cycles` records ended; returns the exit status.
fn report(outcome: Outcome, n_cycles: usize) -> ExitCode {
    match outcome {
        Outcome::Diverged(d) => {
            println!(
                "DIVERGED at cycle {} (record {} of {}): {}: recorded {}, replayed {}",
                d.cycle,
                d.index + 1,
                n_cycles,
                d.field,
                d.recorded,
                d.replayed
            );
            ExitCode::FAILURE
        }
        Outcome::Gap {
            compared,
            expected,
            found,
        } => {
            let why = if found > expected {
                format!(
                    "{} cycles missing: the daemon dropped their records",
                    found - expected
                )
            } else {
                "cycle numbers out of order".to_owned()
            };
            println!(
                "GAP: the recording jumps from cycle {} to cycle {found} ({why}); the \
                 {compared} cycles before it replayed identical, nothing can be compared \
                 after it",
                expected.saturating_sub(1),
            );
            ExitCode::from(2)
        }
        Outcome::Identical { cycles } => {
            println!("identical: {cycles} cycles replayed bit for bit (solve times not compared)");
            ExitCode::SUCCESS
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_daemon::controller::CycleInput;
    use basepush_daemon::runtime::telemetry::record::input_record;
    use basepush_ipc_types::{ObjectState, Pose2, PushGoal, RobotState, TaskState};
    use basepush_recording::{CycleRecorder, OutputRecord, cycle_topic};

    /// A box ahead of the robot and a goal beyond it: the controller approaches,
    /// engages and pushes while the box creeps forward as if pushed.
    fn inputs(n: u64) -> Vec<CycleInput> {
        (0..n)
            .map(|k| {
                let t = k as f64 * 0.1;
                let bx = 1.0 + 0.05 * t;
                CycleInput {
                    now_ns: k * 100_000_000,
                    robot: Some(RobotState {
                        stamp_ns: k * 100_000_000,
                        seq: k,
                        pose: Pose2::new(bx - 0.9 + 0.02 * t, 0.01 * t.sin(), 0.02),
                        v: 0.1,
                        source: 1,
                        ..RobotState::default()
                    }),
                    object: Some(ObjectState {
                        stamp_ns: k * 100_000_000,
                        seq: k,
                        pose: Pose2::new(bx, 0.0, 0.0),
                        valid: 1,
                        source: 1,
                        ..ObjectState::default()
                    }),
                    goal: Some(PushGoal {
                        stamp_ns: 1,
                        seq: 1,
                        id: 1,
                        pose: Pose2::new(3.0, 0.3, 0.2),
                        pos_tolerance: 0.05,
                        yaw_tolerance: 0.1,
                    }),
                    // As a realtime daemon gives it; far too large to cut a solve, so
                    // the budget-less replay must match bit for bit.
                    solve_budget_ns: Some(5_000_000_000),
                    ..CycleInput::default()
                }
            })
            .collect()
    }

    fn record(path: &std::path::Path, inputs: &[CycleInput]) {
        let info = RunInfo {
            version: env!("CARGO_PKG_VERSION").into(),
            clock: "lockstep".into(),
            period_ns: 100_000_000,
            ..RunInfo::default()
        };
        let mut w = CycleRecorder::create(path, "replaytest", &info).unwrap();
        let mut ctrl = controller_for(&Config::default(), "test").unwrap();
        let mut out = CycleOutput::default();
        for (k, i) in inputs.iter().enumerate() {
            ctrl.cycle(i, &mut out);
            w.cycle(&CycleRecord {
                cycle: k as u64 + 1,
                read_ns: i.now_ns,
                input: input_record(i),
                output: output_record(&out),
                ..CycleRecord::default()
            })
            .unwrap();
        }
        w.finish().unwrap();
    }

    fn cycles(path: &std::path::Path) -> Vec<Stamped<CycleRecord>> {
        Recording::open(path)
            .unwrap()
            .decode(&cycle_topic("replaytest"))
            .unwrap()
    }

    #[test]
    fn a_recording_replays_identical_and_a_changed_input_is_caught_at_its_cycle() {
        let dir = std::env::temp_dir().join(format!("basepush-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let ins = inputs(80);
        record(&path, &ins);
        let recorded = cycles(&path);
        assert_eq!(recorded.len(), 80);
        // The run exercises more than idling: the controller works on the goal and its
        // commands change from cycle to cycle.
        assert!(
            recorded
                .iter()
                .all(|c| c.msg.output.task != TaskState::Idle.code())
        );
        let commands: std::collections::BTreeSet<(u64, u64)> = recorded
            .iter()
            .map(|c| (c.msg.output.v.to_bits(), c.msg.output.omega.to_bits()))
            .collect();
        assert!(commands.len() > 10, "{}", commands.len());

        let mut ctrl = controller_for(&Config::default(), "test").unwrap();
        let mut seen = 0;
        assert_eq!(
            replay(&mut ctrl, &recorded, &mut |n| seen = n),
            Outcome::Identical { cycles: 80 }
        );
        assert_eq!(seen, 80);

        // The same run with one input value changed at record 50.
        let mut tampered = recorded.clone();
        let r = tampered[50].msg.input.robot.as_mut().unwrap();
        r.pose.y += 0.05;
        let mut ctrl = controller_for(&Config::default(), "test").unwrap();
        let Outcome::Diverged(d) = replay(&mut ctrl, &tampered, &mut |_| {}) else {
            panic!("the change must show");
        };
        assert_eq!((d.index, d.cycle), (50, 51), "{d:?}");
        assert_ne!(d.recorded, d.replayed);

        // A record missing (dropped by the daemon's ring) is a gap, not a divergence,
        // even though the cycles after it would diverge.
        let mut holed = recorded.clone();
        holed.remove(30);
        let mut ctrl = controller_for(&Config::default(), "test").unwrap();
        assert_eq!(
            replay(&mut ctrl, &holed, &mut |_| {}),
            Outcome::Gap {
                compared: 30,
                expected: 31,
                found: 32
            }
        );
    }

    #[test]
    fn a_different_configuration_is_named_by_its_first_key() {
        let rec = Config::default();
        assert_eq!(config_difference(&rec, &rec.clone()), None);
        let mut given = rec.clone();
        given.mpc.horizon = 12;
        let (key, a, b) = config_difference(&rec, &given).unwrap();
        assert_eq!(
            (key.as_str(), a.as_str(), b.as_str()),
            ("mpc.horizon", "30", "12")
        );
        let mut given = rec.clone();
        given.runtime.record = Some("x.mcap".into());
        let (key, _, b) = config_difference(&rec, &given).unwrap();
        assert_eq!((key.as_str(), b.as_str()), ("runtime.record", "\"x.mcap\""));
        assert_eq!(rec.controller_config(), given.controller_config());
    }

    #[test]
    fn differences_name_the_field_and_skip_measurements() {
        let a = OutputRecord::default();
        let mut b = a;
        b.solve_ns = 99;
        assert_eq!(first_difference("", &a.to_json(), &b.to_json()), None);
        b.plan.object[3].x = -0.0;
        let (field, rec, rep) = first_difference("", &a.to_json(), &b.to_json()).unwrap();
        assert_eq!(field, "plan.object[3].x");
        assert_eq!((rec.as_str(), rep.as_str()), ("0.0", "-0.0"));
        let mut c = a;
        c.cost = f64::from_bits(0x7ff8_0000_0000_0001);
        b = a;
        b.cost = f64::NAN;
        let (field, _, _) = first_difference("", &c.to_json(), &b.to_json()).unwrap();
        assert_eq!(field, "cost");
    }
}
