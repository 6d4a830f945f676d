//! Validation of every key of `basepushd.toml`: each bad value is reported with its
//! dotted key, the value and the allowed range ([`ConfigError::Invalid`]); `basepushd`
//! adds the file and exits with status 2. One function per table; `[base]` and
//! `[validation]` are the shared tables of [`basepush_hal::config`].

use basepush_hal::config::{InvalidKey, check, range};

use super::{BoxConfig, Config, ConfigError, RuntimeConfig};
use crate::mpc::ocp::MpcConfig;
use crate::task::TaskConfig;
use crate::task::approach::ApproachConfig;

fn invalid(key: &'static str, v: impl ToString, allowed: &'static str) -> ConfigError {
    InvalidKey::new(key, v, allowed).into()
}

/// `Ok` when the integer `v` lies in `lo..=hi`.
fn count<T: Copy + PartialOrd + ToString>(
    key: &'static str,
    v: T,
    lo: T,
    hi: T,
    allowed: &'static str,
) -> Result<(), InvalidKey> {
    if lo <= v && v <= hi {
        Ok(())
    } else {
        Err(InvalidKey::new(key, v, allowed))
    }
}

impl Config {
    /// Checks every value of every table; the first bad one is reported by key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_runtime(&self.runtime)?;
        self.validation.validate()?;
        self.base.validate()?;
        check_box(&self.body)?;
        check_task(&self.controller)?;
        check_approach(&self.controller.approach)?;
        let a = self.controller.approach.a_engage;
        if a >= self.base.a_max {
            return Err(invalid(
                "controller.approach.a_engage",
                a,
                "below [base] a_max (the base cannot brake harder; at a_max the pre-push pose is overshot)",
            ));
        }
        check_mpc(&self.mpc)?;
        Ok(())
    }
}

