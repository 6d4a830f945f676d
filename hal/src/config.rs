//! The configuration tables every process that drives the base shares: `[base]` (the
//! base's kinematics and limits) and `[validation]` (the plausibility bounds of inbound
//! samples). `basepushd.toml` and `tiago-bridge.toml` both hold them, and `basepush
//! eval` fills the daemon's, so the daemon, the evaluation and the bridge describe
//! the base, and judge samples, with one piece of code.
//!
//! Unknown keys are rejected by name (`deny_unknown_fields`); [`BaseConfig::validate`]
//! and [`ValidationConfig::validate`] name the first bad key with its value and the
//! allowed range.

use basepush_dynamics::RobotParams;
use basepush_ipc_types::InputBounds;
use serde::{Deserialize, Serialize};

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("configuration key `{key}` = {value} is invalid: allowed {allowed}")]
pub struct InvalidKey {
    /// The dotted key, e.g. `base.v_max`.
    pub key: &'static str,
    /// Its value, as given.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

impl InvalidKey {
    /// The error for `key` = `value`.
    pub fn new(key: &'static str, value: impl ToString, allowed: &'static str) -> Self {
        Self {
            key,
            value: value.to_string(),
            allowed,
        }
    }
}

/// `Ok` when `ok` holds (and `v` is finite), else the error for `key` = `v`.
pub fn check(key: &'static str, v: f64, ok: bool, allowed: &'static str) -> Result<(), InvalidKey> {
    if ok && v.is_finite() {
        Ok(())
    } else {
        Err(InvalidKey::new(key, v, allowed))
    }
}

/// `Ok` when `lo ≤ v ≤ hi`.
pub fn range(
    key: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), InvalidKey> {
    check(key, v, (lo..=hi).contains(&v), allowed)
}

/// The `[base]` table: the differential-drive base's kinematics and limits (defaults:
/// the PMB2, docs/design.md §3). [`BaseConfig::robot_params`] is the one mapping onto
/// the [`RobotParams`] the HAL's limiter, the MPC and the bridge use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaseConfig {
    /// Wheel radius r_w, m.
    pub wheel_radius_m: f64,
    /// Wheel separation b, m.
    pub wheel_separation_m: f64,
    /// Lowest forward velocity (reverse when negative), m/s.
    pub v_min: f64,
    /// Highest forward velocity, m/s.
    pub v_max: f64,
    /// Largest |ω|, rad/s.
    pub omega_max: f64,
    /// Largest linear acceleration |a|, m/s².
    pub a_max: f64,
    /// Largest angular acceleration |α|, rad/s².
    pub alpha_max: f64,
}

impl Default for BaseConfig {
    fn default() -> Self {
        let p = RobotParams::pmb2();
        Self {
            wheel_radius_m: p.wheel_radius,
            wheel_separation_m: p.wheel_separation,
            v_min: p.v_min,
            v_max: p.v_max,
            omega_max: p.omega_max,
            a_max: p.a_max,
            alpha_max: p.alpha_max,
        }
    }
}

impl BaseConfig {
    /// The base these values describe: the PMB2's footprint and wheel lag with this
    /// table's kinematics and limits.
    pub fn robot_params(&self) -> RobotParams {
        RobotParams {
            wheel_radius: self.wheel_radius_m,
            wheel_separation: self.wheel_separation_m,
            v_min: self.v_min,
            v_max: self.v_max,
            omega_max: self.omega_max,
            a_max: self.a_max,
            alpha_max: self.alpha_max,
            ..RobotParams::pmb2()
        }
    }

    /// The table of `p`'s kinematics and limits (what `basepush eval` takes from a
    /// scenario's robot).
    pub fn of(p: &RobotParams) -> Self {
        Self {
            wheel_radius_m: p.wheel_radius,
            wheel_separation_m: p.wheel_separation,
            v_min: p.v_min,
            v_max: p.v_max,
            omega_max: p.omega_max,
            a_max: p.a_max,
            alpha_max: p.alpha_max,
        }
    }

    /// Checks every key; the first bad one is named.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        range(
            "base.wheel_radius_m",
            self.wheel_radius_m,
            0.01,
            1.0,
            "0.01 ≤ m ≤ 1",
        )?;
        range(
            "base.wheel_separation_m",
            self.wheel_separation_m,
            0.05,
            5.0,
            "0.05 ≤ m ≤ 5",
        )?;
        range("base.v_min", self.v_min, -5.0, 0.0, "-5 ≤ m/s ≤ 0")?;
        range("base.v_max", self.v_max, 0.01, 5.0, "0.01 ≤ m/s ≤ 5")?;
        range(
            "base.omega_max",
            self.omega_max,
            0.01,
            10.0,
            "0.01 ≤ rad/s ≤ 10",
        )?;
        range("base.a_max", self.a_max, 0.01, 20.0, "0.01 ≤ m/s² ≤ 20")?;
        range(
            "base.alpha_max",
            self.alpha_max,
            0.01,
            50.0,
            "0.01 ≤ rad/s² ≤ 50",
        )
    }
}

