//! Tests of the configuration: parsing, defaults, overrides, and validation.

use super::*;

const SHIPPED: &str = include_str!("../../../config/basepushd.toml");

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
                        && k.chars()
                            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') =>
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
    let e = Config::from_toml_str("[mpc]\nprediction_friction = \"grid\"\n", "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("grid") && e.contains("gauss"), "{e}");
    let c = Config::from_toml_str(
        "[mpc]\nprediction_friction = \"patch\"\nprediction_patch = 4\n",
        "x",
    )
    .unwrap();
    c.validate().unwrap();
    let m = c.controller_config().mpc;
    assert_eq!(
        (m.prediction_friction, m.prediction_patch),
        (crate::mpc::PredictionFriction::Patch, 4)
    );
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

/// `text` parses, and [`Config::validate`] rejects it naming `key` with an allowed range.
fn rejected(text: &str, key: &str) {
    let c = Config::from_toml_str(text, "t").unwrap_or_else(|e| panic!("{text}: {e}"));
    let e = c.validate().expect_err(text).to_string();
    assert!(
        e.contains(&format!("`{key}`")) && e.contains("allowed"),
        "{text}: {e}"
    );
}

#[test]
fn every_runtime_key_is_range_checked() {
    for (text, key) in [
        ("period_s = 2.0", "runtime.period_s"),
        ("service_prefix = \"a/\"", "runtime.service_prefix"),
        (
            "hal_feedback_timeout_s = 0.0",
            "runtime.hal_feedback_timeout_s",
        ),
        ("stale_robot_periods = 0.5", "runtime.stale_robot_periods"),
        ("stale_object_periods = nan", "runtime.stale_object_periods"),
        ("cpu = -2", "runtime.cpu"),
        ("priority = 100", "runtime.priority"),
        ("status_rate_hz = 0.0", "runtime.status_rate_hz"),
        ("compute_margin_s = -0.1", "runtime.compute_margin_s"),
        ("lockstep_poll_s = 1.0", "runtime.lockstep_poll_s"),
        ("telemetry_capacity = 4", "runtime.telemetry_capacity"),
        ("warn_interval_s = inf", "runtime.warn_interval_s"),
        ("record = \"\"", "runtime.record"),
    ] {
        rejected(&format!("[runtime]\n{text}\n"), key);
    }
}

#[test]
fn the_shared_base_and_validation_tables_are_checked_here_too() {
    rejected("[base]\nv_max = 0.0\n", "base.v_max");
    rejected("[base]\nomega_max = nan\n", "base.omega_max");
    rejected(
        "[validation]\nmax_speed_mps = -1.0\n",
        "validation.max_speed_mps",
    );
    // v_max and ω_max reach the controller and the HAL.
    let c = Config::from_toml_str("[base]\nv_max = 0.5\nomega_max = 0.9\n", "t").unwrap();
    c.validate().unwrap();
    let r = c.controller_config().robot;
    assert_eq!((r.v_max, r.omega_max), (0.5, 0.9));
    let h = crate::runtime::ports::hal_config(&c).robot;
    assert_eq!(h, r);
}

#[test]
fn every_box_key_is_range_checked() {
    for (text, key) in [
        ("mass_kg = 0.0", "box.mass_kg"),
        ("depth_m = 20.0", "box.depth_m"),
        ("width_m = nan", "box.width_m"),
        ("mu = -0.1", "box.mu"),
    ] {
        rejected(&format!("[box]\n{text}\n"), key);
    }
}

#[test]
fn every_controller_key_is_range_checked() {
    for (text, key) in [
        ("lost_cycles = 0", "controller.lost_cycles"),
        ("contact_gap = nan", "controller.contact_gap"),
        ("moving_speed = -1.0", "controller.moving_speed"),
        ("lost_gap = 0.01", "controller.lost_gap"),
        ("engage_cycles = 0", "controller.engage_cycles"),
        ("stall_speed = 2.0", "controller.stall_speed"),
        ("stall_cycles = 0", "controller.stall_cycles"),
        ("solver_failures = 0", "controller.solver_failures"),
        ("progress_cycles = 0", "controller.progress_cycles"),
        ("progress_step = inf", "controller.progress_step"),
        ("rest_cycles = 200000", "controller.rest_cycles"),
        ("rest_distance = -0.01", "controller.rest_distance"),
        ("rest_angle = 4.0", "controller.rest_angle"),
        ("max_reapproaches = 5000", "controller.max_reapproaches"),
        ("knocked_out = 0.5", "controller.knocked_out"),
        ("turn_distance = -0.1", "controller.turn_distance"),
    ] {
        rejected(&format!("[controller]\n{text}\n"), key);
    }
}

#[test]
fn every_approach_key_is_range_checked() {
    for (text, key) in [
        ("clearance = 0.0", "clearance"),
        ("orbit_margin = -0.1", "orbit_margin"),
        ("touch_margin = nan", "touch_margin"),
        ("orbit_step = 4.0", "orbit_step"),
        ("v_cruise = 0.0", "v_cruise"),
        ("omega_cruise = 6.0", "omega_cruise"),
        ("k_heading = 0.0", "k_heading"),
        ("k_distance = -1.0", "k_distance"),
        ("a_engage = 0.0", "a_engage"),
        ("a_engage = 0.5", "a_engage"),
        ("turn_in_place = 0.0", "turn_in_place"),
        ("pos_tol = 0.0", "pos_tol"),
        ("yaw_tol = 4.0", "yaw_tol"),
        ("v_engage = 0.0", "v_engage"),
        ("k_lateral = -1.0", "k_lateral"),
    ] {
        rejected(
            &format!("[controller.approach]\n{text}\n"),
            &format!("controller.approach.{key}"),
        );
    }
}

#[test]
fn every_mpc_key_is_range_checked() {
    let weights = [
        "w_pos",
        "w_lag",
        "w_yaw",
        "w_pos_terminal",
        "w_yaw_terminal",
        "w_twist_terminal",
        "w_yc",
        "w_phi",
        "w_v",
        "w_omega",
        "w_a",
        "w_alpha",
        "w_da",
        "w_dalpha",
    ];
    for w in weights {
        rejected(&format!("[mpc]\n{w} = -1.0\n"), &format!("mpc.{w}"));
        rejected(&format!("[mpc]\n{w} = nan\n"), &format!("mpc.{w}"));
    }
    for (text, key) in [
        ("horizon = 0", "mpc.horizon"),
        ("sqp_iterations = 0", "mpc.sqp_iterations"),
        ("qp_max_iter = 0", "mpc.qp_max_iter"),
        ("early_qp_tol_gap = 0.0", "mpc.early_qp_tol_gap"),
        ("early_qp_tol_gap = nan", "mpc.early_qp_tol_gap"),
        ("early_qp_tol_feas = 2.0", "mpc.early_qp_tol_feas"),
        ("prediction_k = 0.0", "mpc.prediction_k"),
        ("prediction_substeps = 65", "mpc.prediction_substeps"),
        ("prediction_patch = 9", "mpc.prediction_patch"),
        ("prediction_patch = 0", "mpc.prediction_patch"),
        ("path_speed = 0.0", "mpc.path_speed"),
        ("path_speed = 6.0", "mpc.path_speed"),
        ("path_accel = nan", "mpc.path_accel"),
        ("path_turn_rate = 0.0", "mpc.path_turn_rate"),
        ("path_turn_rate = 11.0", "mpc.path_turn_rate"),
        ("path_min_speed = -0.01", "mpc.path_min_speed"),
        ("path_min_speed = nan", "mpc.path_min_speed"),
        ("path_tangent = 0.0", "mpc.path_tangent"),
        ("rho_l1 = 0.0", "mpc.rho_l1"),
        ("rho_l2 = nan", "mpc.rho_l2"),
        ("v_min = -0.1", "mpc.v_min"),
        ("d_stop = 2.0", "mpc.d_stop"),
        ("d_fade = 0.0", "mpc.d_fade"),
        ("v_push_max = 0.01", "mpc.v_push_max"),
        ("phi_max = 1.6", "mpc.phi_max"),
        (
            "accel_friction_fraction = 1.0",
            "mpc.accel_friction_fraction",
        ),
        ("yc_margin = -0.1", "mpc.yc_margin"),
        ("lambda_min = -1.0", "mpc.lambda_min"),
    ] {
        rejected(&format!("[mpc]\n{text}\n"), key);
    }
}

#[test]
fn the_goal_workspace_and_tolerance_bounds_are_checked() {
    for (line, key) in [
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
    ] {
        rejected(&format!("[validation]\n{line}\n"), key);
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
fn the_give_up_keys_reach_the_task_machine() {
    let c = Config::from_toml_str("[controller]\nmax_reapproaches = 3\n", "x").unwrap();
    c.validate().unwrap();
    assert_eq!(c.controller_config().task.max_reapproaches, 3);
    let e = Config::from_toml_str("[controller]\nmax_reapproaches = -1\n", "x").unwrap_err();
    assert!(e.to_string().contains("max_reapproaches"), "{e}");
}
