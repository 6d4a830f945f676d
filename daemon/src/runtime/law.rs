//! The glue between the runtime and the control law the daemon runs: the
//! [`Controller`] (task state machine + SQP-MPC), built from the configuration.

use anyhow::{Context, Result};

use super::ControlLaw;
use crate::config::Config;
use crate::controller::{Controller, ControllerConfig, CycleInput, CycleOutput};

impl ControlLaw for Controller {
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        Controller::cycle(self, input, out);
    }
}

/// The controller configuration of the daemon: [`Config::controller_config`] (its
/// period, the base's kinematics and limits from `[base]`, the box from `[box]`,
/// `[controller]` and `[mpc]`).
pub fn controller_config(config: &Config) -> ControllerConfig {
    config.controller_config()
}

/// Builds the daemon's control law from a validated configuration (what `basepushd`
/// and the in-process [harness](super::harness) run).
pub fn build(config: &Config) -> Result<Controller> {
    Controller::new(controller_config(config)).context("cannot build the controller")
}
