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

use basepush_ipc_types::InputBounds;
use serde::{Deserialize, Serialize};

pub use basepush_hal::HalBackend;

use crate::controller::ControllerConfig;
use crate::mpc::ocp::MpcConfig;
use crate::task::TaskConfig;
use crate::task::approach::ApproachConfig;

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

/// The `[validation]` table: see [`InputBounds`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidationConfig {
    /// Largest |x|, |y| of any pose, m.
    pub max_abs_position_m: f64,
    /// Largest |θ| of any pose, rad.
    pub max_abs_heading_rad: f64,
    /// Largest linear speed of robot or box, m/s.
    pub max_speed_mps: f64,
    /// Largest yaw rate of robot or box, rad/s.
    pub max_yaw_rate_radps: f64,
    /// Largest wheel angular velocity, rad/s.
    pub max_wheel_speed_radps: f64,
    /// Smallest x a goal may put the box centre at, m.
    pub goal_x_min_m: f64,
    /// Largest x a goal may put the box centre at, m.
    pub goal_x_max_m: f64,
    /// Smallest y a goal may put the box centre at, m.
    pub goal_y_min_m: f64,
    /// Largest y a goal may put the box centre at, m.
    pub goal_y_max_m: f64,
    /// Largest goal position tolerance, m.
    pub max_pos_tolerance_m: f64,
    /// Largest goal heading tolerance, rad.
    pub max_yaw_tolerance_rad: f64,
    /// How far in the future a sample's stamp may lie (clock offsets), s.
    pub max_future_s: f64,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        let l = InputBounds::default();
        Self {
            max_abs_position_m: l.max_abs_position,
            max_abs_heading_rad: l.max_abs_heading,
            max_speed_mps: l.max_speed,
            max_yaw_rate_radps: l.max_yaw_rate,
            max_wheel_speed_radps: l.max_wheel_speed,
            goal_x_min_m: l.goal_x.0,
            goal_x_max_m: l.goal_x.1,
            goal_y_min_m: l.goal_y.0,
            goal_y_max_m: l.goal_y.1,
            max_pos_tolerance_m: l.max_pos_tolerance,
            max_yaw_tolerance_rad: l.max_yaw_tolerance,
            max_future_s: 0.05,
        }
    }
}

impl ValidationConfig {
    /// The content bounds for [`basepush_ipc_types::Validate`].
    pub fn bounds(&self) -> InputBounds {
        InputBounds {
            max_abs_position: self.max_abs_position_m,
            max_abs_heading: self.max_abs_heading_rad,
            max_speed: self.max_speed_mps,
            max_yaw_rate: self.max_yaw_rate_radps,
            max_wheel_speed: self.max_wheel_speed_radps,
            goal_x: (self.goal_x_min_m, self.goal_x_max_m),
            goal_y: (self.goal_y_min_m, self.goal_y_max_m),
            max_pos_tolerance: self.max_pos_tolerance_m,
            max_yaw_tolerance: self.max_yaw_tolerance_rad,
        }
    }
}

/// The `[base]` table: differential-drive kinematics and limits (docs/design.md §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaseConfig {
    /// Wheel radius r_w, m.
    pub wheel_radius_m: f64,
    /// Wheel separation b, m.
    pub wheel_separation_m: f64,
    /// Largest linear acceleration |a|, m/s².
    pub a_max: f64,
    /// Largest angular acceleration |α|, rad/s².
    pub alpha_max: f64,
}

impl Default for BaseConfig {
    fn default() -> Self {
        let p = basepush_dynamics::params::RobotParams::pmb2();
        Self {
            wheel_radius_m: p.wheel_radius,
            wheel_separation_m: p.wheel_separation,
            a_max: p.a_max,
            alpha_max: p.alpha_max,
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

fn positive(key: &'static str, v: f64, allowed: &'static str) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, allowed))
    }
}

fn range(
    key: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(invalid(key, v, allowed))
    }
}

