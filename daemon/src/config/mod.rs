//! `basepushd`'s configuration: a TOML file (`config/basepushd.toml`), validated
//! before anything moves, with command-line overrides applied on top.
//!
//! Every table rejects unknown keys by name (`deny_unknown_fields`), and
//! [`Config::validate`] names the key, the value and what is allowed. The
//! `[controller]` table is the task state machine's [`TaskConfig`] (with its
//! `[controller.approach]` sub-table), `[mpc]` the MPC's [`MpcConfig`]; keys left out
//! keep their documented defaults.
//!
//! [`Config::to_toml`] writes the effective configuration back (what
//! `basepushd --record` stores in a recording); parsing that text gives the same
//! configuration bit for bit, so a replay builds the very controller the run used.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use basepush_hal::HalBackend;
pub use basepush_hal::config::{BaseConfig, InvalidKey, ValidationConfig};

use crate::controller::ControllerConfig;
use crate::mpc::ocp::MpcConfig;
use crate::task::TaskConfig;
use crate::task::approach::ApproachConfig;

mod check;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read the configuration file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not TOML of the expected shape (unknown key, wrong type, …).
    #[error("configuration file {path}: {message}")]
    Parse {
        /// The file (or `<string>`).
        path: String,
        /// The parser's message, which names the key and its line.
        message: String,
    },
    /// The configuration could not be written as TOML.
    #[error("cannot write the configuration as TOML: {message}")]
    Serialize {
        /// The serializer's message.
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("configuration key `{key}` = {value} is invalid: allowed {allowed}")]
    Invalid {
        /// The dotted key.
        key: &'static str,
        /// Its value, as given.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
}

impl From<InvalidKey> for ConfigError {
    fn from(e: InvalidKey) -> Self {
        Self::Invalid {
            key: e.key,
            value: e.value,
            allowed: e.allowed,
        }
    }
}

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Loop timing, services, backend, real-time scheduling.
    pub runtime: RuntimeConfig,
    /// Bounds of the inbound-sample validation (docs/design.md §8).
    pub validation: ValidationConfig,
    /// The base's kinematics and limits, used for wheel conversion and stop ramps.
    pub base: BaseConfig,
    /// The box the controller's model expects.
    #[serde(rename = "box")]
    pub body: BoxConfig,
    /// The task state machine's thresholds (`[controller]`, `[controller.approach]`).
    pub controller: TaskConfig,
    /// The MPC: horizon, solver caps, weights and limits (`[mpc]`).
    pub mpc: MpcConfig,
}

/// Where the controller's robot pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotPoseSource {
    /// `<prefix>/robot_state`: an external motion-capture system or localisation
    /// (the simulator imitates one). The default.
    MotionCapture,
    /// `<prefix>/robot_odometry`: the base's wheel odometry (published by the Tiago
    /// bridge or the simulator) — for robots without motion capture; it drifts.
    Odometry,
}

/// The `[runtime]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeConfig {
    /// Control period, s.
    pub period_s: f64,
    /// Prefix of every iceoryx2 service name.
    pub service_prefix: String,
    /// HAL backend.
    #[serde(serialize_with = "serialize_hal")]
    pub hal: HalBackend,
    /// Lockstep with the simulator's tick instead of the monotonic clock.
    pub lockstep: bool,
    /// HAL feedback (odometry) older than this is a HAL fault, s.
    pub hal_feedback_timeout_s: f64,
    /// Which service the robot's pose is read from.
    pub robot_pose_source: RobotPoseSource,
    /// Age after which the robot state counts as stale, in periods.
    pub stale_robot_periods: f64,
    /// Age after which the object state counts as stale, in periods.
    pub stale_object_periods: f64,
    /// CPU the control thread is pinned to; `-1` leaves it unpinned.
    pub cpu: i64,
    /// SCHED_FIFO priority of the control thread (1–99); `0` keeps SCHED_OTHER.
    pub priority: i32,
    /// Lock all memory (`mlockall`) before the loop starts.
    pub mlockall: bool,
    /// ControllerStatus publish rate, Hz.
    pub status_rate_hz: f64,
    /// Part of the period kept free after the control law for HAL write and telemetry, s.
    pub compute_margin_s: f64,
    /// In lockstep, how long the control thread sleeps between polls for a tick, s.
    pub lockstep_poll_s: f64,
    /// Capacity of the telemetry ring, records.
    pub telemetry_capacity: usize,
    /// Shortest interval between two repeated warnings of the same kind, s.
    pub warn_interval_s: f64,
    /// Record every cycle's inputs and outputs into this MCAP file (none: no recording).
    pub record: Option<PathBuf>,
}

fn serialize_hal<S: serde::Serializer>(h: &HalBackend, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(h.as_str())
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            period_s: 0.1,
            service_prefix: basepush_ipc_types::DEFAULT_PREFIX.to_string(),
            hal: HalBackend::Sim,
            lockstep: false,
            hal_feedback_timeout_s: 0.5,
            robot_pose_source: RobotPoseSource::MotionCapture,
            stale_robot_periods: 3.0,
            stale_object_periods: 3.0,
            cpu: -1,
            priority: 0,
            mlockall: true,
            status_rate_hz: 10.0,
            compute_margin_s: 0.0005,
            lockstep_poll_s: 0.000_02,
            telemetry_capacity: 256,
            warn_interval_s: 5.0,
            record: None,
        }
    }
}

