//! `basepush replay run.mcap --check`: feeds the per-cycle inputs and clock that
//! `basepushd --record` wrote into the controller in-process, and compares every
//! output (command, task/contact state, counters, plan) with the recording, bit for bit.
//!
//! The comparison walks the lossless JSON forms of the recorded and the replayed
//! output side by side, so "equal" means equal bits for every number (NaN payloads
//! included). `solve_ns` is a wall-clock measurement and is not compared. The first
//! divergence is printed with its cycle, field and both values; exit status 1 then,
//! 0 when every cycle is identical.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use basepush_daemon::config::Config;
use basepush_daemon::controller::{
    CommandModeCode, ContactStateCode, Controller, CycleInput, CycleOutput, SafeStopReasonCode,
    TaskStateCode,
};
use basepush_daemon::runtime::law::controller_config;
use basepush_ipc_types::{CommandMode, ContactState, SafeStopReason, TaskState};
use basepush_recording::codec::JsonField;
use basepush_recording::{CycleRecord, InputRecord, OutputRecord, Recording, RunInfo, Stamped};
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

/// The controller's input as recorded.
pub fn input_of(r: &InputRecord) -> CycleInput {
    CycleInput {
        now_ns: r.now_ns,
        robot: r.robot,
        object: r.object,
        goal: r.goal,
        robot_stale: r.robot_stale,
        object_stale: r.object_stale,
        hal_fault: r.hal_fault,
        rejected_input: r.rejected_input,
        shutdown: r.shutdown,
        solve_budget_ns: r.solve_budget_ns,
    }
}

/// The record of a controller input (what `basepushd --record` writes).
#[allow(dead_code)] // API for the daemon side and tests.
pub fn input_record(i: &CycleInput) -> InputRecord {
    InputRecord {
        now_ns: i.now_ns,
        robot: i.robot,
        object: i.object,
        goal: i.goal,
        robot_stale: i.robot_stale,
        object_stale: i.object_stale,
        hal_fault: i.hal_fault,
        rejected_input: i.rejected_input,
        shutdown: i.shutdown,
        solve_budget_ns: i.solve_budget_ns,
    }
}

/// The record of a controller output, enumerations as their wire codes.
pub fn output_record(o: &CycleOutput) -> OutputRecord {
    OutputRecord {
        v: o.v,
        omega: o.omega,
        mode: o.mode.0.code(),
        task: o.task.0.code(),
        contact: o.contact.0.code(),
        safe_stop_reason: o.safe_stop_reason.0.code(),
        solve_ns: o.solve_ns,
        qp_iterations: o.qp_iterations,
        cost: o.cost,
        mpc_ok: o.mpc_ok,
        distance_to_goal: o.distance_to_goal,
        yaw_error: o.yaw_error,
        contact_losses: o.contact_losses,
        approach_touches: o.approach_touches,
        plan: o.plan,
    }
}

