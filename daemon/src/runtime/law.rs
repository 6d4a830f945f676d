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

/// The controller configuration that matches the daemon's: its period, the base's
/// kinematics and limits from `[base]`, the box from `[box]`, the controller's
/// defaults for the rest.
pub fn controller_config(config: &Config) -> ControllerConfig {
    let mut c = ControllerConfig {
        dt: config.runtime.period_s,
        body: config.body.params(),
        ..ControllerConfig::default()
    };
    c.robot.wheel_radius = config.base.wheel_radius_m;
    c.robot.wheel_separation = config.base.wheel_separation_m;
    c.robot.a_max = config.base.a_max;
    c.robot.alpha_max = config.base.alpha_max;
    c
}

/// Builds the daemon's control law from a validated configuration.
pub fn build(config: &Config) -> Result<Controller> {
    Controller::new(controller_config(config)).context("cannot build the controller")
}