/// The `[box]` table: the pushed box as the controller's model sees it (docs/design.md §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxConfig {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Depth W_o along the push direction, m.
    pub depth_m: f64,
    /// Width L_o across it, m.
    pub width_m: f64,
    /// Ground friction coefficient μ_g.
    pub mu: f64,
}

impl Default for BoxConfig {
    fn default() -> Self {
        let b = basepush_dynamics::params::BoxParams::paper();
        Self {
            mass_kg: b.mass,
            depth_m: b.depth,
            width_m: b.width,
            mu: b.mu,
        }
    }
}

impl BoxConfig {
    /// The model parameters (uniform box inertia).
    pub fn params(&self) -> basepush_dynamics::params::BoxParams {
        basepush_dynamics::params::BoxParams::uniform(
            self.mass_kg,
            self.depth_m,
            self.width_m,
            self.mu,
        )
    }
}

/// `[controller.approach]`: [`ApproachConfig`] lives in the task module, which has
/// no serde; this mirror gives it a TOML form (every field optional, unknown keys
/// rejected by name). `TaskConfig::approach` uses it through `#[serde(with)]`.
pub mod approach_table {
    use super::{ApproachConfig, Deserialize, Serialize};

    macro_rules! mirror {
        ($($field:ident),* $(,)?) => {
            /// The TOML form of [`ApproachConfig`], field for field.
            #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
            #[serde(deny_unknown_fields, default)]
            struct Table {
                $($field: f64,)*
            }

            impl From<ApproachConfig> for Table {
                fn from(a: ApproachConfig) -> Self {
                    // Exhaustive: a field added to ApproachConfig fails to compile
                    // here until it is added to the list below.
                    let ApproachConfig { $($field),* } = a;
                    Self { $($field),* }
                }
            }

            impl From<Table> for ApproachConfig {
                fn from(t: Table) -> Self {
                    Self { $($field: t.$field),* }
                }
            }
        };
    }

    mirror!(
        clearance,
        orbit_margin,
        touch_margin,
        orbit_step,
        v_cruise,
        omega_cruise,
        k_heading,
        k_distance,
        turn_in_place,
        pos_tol,
        yaw_tol,
        v_engage,
        a_engage,
        k_lateral,
    );

    impl Default for Table {
        fn default() -> Self {
            ApproachConfig::default().into()
        }
    }

    /// Serializes an [`ApproachConfig`] as its table.
    pub fn serialize<S: serde::Serializer>(a: &ApproachConfig, s: S) -> Result<S::Ok, S::Error> {
        Table::from(*a).serialize(s)
    }

    /// Deserializes an [`ApproachConfig`] from its table (missing keys: defaults).
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<ApproachConfig, D::Error> {
        Table::deserialize(d).map(Into::into)
    }
}

/// Command-line values that replace the file's (each `None` keeps the file's value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `runtime.period_s`.
    pub period_s: Option<f64>,
    /// `runtime.service_prefix`.
    pub service_prefix: Option<String>,
    /// `runtime.hal`.
    pub hal: Option<HalBackend>,
    /// `runtime.lockstep`.
    pub lockstep: Option<bool>,
    /// `runtime.cpu`.
    pub cpu: Option<i64>,
    /// `runtime.priority`.
    pub priority: Option<i32>,
    /// `runtime.mlockall`.
    pub mlockall: Option<bool>,
    /// `runtime.status_rate_hz`.
    pub status_rate_hz: Option<f64>,
    /// `runtime.record`.
    pub record: Option<PathBuf>,
}

impl Config {
    /// Parses a configuration from TOML text; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads and parses a configuration file (not yet validated).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Applies command-line overrides.
    pub fn apply(&mut self, o: &Overrides) {
        let r = &mut self.runtime;
        if let Some(v) = o.period_s {
            r.period_s = v;
        }
        if let Some(v) = &o.service_prefix {
            r.service_prefix.clone_from(v);
        }
        if let Some(v) = o.hal {
            r.hal = v;
        }
        if let Some(v) = o.lockstep {
            r.lockstep = v;
        }
        if let Some(v) = o.cpu {
            r.cpu = v;
        }
        if let Some(v) = o.priority {
            r.priority = v;
        }
        if let Some(v) = o.mlockall {
            r.mlockall = v;
        }
        if let Some(v) = o.status_rate_hz {
            r.status_rate_hz = v;
        }
        if let Some(v) = &o.record {
            r.record = Some(v.clone());
        }
    }

    /// The configuration as TOML; [`Config::from_toml_str`] of it gives `self` back.
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialize {
            message: e.to_string(),
        })
    }

    /// The controller this configuration describes: its period, the base's kinematics
    /// and limits from `[base]`, the box from `[box]`, `[controller]` and `[mpc]`.
    pub fn controller_config(&self) -> ControllerConfig {
        ControllerConfig {
            dt: self.runtime.period_s,
            body: self.body.params(),
            robot: self.base.robot_params(),
            mpc: self.mpc.clone(),
            task: self.controller,
        }
    }

    /// Control period, ns.
    pub fn period_ns(&self) -> u64 {
        (self.runtime.period_s * 1e9).round() as u64
    }

    /// Robot-state stale age, ns.
    pub fn stale_robot_ns(&self) -> u64 {
        (self.runtime.stale_robot_periods * self.runtime.period_s * 1e9).round() as u64
    }

    /// Object-state stale age, ns.
    pub fn stale_object_ns(&self) -> u64 {
        (self.runtime.stale_object_periods * self.runtime.period_s * 1e9).round() as u64
    }
}

#[cfg(test)]
mod tests;
