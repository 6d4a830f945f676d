//! `basepush status`: a live view of `basepushd`'s ControllerStatus.
//!
//! ```text
//! basepush status [--prefix basepush] [--json] [--once] [--timeout 3]
//! ```
//!
//! Without `--once` it prints one line per status until Ctrl-C; `--json` prints
//! each status as one JSON object per line (for scripts: `--json --once`).
//!
//! Exit codes: 0; 1 when `--once` saw no status within `--timeout`.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Result;
use basepush_ipc_types::ipc::{self, Qos};
use basepush_ipc_types::{
    ContactState, ControllerStatus, LatencyStats, SafeStopReason, ServiceNames, TaskState,
};

/// Arguments of `basepush status`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Service-name prefix of the daemon.
    #[arg(long, default_value = basepush_ipc_types::DEFAULT_PREFIX)]
    pub prefix: String,
    /// One JSON object per status.
    #[arg(long)]
    pub json: bool,
    /// Print the first status and exit.
    #[arg(long)]
    pub once: bool,
    /// With `--once`: seconds to wait for a status.
    #[arg(long, default_value_t = 3.0)]
    pub timeout: f64,
}

fn name<T: Copy>(code: u32, parse: fn(u32) -> Option<T>, as_str: fn(T) -> &'static str) -> String {
    parse(code).map_or_else(|| format!("unknown({code})"), |v| as_str(v).to_owned())
}

fn stats_json(s: &LatencyStats) -> serde_json::Value {
    serde_json::json!({ "p50_ns": s.p50_ns, "p99_ns": s.p99_ns, "max_ns": s.max_ns })
}

/// A status as a JSON object (NaN distances become `null`).
pub fn to_json(s: &ControllerStatus) -> serde_json::Value {
    let finite = |v: f64| v.is_finite().then_some(v);
    serde_json::json!({
        "stamp_ns": s.stamp_ns,
        "seq": s.seq,
        "cycle": s.cycle,
        "goal_id": s.goal_id,
        "cancelled_goal_id": s.cancelled_goal_id,
        "task_state": name(s.task_state, TaskState::from_code, TaskState::as_str),
        "contact_state": name(s.contact_state, ContactState::from_code, ContactState::as_str),
        "safe_stop_reason": name(s.safe_stop_reason, SafeStopReason::from_code, SafeStopReason::as_str),
        "qp_iterations": s.qp_iterations,
        "last_solve_ns": s.last_solve_ns,
        "deadline_misses": s.deadline_misses,
        "rejected_inputs": s.rejected_inputs,
        "rejected_robot": s.rejected_robot,
        "rejected_object": s.rejected_object,
        "rejected_goal": s.rejected_goal,
        "rejected_marked_invalid": s.rejected_marked_invalid,
        "rejected_stamp": s.rejected_stamp,
        "rejected_seq": s.rejected_seq,
        "rejected_content": s.rejected_content,
        "contact_losses": s.contact_losses,
        "receive_errors": s.receive_errors,
        "hal_errors": s.hal_errors,
        "clamped_commands": s.clamped_commands,
        "cost": finite(s.cost),
        "distance_to_goal_m": finite(s.distance_to_goal),
        "yaw_error_rad": finite(s.yaw_error),
        "lateness": stats_json(&s.lateness),
        "compute": stats_json(&s.compute),
        "solve": stats_json(&s.solve),
    })
}

/// A status as one human-readable line (a cancelled goal shows as `goal - (N
/// cancelled)`).
pub fn to_line(s: &ControllerStatus) -> String {
    let us = |ns: u64| ns as f64 / 1e3;
    let goal = match (s.goal_id, s.cancelled_goal_id) {
        (0, c) if c != 0 => format!("- ({c} cancelled)"),
        (g, _) => g.to_string(),
    };
    format!(
        "cycle {:>7}  goal {:>4}  {:<9} {:<7} stop:{:<17} dist {:>7.3} m  yaw {:>6.1}°  \
         misses {}  rejects {}  clamped {}  errors rx/hal {}/{}  compute p50/p99/max {:.0}/{:.0}/{:.0} µs  solve p99 {:.0} µs",
        s.cycle,
        goal,
        name(s.task_state, TaskState::from_code, TaskState::as_str),
        name(
            s.contact_state,
            ContactState::from_code,
            ContactState::as_str
        ),
        name(
            s.safe_stop_reason,
            SafeStopReason::from_code,
            SafeStopReason::as_str
        ),
        s.distance_to_goal,
        s.yaw_error.to_degrees(),
        s.deadline_misses,
        s.rejected_inputs,
        s.clamped_commands,
        s.receive_errors,
        s.hal_errors,
        us(s.compute.p50_ns),
        us(s.compute.p99_ns),
        us(s.compute.max_ns),
        us(s.solve.p99_ns),
    )
}

/// Runs `basepush status`.
pub fn run(a: Args) -> Result<ExitCode> {
    let timeout = match super::goal::timeout_arg("--timeout", a.timeout) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("basepush status: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let names = ServiceNames::new(a.prefix.clone());
    let node = ipc::create_node(&format!("basepush-status-{}", std::process::id()), true)?;
    let service =
        ipc::open_service::<ControllerStatus>(&node, &names.controller_status(), Qos::Samples)?;
    let sub = ipc::subscriber(&service, &names.controller_status())?;
    let start = Instant::now();
    loop {
        while let Some(sample) = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("reading the status: {e:?}"))?
        {
            let s = *sample.payload();
            if a.json {
                println!("{}", to_json(&s));
            } else {
                println!("{}", to_line(&s));
            }
            if a.once {
                return Ok(ExitCode::SUCCESS);
            }
        }
        if a.once && start.elapsed() > timeout {
            eprintln!(
                "basepush status: no ControllerStatus under prefix {:?} within {} s",
                a.prefix, a.timeout
            );
            return Ok(ExitCode::FAILURE);
        }
        // The node was created with signal handling: Ctrl-C ends the wait.
        if node.wait(Duration::from_millis(10)).is_err() {
            return Ok(ExitCode::SUCCESS);
        }
    }
}
