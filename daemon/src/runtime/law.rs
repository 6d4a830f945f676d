//! The glue between the runtime and the control law the daemon runs: the
//! [`Controller`] (task state machine + SQP-MPC), built from the configuration.

use anyhow::{Context, Result};

use super::ControlLaw;
use crate::config::Config;
use crate::controller::{Controller, CycleInput, CycleOutput};

impl ControlLaw for Controller {
    fn cycle(&mut self, input: &CycleInput, out: &mut CycleOutput) {
        Controller::cycle(self, input, out);
    }
}

/// The one builder of the control law: the [`Controller`] of
/// [`Config::controller_config`] (its period, `[base]`, `[box]`, `[controller]`,
/// `[mpc]`). What `basepushd`, `basepush eval` and `basepush replay` run; `config`
/// must have passed [`Config::validate`].
pub fn build(config: &Config) -> Result<Controller> {
    Controller::new(config.controller_config()).context("cannot build the controller")
}