/// The `[validation]` table: [`InputBounds`] in TOML form, and how far ahead of the
/// receiver's clock a stamp may lie.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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

    /// `max_future_s` in ns.
    pub fn max_future_ns(&self) -> u64 {
        (self.max_future_s * 1e9) as u64
    }

    /// Checks every key; the first bad one is named.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        let pos = |key, v: f64| check(key, v, v > 0.0, "> 0");
        pos("validation.max_abs_position_m", self.max_abs_position_m)?;
        pos("validation.max_abs_heading_rad", self.max_abs_heading_rad)?;
        pos("validation.max_speed_mps", self.max_speed_mps)?;
        pos("validation.max_yaw_rate_radps", self.max_yaw_rate_radps)?;
        pos(
            "validation.max_wheel_speed_radps",
            self.max_wheel_speed_radps,
        )?;
        // the goal workspace: a non-empty box inside the plausible positions
        let p = self.max_abs_position_m;
        let within_p = "within ±validation.max_abs_position_m";
        range(
            "validation.goal_x_min_m",
            self.goal_x_min_m,
            -p,
            p,
            within_p,
        )?;
        range(
            "validation.goal_y_min_m",
            self.goal_y_min_m,
            -p,
            p,
            within_p,
        )?;
        check(
            "validation.goal_x_max_m",
            self.goal_x_max_m,
            self.goal_x_max_m > self.goal_x_min_m && self.goal_x_max_m <= p,
            "> validation.goal_x_min_m and ≤ validation.max_abs_position_m",
        )?;
        check(
            "validation.goal_y_max_m",
            self.goal_y_max_m,
            self.goal_y_max_m > self.goal_y_min_m && self.goal_y_max_m <= p,
            "> validation.goal_y_min_m and ≤ validation.max_abs_position_m",
        )?;
        range(
            "validation.max_pos_tolerance_m",
            self.max_pos_tolerance_m,
            f64::MIN_POSITIVE,
            10.0,
            "0 < m ≤ 10",
        )?;
        range(
            "validation.max_yaw_tolerance_rad",
            self.max_yaw_tolerance_rad,
            f64::MIN_POSITIVE,
            std::f64::consts::PI,
            "0 < rad ≤ π",
        )?;
        range(
            "validation.max_future_s",
            self.max_future_s,
            0.0,
            10.0,
            "0 ≤ s ≤ 10",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A key and how to break it.
    type Case<T> = (&'static str, fn(&mut T));

    #[test]
    fn defaults_are_the_pmb2_and_valid() {
        let b = BaseConfig::default();
        b.validate().unwrap();
        assert_eq!(b.robot_params(), RobotParams::pmb2());
        assert_eq!(BaseConfig::of(&RobotParams::pmb2()), b);
        let v = ValidationConfig::default();
        v.validate().unwrap();
        assert_eq!(v.bounds(), InputBounds::default());
        assert_eq!(v.max_future_ns(), 50_000_000);
    }

    #[test]
    fn every_base_key_is_range_checked_by_name() {
        let cases: [Case<BaseConfig>; 8] = [
            ("base.wheel_radius_m", |b| b.wheel_radius_m = 0.0),
            ("base.wheel_separation_m", |b| b.wheel_separation_m = -1.0),
            ("base.v_min", |b| b.v_min = 0.1),
            ("base.v_max", |b| b.v_max = f64::NAN),
            ("base.v_max", |b| b.v_max = 0.0),
            ("base.omega_max", |b| b.omega_max = f64::INFINITY),
            ("base.a_max", |b| b.a_max = 0.0),
            ("base.alpha_max", |b| b.alpha_max = 100.0),
        ];
        for (key, set) in cases {
            let mut b = BaseConfig::default();
            set(&mut b);
            let e = b.validate().unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.to_string().contains("allowed"), "{e}");
        }
    }

    #[test]
    fn the_base_table_sets_every_limit() {
        let b: BaseConfig = toml::from_str("v_max = 0.6\nomega_max = 0.7\nv_min = 0.0\n").unwrap();
        b.validate().unwrap();
        let p = b.robot_params();
        assert_eq!((p.v_min, p.v_max, p.omega_max), (0.0, 0.6, 0.7));
        assert_eq!(p.a_max, RobotParams::pmb2().a_max);
        let e = toml::from_str::<BaseConfig>("vmax = 0.6\n").unwrap_err();
        assert!(e.to_string().contains("unknown field `vmax`"), "{e}");
    }

    #[test]
    fn every_validation_key_is_range_checked_by_name() {
        let cases: [Case<ValidationConfig>; 12] = [
            ("validation.max_abs_position_m", |v| {
                v.max_abs_position_m = 0.0
            }),
            ("validation.max_abs_heading_rad", |v| {
                v.max_abs_heading_rad = -1.0
            }),
            ("validation.max_speed_mps", |v| v.max_speed_mps = f64::NAN),
            ("validation.max_yaw_rate_radps", |v| {
                v.max_yaw_rate_radps = 0.0
            }),
            ("validation.max_wheel_speed_radps", |v| {
                v.max_wheel_speed_radps = f64::INFINITY
            }),
            ("validation.goal_x_min_m", |v| v.goal_x_min_m = -2000.0),
            ("validation.goal_y_min_m", |v| v.goal_y_min_m = f64::NAN),
            ("validation.goal_x_max_m", |v| {
                v.goal_x_min_m = 3.0;
                v.goal_x_max_m = 3.0
            }),
            ("validation.goal_y_max_m", |v| v.goal_y_max_m = 1e9),
            ("validation.max_pos_tolerance_m", |v| {
                v.max_pos_tolerance_m = 0.0
            }),
            ("validation.max_yaw_tolerance_rad", |v| {
                v.max_yaw_tolerance_rad = 3.2
            }),
            ("validation.max_future_s", |v| v.max_future_s = 11.0),
        ];
        for (key, set) in cases {
            let mut v = ValidationConfig::default();
            set(&mut v);
            assert_eq!(v.validate().unwrap_err().key, key);
        }
    }
}