/// The `[runtime]` keys.
///
/// Long: one range check per key, in the table's order; split up, the list would
/// only be harder to hold against the table.
fn check_runtime(r: &RuntimeConfig) -> Result<(), ConfigError> {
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

fn check_box(x: &BoxConfig) -> Result<(), ConfigError> {
    range("box.mass_kg", x.mass_kg, 0.01, 1000.0, "0.01 ≤ kg ≤ 1000")?;
    range("box.depth_m", x.depth_m, 0.01, 10.0, "0.01 ≤ m ≤ 10")?;
    range("box.width_m", x.width_m, 0.01, 10.0, "0.01 ≤ m ≤ 10")?;
    range("box.mu", x.mu, 0.0, 2.0, "0 ≤ μ ≤ 2")?;
    Ok(())
}

/// The `[controller]` keys of the task machine.
///
/// Long: one range check per key, in the table's order (see [`check_runtime`]).
fn check_task(t: &TaskConfig) -> Result<(), ConfigError> {
    range(
        "controller.contact_gap",
        t.contact_gap,
        0.0,
        0.5,
        "0 ≤ m ≤ 0.5",
    )?;
    range(
        "controller.moving_speed",
        t.moving_speed,
        0.0,
        5.0,
        "0 ≤ m/s ≤ 5",
    )?;
    check(
        "controller.lost_gap",
        t.lost_gap,
        t.lost_gap > t.contact_gap && t.lost_gap <= 1.0,
        "controller.contact_gap < m ≤ 1",
    )?;
    count(
        "controller.lost_cycles",
        t.lost_cycles,
        1,
        1000,
        "1..=1000 cycles",
    )?;
    count(
        "controller.engage_cycles",
        t.engage_cycles,
        1,
        100_000,
        "1..=100000 cycles",
    )?;
    range(
        "controller.stall_speed",
        t.stall_speed,
        0.0,
        1.0,
        "0 ≤ m/s ≤ 1",
    )?;
    count(
        "controller.stall_cycles",
        t.stall_cycles,
        1,
        100_000,
        "1..=100000 cycles",
    )?;
    count(
        "controller.solver_failures",
        t.solver_failures,
        1,
        1000,
        "1..=1000 cycles",
    )?;
    count(
        "controller.progress_cycles",
        t.progress_cycles,
        1,
        100_000,
        "1..=100000 cycles",
    )?;
    range(
        "controller.progress_step",
        t.progress_step,
        0.0,
        1.0,
        "0 ≤ m ≤ 1",
    )?;
    count(
        "controller.rest_cycles",
        t.rest_cycles,
        0,
        100_000,
        "0..=100000 cycles",
    )?;
    range(
        "controller.rest_distance",
        t.rest_distance,
        0.0,
        1.0,
        "0 ≤ m ≤ 1",
    )?;
    range(
        "controller.rest_angle",
        t.rest_angle,
        0.0,
        std::f64::consts::PI,
        "0 ≤ rad ≤ π",
    )?;
    count(
        "controller.max_reapproaches",
        t.max_reapproaches,
        0,
        1000,
        "0 ≤ re-approaches ≤ 1000",
    )?;
    range(
        "controller.knocked_out",
        t.knocked_out,
        1.0,
        100.0,
        "1 ≤ multiple of the goal's tolerances ≤ 100",
    )?;
    range(
        "controller.turn_distance",
        t.turn_distance,
        0.0,
        10.0,
        "0 ≤ m ≤ 10",
    )?;
    Ok(())
}

fn check_approach(a: &ApproachConfig) -> Result<(), ConfigError> {
    use std::f64::consts::PI;
    let pos = |key, v: f64, hi: f64, allowed| check(key, v, v > 0.0 && v <= hi, allowed);
    pos(
        "controller.approach.clearance",
        a.clearance,
        2.0,
        "0 < m ≤ 2",
    )?;
    range(
        "controller.approach.orbit_margin",
        a.orbit_margin,
        0.0,
        2.0,
        "0 ≤ m ≤ 2",
    )?;
    pos(
        "controller.approach.touch_margin",
        a.touch_margin,
        1.0,
        "0 < m ≤ 1",
    )?;
    pos(
        "controller.approach.orbit_step",
        a.orbit_step,
        PI,
        "0 < rad ≤ π",
    )?;
    pos(
        "controller.approach.v_cruise",
        a.v_cruise,
        2.0,
        "0 < m/s ≤ 2",
    )?;
    pos(
        "controller.approach.omega_cruise",
        a.omega_cruise,
        5.0,
        "0 < rad/s ≤ 5",
    )?;
    pos(
        "controller.approach.k_heading",
        a.k_heading,
        100.0,
        "0 < 1/s ≤ 100",
    )?;
    pos(
        "controller.approach.k_distance",
        a.k_distance,
        100.0,
        "0 < 1/s ≤ 100",
    )?;
    pos(
        "controller.approach.turn_in_place",
        a.turn_in_place,
        PI,
        "0 < rad ≤ π",
    )?;
    pos("controller.approach.pos_tol", a.pos_tol, 1.0, "0 < m ≤ 1")?;
    pos("controller.approach.yaw_tol", a.yaw_tol, PI, "0 < rad ≤ π")?;
    pos(
        "controller.approach.v_engage",
        a.v_engage,
        1.0,
        "0 < m/s ≤ 1",
    )?;
    pos(
        "controller.approach.a_engage",
        a.a_engage,
        5.0,
        "0 < m/s² ≤ 5",
    )?;
    range(
        "controller.approach.k_lateral",
        a.k_lateral,
        0.0,
        100.0,
        "0 ≤ rad/(m s) ≤ 100",
    )?;
    Ok(())
}

fn check_mpc(m: &MpcConfig) -> Result<(), ConfigError> {
    use basepush_dynamics::prediction::MAX_SUBSTEPS;
    use std::f64::consts::FRAC_PI_2;
    count(
        "mpc.horizon",
        m.horizon,
        2,
        4 * MAX_SUBSTEPS,
        "2..=256 nodes",
    )?;
    count("mpc.sqp_iterations", m.sqp_iterations, 1, 20, "1..=20")?;
    count("mpc.qp_max_iter", m.qp_max_iter, 1, 1000, "1..=1000")?;
    check(
        "mpc.early_qp_tol_gap",
        m.early_qp_tol_gap,
        (1e-10..=1.0).contains(&m.early_qp_tol_gap),
        "1e-10 ≤ tolerance ≤ 1",
    )?;
    check(
        "mpc.early_qp_tol_feas",
        m.early_qp_tol_feas,
        (1e-10..=1.0).contains(&m.early_qp_tol_feas),
        "1e-10 ≤ tolerance ≤ 1",
    )?;
    if let Some(k) = m.prediction_k {
        check(
            "mpc.prediction_k",
            k,
            k > 0.0 && k <= 1000.0,
            "0 < s/m ≤ 1000",
        )?;
    }
    if let Some(n) = m.prediction_substeps {
        count("mpc.prediction_substeps", n, 1, MAX_SUBSTEPS, "1..=64")?;
    }
    count("mpc.prediction_patch", m.prediction_patch, 1, 8, "1..=8")?;
    check(
        "mpc.path_speed",
        m.path_speed,
        m.path_speed > 0.0 && m.path_speed <= 5.0,
        "0 < m/s ≤ 5",
    )?;
    check(
        "mpc.path_accel",
        m.path_accel,
        m.path_accel > 0.0 && m.path_accel <= 20.0,
        "0 < m/s² ≤ 20",
    )?;
    check(
        "mpc.path_turn_rate",
        m.path_turn_rate,
        m.path_turn_rate > 0.0 && m.path_turn_rate <= 10.0,
        "0 < rad/s ≤ 10",
    )?;
    check(
        "mpc.path_min_speed",
        m.path_min_speed,
        (0.0..=5.0).contains(&m.path_min_speed),
        "0 ≤ m/s ≤ 5",
    )?;
    check(
        "mpc.path_tangent",
        m.path_tangent,
        m.path_tangent > 0.0 && m.path_tangent <= 3.0,
        "0 < path_tangent ≤ 3",
    )?;
    let weights = [
        ("mpc.w_pos", m.w_pos),
        ("mpc.w_lag", m.w_lag),
        ("mpc.w_yaw", m.w_yaw),
        ("mpc.w_pos_terminal", m.w_pos_terminal),
        ("mpc.w_yaw_terminal", m.w_yaw_terminal),
        ("mpc.w_twist_terminal", m.w_twist_terminal),
        ("mpc.w_yc", m.w_yc),
        ("mpc.w_phi", m.w_phi),
        ("mpc.w_v", m.w_v),
        ("mpc.w_omega", m.w_omega),
        ("mpc.w_a", m.w_a),
        ("mpc.w_alpha", m.w_alpha),
        ("mpc.w_da", m.w_da),
        ("mpc.w_dalpha", m.w_dalpha),
    ];
    for (key, w) in weights {
        range(key, w, 0.0, 1e6, "0 ≤ weight ≤ 1e6")?;
    }
    check(
        "mpc.rho_l1",
        m.rho_l1,
        m.rho_l1 > 0.0 && m.rho_l1 <= 1e9,
        "0 < ρ ≤ 1e9",
    )?;
    range("mpc.rho_l2", m.rho_l2, 0.0, 1e9, "0 ≤ ρ ≤ 1e9")?;
    range("mpc.v_min", m.v_min, 0.0, 1.0, "0 ≤ m/s ≤ 1")?;
    range("mpc.d_stop", m.d_stop, 0.0, 1.0, "0 ≤ m ≤ 1")?;
    check(
        "mpc.d_fade",
        m.d_fade,
        m.d_fade > 0.0 && m.d_fade <= 10.0,
        "0 < m ≤ 10",
    )?;
    check(
        "mpc.v_push_max",
        m.v_push_max,
        m.v_push_max > m.v_min && m.v_push_max <= 5.0,
        "mpc.v_min < m/s ≤ 5",
    )?;
    check(
        "mpc.phi_max",
        m.phi_max,
        m.phi_max > 0.0 && m.phi_max < FRAC_PI_2,
        "0 < rad < π/2 (Eq. 1)",
    )?;
    check(
        "mpc.accel_friction_fraction",
        m.accel_friction_fraction,
        m.accel_friction_fraction > 0.0 && m.accel_friction_fraction < 1.0,
        "0 < f < 1 (Eq. 1: a_max below μ g)",
    )?;
    range("mpc.yc_margin", m.yc_margin, 0.0, 1.0, "0 ≤ m ≤ 1")?;
    range("mpc.lambda_min", m.lambda_min, 0.0, 1000.0, "0 ≤ N ≤ 1000")?;
    Ok(())
}