/// A controller output back from its record; `None` when a code is unknown.
#[allow(dead_code)] // API for the daemon side and tests; replay compares records.
pub fn output_of(r: &OutputRecord) -> Option<CycleOutput> {
    Some(CycleOutput {
        v: r.v,
        omega: r.omega,
        mode: CommandModeCode(CommandMode::from_code(r.mode)?),
        task: TaskStateCode(TaskState::from_code(r.task)?),
        contact: ContactStateCode(ContactState::from_code(r.contact)?),
        safe_stop_reason: SafeStopReasonCode(SafeStopReason::from_code(r.safe_stop_reason)?),
        solve_ns: r.solve_ns,
        qp_iterations: r.qp_iterations,
        cost: r.cost,
        mpc_ok: r.mpc_ok,
        distance_to_goal: r.distance_to_goal,
        yaw_error: r.yaw_error,
        contact_losses: r.contact_losses,
        approach_touches: r.approach_touches,
        plan: r.plan,
    })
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

/// Replays `cycles` through `ctrl`; the first divergence, if any.
pub fn replay(
    ctrl: &mut Controller,
    cycles: &[Stamped<CycleRecord>],
    progress: &mut dyn FnMut(usize),
) -> Option<Divergence> {
    let mut out = CycleOutput::default();
    for (index, c) in cycles.iter().enumerate() {
        ctrl.cycle(&input_of(&c.msg.input), &mut out);
        let replayed = output_record(&out).to_json();
        let recorded = c.msg.output.to_json();
        if let Some((field, recorded, replayed)) = first_difference("", &recorded, &replayed) {
            return Some(Divergence {
                cycle: c.msg.cycle,
                index,
                field,
                recorded,
                replayed,
            });
        }
        progress(index + 1);
    }
    None
}

/// Builds the controller a recording's run used (or the one `config_text` describes).
pub fn controller_for(config_text: &str, origin: &str) -> Result<Controller> {
    let config = if config_text.trim().is_empty() {
        Config::default()
    } else {
        Config::from_toml_str(config_text, origin)?
    };
    config
        .validate()
        .with_context(|| format!("the configuration of {origin} is invalid"))?;
    Controller::new(controller_config(&config)).context("cannot build the controller")
}

/// Runs `basepush replay`: exit 0 when identical, 1 at a divergence, 2 when the replay
/// could not run (unreadable file, no per-cycle records, bad configuration), so that
/// scripts can tell "different" from "could not compare".
pub fn run(a: Args) -> Result<ExitCode> {
    match check(a) {
        Ok(code) => Ok(code),
        Err(e) => {
            eprintln!("basepush replay: {e:#}");
            Ok(ExitCode::from(2))
        }
    }
}

fn check(a: Args) -> Result<ExitCode> {
    if !a.check {
        bail!(
            "say what to do: `basepush replay FILE --check` compares the replay with the recording"
        );
    }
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
    let recorded = infos.first().map(|i| i.msg.clone());
    let ours = env!("CARGO_PKG_VERSION");
    match &recorded {
        Some(info) if info.version != ours => println!(
            "note: recorded with basepushd {}, replaying with {ours}: differences may come from the version",
            info.version
        ),
        Some(_) => {}
        None => println!(
            "note: the recording has no run info (version, configuration): replaying with the defaults"
        ),
    }
    let recorded_config = recorded
        .as_ref()
        .map(|i| i.config_toml.clone())
        .unwrap_or_default();
    let (config_text, origin) = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            if text != recorded_config {
                println!(
                    "note: replaying with {} instead of the recorded configuration: differences may come from it",
                    path.display()
                );
            }
            (text, path.display().to_string())
        }
        None => (
            recorded_config,
            format!("{} (recorded configuration)", a.file.display()),
        ),
    };
    let mut ctrl = controller_for(&config_text, &origin)?;

    let bar = std::io::stdout().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(cycles.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("replay {bar:40} {pos}/{len} cycles")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let divergence = replay(&mut ctrl, &cycles, &mut |n| {
        if let Some(b) = &bar
            && n % 64 == 0
        {
            b.set_position(n as u64);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    match divergence {
        Some(d) => {
            println!(
                "DIVERGED at cycle {} (record {} of {}): {}: recorded {}, replayed {}",
                d.cycle,
                d.index + 1,
                cycles.len(),
                d.field,
                d.recorded,
                d.replayed
            );
            Ok(ExitCode::FAILURE)
        }
        None => {
            println!(
                "identical: {} cycles replayed bit for bit (solve times not compared)",
                cycles.len()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use basepush_ipc_types::{ObjectState, Pose2, PushGoal, RobotState};
    use basepush_recording::{CycleRecorder, cycle_topic};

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
        let mut ctrl = controller_for("", "test").unwrap();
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

        let mut ctrl = controller_for("", "test").unwrap();
        let mut seen = 0;
        assert_eq!(replay(&mut ctrl, &recorded, &mut |n| seen = n), None);
        assert_eq!(seen, 80);

        // The same run with one input value changed at record 50.
        let mut tampered = recorded.clone();
        let r = tampered[50].msg.input.robot.as_mut().unwrap();
        r.pose.y += 0.05;
        let mut ctrl = controller_for("", "test").unwrap();
        let d = replay(&mut ctrl, &tampered, &mut |_| {}).expect("the change must show");
        assert_eq!((d.index, d.cycle), (50, 51), "{d:?}");
        assert_ne!(d.recorded, d.replayed);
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

    #[test]
    fn records_convert_both_ways() {
        let i = inputs(3)[2];
        assert_eq!(input_of(&input_record(&i)), i);
        let o = CycleOutput {
            v: 0.2,
            mode: CommandModeCode(CommandMode::Drive),
            task: TaskStateCode(TaskState::Push),
            ..CycleOutput::default()
        };
        assert_eq!(output_of(&output_record(&o)), Some(o));
        let mut r = output_record(&o);
        r.task = 99;
        assert_eq!(output_of(&r), None);
    }
}