fn invalid(key: &'static str, v: impl ToString, allowed: &'static str) -> ConfigError {
    ConfigError::Invalid {
        key,
        value: v.to_string(),
        allowed,
    }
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
        let mut c = ControllerConfig {
            dt: self.runtime.period_s,
            body: self.body.params(),
            mpc: self.mpc.clone(),
            task: self.controller,
            ..ControllerConfig::default()
        };
        c.robot.wheel_radius = self.base.wheel_radius_m;
        c.robot.wheel_separation = self.base.wheel_separation_m;
        c.robot.a_max = self.base.a_max;
        c.robot.alpha_max = self.base.alpha_max;
        c
    }

    /// Checks every value; the first bad one is reported by key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.runtime;
        range(
            "runtime.period_s",
            r.period_s,
            0.001,
            1.0,
            "0.001 ≤ period_s ≤ 1.0 s",
        )?;
        let prefix_ok = !r.service_prefix.is_empty()
            && r.service_prefix.len() <= 64
            && !r.service_prefix.ends_with('/')
            && r.service_prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-/.".contains(c));
        if !prefix_ok {
            return Err(invalid(
                "runtime.service_prefix",
                format!("{:?}", r.service_prefix),
                "1–64 characters of [A-Za-z0-9_-/.], not ending in '/'",
            ));
        }
        range(
            "runtime.hal_feedback_timeout_s",
            r.hal_feedback_timeout_s,
            0.001,
            60.0,
            "0.001 ≤ s ≤ 60",
        )?;
        range(
            "runtime.stale_robot_periods",
            r.stale_robot_periods,
            1.0,
            100.0,
            "1 ≤ periods ≤ 100",
        )?;
        range(
            "runtime.stale_object_periods",
            r.stale_object_periods,
            1.0,
            100.0,
            "1 ≤ periods ≤ 100",
        )?;
        let cpus = std::thread::available_parallelism().map_or(1024, |n| n.get()) as i64;
        if r.cpu < -1 || r.cpu >= cpus.max(1024) {
            return Err(invalid(
                "runtime.cpu",
                r.cpu,
                "-1 (unpinned) or a CPU index ≥ 0",
            ));
        }
        if !(0..=99).contains(&r.priority) {
            return Err(invalid(
                "runtime.priority",
                r.priority,
                "0 (SCHED_OTHER) or a SCHED_FIFO priority 1–99",
            ));
        }
        range(
            "runtime.status_rate_hz",
            r.status_rate_hz,
            0.1,
            1000.0,
            "0.1 ≤ rate ≤ 1000 Hz",
        )?;
        if !(r.compute_margin_s.is_finite()
            && r.compute_margin_s >= 0.0
            && r.compute_margin_s < r.period_s)
        {
            return Err(invalid(
                "runtime.compute_margin_s",
                r.compute_margin_s,
                "0 ≤ margin < runtime.period_s",
            ));
        }
        range(
            "runtime.lockstep_poll_s",
            r.lockstep_poll_s,
            1e-6,
            0.01,
            "1e-6 ≤ poll ≤ 0.01 s",
        )?;
        if !(8..=65_536).contains(&r.telemetry_capacity) {
            return Err(invalid(
                "runtime.telemetry_capacity",
                r.telemetry_capacity,
                "8 ≤ records ≤ 65536",
            ));
        }
        range(
            "runtime.warn_interval_s",
            r.warn_interval_s,
            0.0,
            3600.0,
            "0 ≤ s ≤ 3600",
        )?;

        let v = &self.validation;
        positive("validation.max_abs_position_m", v.max_abs_position_m, "> 0")?;
        positive(
            "validation.max_abs_heading_rad",
            v.max_abs_heading_rad,
            "> 0",
        )?;
        positive("validation.max_speed_mps", v.max_speed_mps, "> 0")?;
        positive("validation.max_yaw_rate_radps", v.max_yaw_rate_radps, "> 0")?;
        positive(
            "validation.max_wheel_speed_radps",
            v.max_wheel_speed_radps,
            "> 0",
        )?;
        // the goal workspace: a non-empty box inside the plausible positions
        let p = v.max_abs_position_m;
        let within_p = "within ±validation.max_abs_position_m";
        range("validation.goal_x_min_m", v.goal_x_min_m, -p, p, within_p)?;
        range("validation.goal_y_min_m", v.goal_y_min_m, -p, p, within_p)?;
        for (key, lo, hi, allowed) in [
            (
                "validation.goal_x_max_m",
                v.goal_x_min_m,
                v.goal_x_max_m,
                "> validation.goal_x_min_m and ≤ validation.max_abs_position_m",
            ),
            (
                "validation.goal_y_max_m",
                v.goal_y_min_m,
                v.goal_y_max_m,
                "> validation.goal_y_min_m and ≤ validation.max_abs_position_m",
            ),
        ] {
            if !(hi.is_finite() && hi > lo && hi <= p) {
                return Err(invalid(key, hi, allowed));
            }
        }
        range(
            "validation.max_pos_tolerance_m",
            v.max_pos_tolerance_m,
            f64::MIN_POSITIVE,
            10.0,
            "0 < m ≤ 10",
        )?;
        range(
            "validation.max_yaw_tolerance_rad",
            v.max_yaw_tolerance_rad,
            f64::MIN_POSITIVE,
            std::f64::consts::PI,
            "0 < rad ≤ π",
        )?;
        range(
            "validation.max_future_s",
            v.max_future_s,
            0.0,
            10.0,
            "0 ≤ s ≤ 10",
        )?;

        let b = &self.base;
        positive("base.wheel_radius_m", b.wheel_radius_m, "> 0")?;
        positive("base.wheel_separation_m", b.wheel_separation_m, "> 0")?;
        positive("base.a_max", b.a_max, "> 0")?;
        positive("base.alpha_max", b.alpha_max, "> 0")?;

        let t = &self.controller;
        range(
            "controller.max_reapproaches",
            f64::from(t.max_reapproaches),
            0.0,
            1000.0,
            "0 ≤ re-approaches ≤ 1000",
        )?;
        range(
            "controller.knocked_out",
            t.knocked_out,
            1.0,
            100.0,
            "1 ≤ multiple of the goal's tolerances ≤ 100",
        )?;

        let x = &self.body;
        range("box.mass_kg", x.mass_kg, 0.01, 1000.0, "0.01 ≤ kg ≤ 1000")?;
        range("box.depth_m", x.depth_m, 0.01, 10.0, "0.01 ≤ m ≤ 10")?;
        range("box.width_m", x.width_m, 0.01, 10.0, "0.01 ≤ m ≤ 10")?;
        range("box.mu", x.mu, 0.0, 2.0, "0 ≤ μ ≤ 2")?;
        if let Some(p) = &r.record
            && p.as_os_str().is_empty()
        {
            return Err(invalid(
                "runtime.record",
                "\"\"",
                "a file path (leave the key out for no recording)",
            ));
        }
        Ok(())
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
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../config/basepushd.toml");

    #[test]
    fn the_shipped_file_parses_validates_and_equals_the_defaults() {
        let c = Config::from_toml_str(SHIPPED, "basepushd.toml").unwrap();
        c.validate().unwrap();
        let d = Config::default();
        assert_eq!(c.runtime, d.runtime);
        assert_eq!(c.validation, d.validation);
        assert_eq!(c.base, d.base);
        assert_eq!(c.period_ns(), 100_000_000);
        assert_eq!(c.stale_object_ns(), 300_000_000);
    }

    /// `# key = value` lines of the shipped file, uncommented.
    fn uncommented(text: &str) -> String {
        text.lines()
            .map(
                |l| match l.strip_prefix("# ").and_then(|r| r.split_once(" = ")) {
                    Some((k, _))
                        if !k.is_empty()
                            && k.chars().all(|c| {
                                c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'
                            }) =>
                    {
                        &l[2..]
                    }
                    _ => l,
                },
            )
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn the_shipped_file_documents_every_controller_and_mpc_key_with_its_default() {
        let text = uncommented(SHIPPED);
        let c = Config::from_toml_str(&text, "basepushd.toml uncommented").unwrap();
        assert_eq!(
            c.runtime.record,
            Some(PathBuf::from("/var/log/basepush/run.mcap"))
        );
        let d = Config::default();
        // prediction_substeps is documented with the prediction model's default, which
        // `None` stands for (prediction_k has its own default, softer than the model's).
        let mut mpc = c.mpc.clone();
        mpc.prediction_substeps = None;
        assert_eq!(
            mpc, d.mpc,
            "the shipped file's [mpc] defaults are out of date"
        );
        assert_eq!(
            c.controller, d.controller,
            "the shipped file's [controller] defaults are out of date"
        );
        let p = basepush_dynamics::prediction::PredictionConfig::paper_default();
        assert_eq!(
            Some(p.substeps),
            c.mpc.prediction_substeps,
            "the documented prediction sub-steps default is out of date"
        );
        // Every key is documented: the uncommented file, written back, has no key the
        // file lacks (a field added to the types shows up here).
        let written = c.to_toml().unwrap();
        for line in written.lines() {
            if let Some((k, _)) = line.split_once(" = ") {
                assert!(
                    text.lines().any(|l| l.starts_with(&format!("{k} = "))),
                    "`{k}` is not documented in config/basepushd.toml"
                );
            }
        }
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let e = Config::from_toml_str("[runtime]\nperiod = 0.1\n", "x").unwrap_err();
        assert!(e.to_string().contains("unknown field `period`"), "{e}");
        let e = Config::from_toml_str("[runtim]\n", "x").unwrap_err();
        assert!(e.to_string().contains("unknown field `runtim`"), "{e}");
        let e = Config::from_toml_str("[runtime]\nhal = \"ros\"\n", "x").unwrap_err();
        assert!(e.to_string().contains("ros"), "{e}");
    }

    #[test]
    fn bad_values_name_key_value_and_range() {
        let mut c = Config::default();
        c.runtime.period_s = 0.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("runtime.period_s") && e.contains("= 0 "), "{e}");
        let mut c = Config::default();
        c.runtime.priority = 120;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("runtime.priority") && e.contains("120"), "{e}");
        let mut c = Config::default();
        c.validation.max_speed_mps = f64::NAN;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("max_speed_mps")
        );
        let mut c = Config::default();
        c.runtime.service_prefix = "a b".into();
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("service_prefix")
        );
        let mut c = Config::default();
        c.runtime.compute_margin_s = 0.2;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("compute_margin_s")
        );
    }

    #[test]
    fn the_goal_workspace_and_tolerance_bounds_are_checked() {
        let bad = [
            ("goal_x_min_m = -2000.0", "validation.goal_x_min_m"),
            ("goal_y_min_m = nan", "validation.goal_y_min_m"),
            (
                "goal_x_min_m = 3.0\ngoal_x_max_m = 3.0",
                "validation.goal_x_max_m",
            ),
            ("goal_y_max_m = 1e9", "validation.goal_y_max_m"),
            (
                "max_pos_tolerance_m = 0.0",
                "validation.max_pos_tolerance_m",
            ),
            (
                "max_pos_tolerance_m = 11.0",
                "validation.max_pos_tolerance_m",
            ),
            (
                "max_yaw_tolerance_rad = 3.2",
                "validation.max_yaw_tolerance_rad",
            ),
        ];
        for (line, key) in bad {
            let text = format!("[validation]\n{line}\n");
            let e = Config::from_toml_str(&text, "x")
                .and_then(|c| c.validate().map(|_| c))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{line}: {e}");
        }
        // the old shared bound is gone: named as unknown
        let e = Config::from_toml_str("[validation]\nmax_tolerance = 1.0\n", "x").unwrap_err();
        assert!(e.to_string().contains("max_tolerance"), "{e}");
        let c = Config::from_toml_str(
            "[validation]\ngoal_x_min_m = -1.0\ngoal_x_max_m = 4.0\nmax_yaw_tolerance_rad = 0.2\n",
            "x",
        )
        .unwrap();
        c.validate().unwrap();
        let l = c.validation.bounds();
        assert_eq!((l.goal_x, l.max_yaw_tolerance), ((-1.0, 4.0), 0.2));
    }

    #[test]
    fn overrides_replace_file_values_and_ten_ms_is_allowed() {
        let mut c = Config::from_toml_str("[runtime]\nperiod_s = 0.05\ncpu = 1\n", "x").unwrap();
        c.apply(&Overrides {
            period_s: Some(0.01),
            hal: Some(HalBackend::Tiago),
            lockstep: Some(true),
            ..Default::default()
        });
        c.validate().unwrap();
        assert_eq!(c.period_ns(), 10_000_000);
        assert_eq!(c.runtime.cpu, 1);
        assert_eq!(c.runtime.hal, HalBackend::Tiago);
        assert!(c.runtime.lockstep);
        assert_eq!(c.stale_robot_ns(), 30_000_000);
    }

    #[test]
    fn controller_and_mpc_keys_override_the_defaults_and_unknown_ones_are_named() {
        let c = Config::from_toml_str(
            "[mpc]\nhorizon = 12\nformulation = \"condensed\"\nprediction_k = 20.0\n\
             [controller]\nlost_cycles = 7\n[controller.approach]\nv_cruise = 0.25\n",
            "x",
        )
        .unwrap();
        c.validate().unwrap();
        let cc = c.controller_config();
        assert_eq!(cc.mpc.horizon, 12);
        assert_eq!(cc.mpc.formulation, crate::mpc::ocp::Formulation::Condensed);
        assert_eq!(cc.mpc.prediction_k, Some(20.0));
        assert_eq!(cc.task.lost_cycles, 7);
        assert_eq!(cc.task.approach.v_cruise, 0.25);
        // What was not given keeps its default.
        assert_eq!(cc.mpc.sqp_iterations, MpcConfig::default().sqp_iterations);
        assert_eq!(
            cc.task.approach.clearance,
            ApproachConfig::default().clearance
        );
        // The built controller runs with the override.
        let ctrl = crate::controller::Controller::new(cc).unwrap();
        assert_eq!(ctrl.mpc().config().horizon, 12);

        for (text, key) in [
            ("[mpc]\nhorizn = 30\n", "horizn"),
            ("[controller]\nlost = 3\n", "lost"),
            ("[controller.approach]\ncruise = 0.3\n", "cruise"),
        ] {
            let e = Config::from_toml_str(text, "x").unwrap_err().to_string();
            assert!(e.contains(&format!("unknown field `{key}`")), "{e}");
        }
        let e = Config::from_toml_str("[mpc]\nformulation = \"dense\"\n", "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dense") && e.contains("condensed"), "{e}");
    }

    #[test]
    fn the_written_toml_parses_back_to_the_same_configuration() {
        let mut c = Config::default();
        c.runtime.record = Some(PathBuf::from("/tmp/run.mcap"));
        c.runtime.hal = HalBackend::Tiago;
        c.runtime.robot_pose_source = RobotPoseSource::Odometry;
        c.mpc.phi_max = 1.0f64.next_down();
        c.mpc.prediction_substeps = Some(3);
        c.controller.approach.k_lateral = 0.1 + 0.2;
        let text = c.to_toml().unwrap();
        let back = Config::from_toml_str(&text, "written").unwrap();
        assert_eq!(back, c);
        assert_eq!(back.mpc.phi_max.to_bits(), c.mpc.phi_max.to_bits());
        let d = Config::default();
        assert_eq!(
            Config::from_toml_str(&d.to_toml().unwrap(), "written").unwrap(),
            d
        );
    }

    #[test]
    fn the_box_table_gives_the_model_parameters() {
        let c = Config::from_toml_str("[box]\nmass_kg = 3.0\n", "x").unwrap();
        c.validate().unwrap();
        let b = c.body.params();
        assert_eq!(b.mass, 3.0);
        assert_eq!(b.depth, 0.565);
        let bad = Config::from_toml_str("[box]\nmu = -1.0\n", "x").unwrap();
        assert!(bad.validate().unwrap_err().to_string().contains("box.mu"));
    }
    #[test]
    fn the_give_up_keys_are_range_checked_by_name() {
        let c = Config::from_toml_str("[controller]\nmax_reapproaches = 3\n", "x").unwrap();
        c.validate().unwrap();
        assert_eq!(c.controller_config().task.max_reapproaches, 3);
        for (text, key) in [
            (
                "[controller]\nmax_reapproaches = 5000\n",
                "controller.max_reapproaches",
            ),
            (
                "[controller]\nknocked_out = 0.5\n",
                "controller.knocked_out",
            ),
        ] {
            let e = Config::from_toml_str(text, "x")
                .unwrap()
                .validate()
                .unwrap_err();
            assert!(e.to_string().contains(key), "{e}");
        }
        let e = Config::from_toml_str("[controller]\nmax_reapproaches = -1\n", "x").unwrap_err();
        assert!(e.to_string().contains("max_reapproaches"), "{e}");
    }
}
