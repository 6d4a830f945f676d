//! Driving the push: the goal is sent until the daemon takes it, and the
//! controller's status is read until the task ends, a child exits, the timeout
//! passes or Ctrl-C.

use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use basepush_ipc_types::clock::monotonic_ns;
use basepush_ipc_types::ipc::{self, IpcPublisher, IpcSubscriber};
use basepush_ipc_types::{ControllerStatus, PushGoal, SafeStopReason, TaskState};

use super::children::Child;
use super::progress::{Progress, task};
use super::{Args, Plan};
use crate::cmd::goal::GoalLink;

/// How long (daemon clock) a safe stop may last before the demo gives up, ns.
const SAFE_STOP_PATIENCE_NS: u64 = 2_000_000_000;

/// How the wait for the goal ended.
pub enum Outcome {
    /// The controller reported the task done.
    Done {
        /// Daemon clock of the `done` status, ns.
        stamp_ns: u64,
        /// Daemon clock of the first status that carried the goal, ns.
        taken_ns: u64,
    },
    /// Why, in one line, and a longer detail (log tails) for the terminal only.
    Failed(String, String),
}

/// Hands every status waiting on `sub` to `f`, oldest first.
pub fn drain(
    sub: &IpcSubscriber<ControllerStatus>,
    mut f: impl FnMut(ControllerStatus),
) -> Result<()> {
    while let Some(s) = sub
        .receive()
        .map_err(|e| anyhow!("reading the controller status: {e:?}"))?
    {
        f(*s.payload());
    }
    Ok(())
}

/// What the wait for the goal has seen so far.
struct Drive<'a> {
    a: &'a Args,
    plan: &'a Plan,
    goal_id: u64,
    last: Option<ControllerStatus>,
    progress: Progress,
    last_sent: Option<Instant>,
    taken_ns: Option<u64>,
    safe_since: Option<u64>,
}

/// Sends the goal and follows the controller until the push ends one way or the
/// other; returns how, and the daemon's newest status.
pub fn drive(
    a: &Args,
    plan: &Plan,
    link: &GoalLink,
    daemon: &mut Child,
    sim: &mut Child,
) -> Result<(Outcome, Option<ControllerStatus>)> {
    let mut d = Drive {
        a,
        plan,
        goal_id: monotonic_ns(),
        last: None,
        progress: Progress::new(),
        last_sent: None,
        taken_ns: None,
        safe_since: None,
    };
    let start = Instant::now();
    let outcome = loop {
        d.send_goal_if_due(&link.goal)?;
        let mut verdict = None;
        drain(&link.status, |s| d.on_status(s, &mut verdict))?;
        if let Some(v) = verdict {
            break v;
        }
        if let Some(o) = early_exit(daemon, sim) {
            break o;
        }
        if start.elapsed() > plan.timeout {
            break Outcome::Failed(d.timeout_reason(), daemon.log_tail(15));
        }
        if link.node.wait(Duration::from_millis(10)).is_err() {
            break Outcome::Failed("interrupted (Ctrl-C)".to_owned(), String::new());
        }
    };
    d.progress
        .finish(d.last.as_ref().filter(|s| s.goal_id == d.goal_id));
    Ok((outcome, d.last))
}

/// A child that ended before the push did, with the tail of its log.
fn early_exit(daemon: &mut Child, sim: &mut Child) -> Option<Outcome> {
    if let Some(s) = daemon.exited() {
        return Some(Outcome::Failed(
            format!("basepushd exited early ({s})"),
            daemon.log_tail(15),
        ));
    }
    if let Some(s) = sim.exited() {
        return Some(Outcome::Failed(
            format!("basepush-sim exited early ({s})"),
            sim.log_tail(15),
        ));
    }
    None
}

/// The safe-stop reason of `s` by name.
fn stop_reason(s: &ControllerStatus) -> &'static str {
    SafeStopReason::from_code(s.safe_stop_reason).map_or("unknown", SafeStopReason::as_str)
}

impl Drive<'_> {
    /// Sends the goal (again every 100 ms) until a status shows the daemon took it.
    fn send_goal_if_due(&mut self, goal_pub: &IpcPublisher<PushGoal>) -> Result<()> {
        // The goal is stamped on the daemon's clock (the simulator's tick in lockstep),
        // read from its newest status: a stamp from our clock would be rejected as in
        // the future in lockstep.
        let daemon_now = self.last.map(|s| s.stamp_ns);
        if let Some(stamp_ns) = daemon_now.filter(|_| {
            self.taken_ns.is_none()
                && self
                    .last_sent
                    .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        }) {
            let goal = PushGoal {
                stamp_ns,
                seq: monotonic_ns(),
                id: self.goal_id,
                pose: self.plan.goal,
                pos_tolerance: self.a.pos_tol,
                yaw_tolerance: self.a.yaw_tol_deg.to_radians(),
            };
            ipc::send(goal_pub, goal).map_err(|e| anyhow!("sending the goal: {e:?}"))?;
            self.last_sent = Some(Instant::now());
        }
        Ok(())
    }

    /// Takes one status in; sets `verdict` (once) when it ends the push.
    fn on_status(&mut self, s: ControllerStatus, verdict: &mut Option<Outcome>) {
        self.last = Some(s);
        if s.goal_id != self.goal_id {
            return;
        }
        self.taken_ns.get_or_insert(s.stamp_ns);
        self.progress.show(&s);
        match TaskState::from_code(s.task_state) {
            Some(TaskState::Done) if verdict.is_none() => {
                *verdict = Some(Outcome::Done {
                    stamp_ns: s.stamp_ns,
                    taken_ns: self.taken_ns.unwrap_or(s.stamp_ns),
                });
            }
            Some(TaskState::Failed) if verdict.is_none() => {
                *verdict = Some(Outcome::Failed(
                    format!("the controller gave the goal up ({})", stop_reason(&s)),
                    String::new(),
                ));
            }
            // The daemon leaves a safe stop by itself once its inputs are healthy
            // again (a dropout, a late sample): only a lasting one ends the demo.
            Some(TaskState::SafeStop) if verdict.is_none() => {
                let since = *self.safe_since.get_or_insert(s.stamp_ns);
                if s.stamp_ns.saturating_sub(since) < SAFE_STOP_PATIENCE_NS {
                    return;
                }
                *verdict = Some(Outcome::Failed(
                    format!(
                        "the controller stayed in a safe stop ({}) for 2 s",
                        stop_reason(&s)
                    ),
                    String::new(),
                ));
            }
            _ => self.safe_since = None,
        }
    }

    /// Why the wait timed out: no daemon, a goal not taken, or a push not finished.
    fn timeout_reason(&self) -> String {
        let timeout_s = self.plan.timeout.as_secs_f64();
        match (self.taken_ns, &self.last) {
            (None, None) => format!("no ControllerStatus from basepushd within {timeout_s:.0} s"),
            (None, Some(_)) => format!("basepushd did not take the goal within {timeout_s:.0} s"),
            (Some(_), Some(s)) => format!(
                "timeout after {timeout_s:.0} s in task state {} at {:.3} m from the goal",
                task(s),
                s.distance_to_goal
            ),
            (Some(_), None) => "timeout".to_owned(),
        }
    }
}
