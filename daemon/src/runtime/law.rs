//! The glue between the runtime and the control law the daemon runs.

use anyhow::Result;

use super::ControlLaw;
use crate::config::Config;
use crate::controller::{CycleInput, CycleOutput};

/// Holds the base at rest and reports idle: what the daemon runs until the
/// controller (`crate::controller::Controller`) is wired in here.
#[derive(Debug, Clone, Copy, Default)]
pub struct StandStill;

impl ControlLaw for StandStill {
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        out.v = 0.0;
        out.omega = 0.0;
        out.mode.0 = basepush_ipc_types::CommandMode::Stop;
        out.task.0 = basepush_ipc_types::TaskState::Idle;
        out.solve_ns = 0;
        out.mpc_ok = false;
        out.plan.len = 0;
        let (d, y) = match (input.goal, input.object) {
            (Some(g), Some(o)) => (
                (g.pose.x - o.pose.x).hypot(g.pose.y - o.pose.y),
                g.pose.theta - o.pose.theta,
            ),
            _ => (f64::NAN, f64::NAN),
        };
        out.distance_to_goal = d;
        out.yaw_error = y;
    }
}

/// Builds the daemon's control law from the configuration.
pub fn build(_config: &Config) -> Result<StandStill> {
    Ok(StandStill)
}
