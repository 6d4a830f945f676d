//! The scenario parser: the shipped example, and errors that name file, line and field.

use basepush_dynamics::integrator::Integrator;
use basepush_dynamics::scenario::{Scenario, ScenarioError, SensorStream, Sensors};
use basepush_dynamics::world::World;
use basepush_dynamics::{BoxParams, FrictionLaw, FrictionModel, FrictionParams, RobotParams};

const EXAMPLE: &str = include_str!("../../config/scenarios/tiago-box.toml");
const ORIGIN: &str = "config/scenarios/x.toml";

/// The example with the line that starts with `key =` replaced by `new` (or removed
/// when `new` is empty), and the 1-based line number of that line.
fn edit(key: &str, new: &str) -> (String, usize) {
    let mut at = None;
    let lines: Vec<String> = EXAMPLE
        .lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let hit = at.is_none() && l.split('=').next().is_some_and(|k| k.trim() == key);
            if hit {
                at = Some(i + 1);
                (!new.is_empty()).then(|| new.to_owned())
            } else {
                Some(l.to_owned())
            }
        })
        .collect();
    let at = at.unwrap_or_else(|| panic!("no line `{key} =` in the example"));
    (lines.join("\n") + "\n", at)
}

/// The line of the first line equal to `text`.
fn line_of(text: &str, line: &str) -> usize {
    1 + text
        .lines()
        .position(|l| l.trim() == line)
        .unwrap_or_else(|| panic!("no line {line}"))
}

fn parse_err(text: &str) -> ScenarioError {
    match Scenario::from_str(text, ORIGIN) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts that the error is about `field` at `line` and that its message says so.
fn assert_field(e: &ScenarioError, field: &str, line: usize) {
    assert_eq!(e.field(), Some(field), "{e}");
    assert_eq!(e.line(), Some(line), "{e}");
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{ORIGIN}:{line}: {field}: ")),
        "{shown}"
    );
}

#[test]
fn the_example_is_the_paper_box_and_the_pmb2() {
    let s = Scenario::from_str(EXAMPLE, "tiago-box.toml").unwrap();
    assert_eq!(s.origin, "tiago-box.toml");
    assert_eq!(s.body, BoxParams::paper());
    assert_eq!(s.robot, RobotParams::pmb2());
    assert_eq!(
        s.friction,
        FrictionParams {
            law: FrictionLaw::Isotropic,
            k: 50.0,
            model: FrictionModel::Patch { resolution: 16 },
        }
    );
    assert_eq!(s.robot_pose, [-0.5525, 0.0, 0.0]);
    assert_eq!(s.box_pose, [0.0, 0.0, 0.0]);
    assert_eq!(s.dt, 0.001);
    assert_eq!(s.integrator, Integrator::Rk4);
    assert_eq!(s.sensors, Sensors::default());
    assert_eq!(s.footprint.vertices()[2], [0.2825, 0.3775]);
    let w = World::new(s.world_config(), s.robot_pose, s.box_pose).unwrap();
    assert!(w.state().in_contact, "the example starts touching");
}

#[test]
fn load_reads_the_shipped_file_and_names_a_missing_one() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/tiago-box.toml"
    );
    let s = Scenario::load(path).unwrap();
    assert_eq!(s.origin, path);
    let e = Scenario::load("/nonexistent/nowhere.toml").unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/nowhere.toml: cannot read"),
        "{e}"
    );
}

#[test]
fn a_bad_value_names_file_line_field_and_value() {
    let (text, line) = edit("mass", "mass = -1");
    let e = parse_err(&text);
    assert_eq!(
        e.to_string(),
        format!("{ORIGIN}:{line}: box.mass: must be > 0 kg, got -1")
    );
    for (key, bad, field, says) in [
        ("depth", "depth = 0", "box.depth", "must be > 0 m"),
        ("width", "width = -0.3", "box.width", "must be > 0 m"),
        ("mu", "mu = -0.1", "box.mu", "must be ≥ 0"),
        ("k", "k = 0", "friction.k", "must be > 0 s/m"),
        (
            "resolution",
            "resolution = 0",
            "friction.resolution",
            "≥ 1, got 0",
        ),
        (
            "resolution",
            "resolution = -3",
            "friction.resolution",
            "≥ 1, got -3",
        ),
        ("radius", "radius = 0", "robot.radius", "must be > 0 m"),
        ("wheel_lag", "wheel_lag = -0.01", "robot.wheel_lag", "≥ 0 s"),
        ("a_max", "a_max = 0", "robot.a_max", "> 0 m/s²"),
        ("dt", "dt = 0", "sim.dt", "must be > 0 s, got 0"),
        ("dt", "dt = -0.001", "sim.dt", "got -0.001"),
        ("mass", "mass = nan", "box.mass", "got NaN"),
        ("mu", "mu = inf", "box.mu", "got inf"),
        ("v_min", "v_min = -inf", "robot.v_min", "finite"),
        (
            "v_max",
            "v_max = -0.5",
            "robot.v_max",
            "≥ robot.v_min = -0.2",
        ),
    ] {
        let (text, line) = edit(key, bad);
        let e = parse_err(&text);
        assert_field(&e, field, line);
        assert!(e.to_string().contains(says), "{bad}: {e}");
    }
}

#[test]
fn an_unknown_key_is_named() {
    let (text, line) = edit("mu", "mu = 0.4\ncolour = \"brown\"");
    let e = parse_err(&text);
    assert_field(&e, "box.colour", line + 1);
    assert!(e.to_string().contains("unknown key"), "{e}");
    assert!(
        e.to_string().contains("`inertia`"),
        "lists the allowed keys: {e}"
    );

    let text = format!("{EXAMPLE}\n[wind]\nspeed = 3\n");
    let e = parse_err(&text);
    assert_field(&e, "wind", line_of(&text, "[wind]"));

    let text = format!("{EXAMPLE}\n[sensors.odometry]\nrat = 50\n");
    let e = parse_err(&text);
    assert_field(&e, "sensors.odometry.rat", line_of(&text, "rat = 50"));
}

#[test]
fn a_missing_key_or_table_is_named() {
    let (text, _) = edit("mass", "");
    let e = parse_err(&text);
    assert_field(&e, "box.mass", line_of(&text, "[box]"));
    assert!(e.to_string().contains("missing key"), "{e}");

    let (text, _) = edit("integrator", "");
    let e = parse_err(&text);
    assert_field(&e, "sim.integrator", line_of(&text, "[sim]"));

    let text = EXAMPLE.replace("[sim]", "[simulation]");
    let e = parse_err(&text);
    assert_eq!(e.field(), Some("simulation"), "{e}");
    assert!(e.to_string().contains("unknown key"), "{e}");

    let at = EXAMPLE.find("[sim]").unwrap();
    let e = parse_err(&EXAMPLE[..at]);
    assert_eq!(e.field(), Some("sim"), "{e}");
    assert!(e.to_string().contains("missing table"), "{e}");
}

#[test]
fn a_wrong_type_is_named() {
    for (key, bad, field) in [
        ("mass", "mass = \"heavy\"", "box.mass"),
        ("resolution", "resolution = 16.5", "friction.resolution"),
        ("law", "law = 3", "friction.law"),
        ("robot", "robot = [0.0, 1.0]", "initial.robot"),
        ("box", "box = [0.0, 1.0, \"a\"]", "initial.box"),
        ("dt", "dt = true", "sim.dt"),
    ] {
        let (text, line) = edit(key, bad);
        let e = parse_err(&text);
        assert_field(&e, field, line);
        assert!(
            !e.to_string().contains("f64"),
            "TOML types, not Rust's: {e}"
        );
    }
}

#[test]
fn a_bad_name_lists_the_allowed_ones() {
    for (key, bad, field, says) in [
        (
            "law",
            "law = \"coulomb\"",
            "friction.law",
            "must be \"isotropic\" or \"componentwise\", got \"coulomb\"",
        ),
        (
            "model",
            "model = \"edges\"",
            "friction.model",
            "\"patch\" or \"corners\"",
        ),
        (
            "integrator",
            "integrator = \"euler\"",
            "sim.integrator",
            "\"rk4\" or \"semi-implicit-euler\"",
        ),
    ] {
        let (text, line) = edit(key, bad);
        let e = parse_err(&text);
        assert_field(&e, field, line);
        assert!(e.to_string().contains(says), "{e}");
    }
}

#[test]
fn the_initial_poses_must_not_overlap() {
    let (text, line) = edit("robot", "robot = [-0.5, 0.0, 0.0]");
    let e = parse_err(&text);
    assert_field(&e, "initial.robot", line);
    assert!(e.to_string().contains("inside the box"), "{e}");
    // the box moved onto the robot: still the robot's line, since that is the overlap
    let (text, _) = edit("box", "box = [-0.3, 0.0, 0.0]");
    let e = parse_err(&text);
    assert_eq!(e.field(), Some("initial.robot"), "{e}");
    // apart is fine, and so is touching a corner
    let (text, _) = edit("robot", "robot = [-1.5, 0.2, 1.0]");
    Scenario::from_str(&text, ORIGIN).unwrap();
    let (text, line) = edit("robot", "robot = [-0.5, 0.0, nan]");
    assert_field(&parse_err(&text), "initial.robot[2] (theta)", line);
}

#[test]
fn optional_keys_and_integers() {
    let (text, _) = edit("# inertia", "inertia = 0.25");
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.body.inertia, 0.25);
    let (text, _) = edit("mass", "mass = 2");
    assert_eq!(Scenario::from_str(&text, ORIGIN).unwrap().body.mass, 2.0);
    // corners needs no resolution; patch does
    let (text, _) = edit("resolution", "");
    let e = parse_err(&text);
    assert_field(&e, "friction.resolution", line_of(&text, "[friction]"));
    let text = text.replace("model = \"patch\"", "model = \"corners\"");
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.friction.model, FrictionModel::Corners);
    let (text, _) = edit("integrator", "integrator = \"semi-implicit-euler\"");
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.integrator, Integrator::SemiImplicitEuler);
    let (text, _) = edit("law", "law = \"componentwise\"");
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.friction.law, FrictionLaw::Componentwise);
}

#[test]
fn a_syntax_error_names_its_line() {
    let (text, line) = edit("mu", "mu = = 0.4");
    let e = parse_err(&text);
    assert!(matches!(e, ScenarioError::Syntax { .. }), "{e:?}");
    assert_eq!(e.line(), Some(line));
    assert!(
        e.to_string().starts_with(&format!("{ORIGIN}:{line}: ")),
        "{e}"
    );
}

#[test]
fn sensors_default_override_and_switch_off() {
    let text = format!(
        "{EXAMPLE}\n[sensors]\nnoise = false\n[sensors.object_mocap]\nrate = 200\nlatency = 0.03\ndropout = 0.1\n"
    );
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    let quiet = |d: SensorStream| SensorStream {
        position_noise: 0.0,
        heading_noise: 0.0,
        velocity_noise: 0.0,
        yaw_rate_noise: 0.0,
        ..d
    };
    assert_eq!(s.sensors.robot_mocap, quiet(SensorStream::robot_mocap()));
    assert_eq!(s.sensors.odometry, quiet(SensorStream::odometry()));
    assert_eq!(
        s.sensors.object_mocap,
        SensorStream {
            rate: 200.0,
            latency: 0.03,
            dropout: 0.1,
            ..quiet(SensorStream::object_mocap())
        }
    );
    let text = format!("{EXAMPLE}\n[sensors]\nnoise = false\nlatency = false\ndropout = false\n");
    assert_eq!(
        Scenario::from_str(&text, ORIGIN).unwrap().sensors,
        Sensors::ideal()
    );
    // realistic defaults: something is imperfect on every stream
    let d = Sensors::default();
    for st in [d.robot_mocap, d.odometry, d.object_mocap] {
        assert!(st.latency > 0.0 && st.position_noise > 0.0 && st.dropout > 0.0);
    }
    assert_eq!(
        (d.robot_mocap.rate, d.odometry.rate, d.object_mocap.rate),
        (100.0, 50.0, 100.0)
    );

    for (bad, field, says) in [
        ("dropout = 1.0", "sensors.odometry.dropout", "[0, 1)"),
        ("latency = -0.01", "sensors.odometry.latency", "≥ 0 s"),
        ("rate = 0", "sensors.odometry.rate", "> 0 Hz"),
        (
            "rate = 5000",
            "sensors.odometry.rate",
            "≤ 1/sim.dt = 1000 Hz",
        ),
        (
            "heading_noise = nan",
            "sensors.odometry.heading_noise",
            "got NaN",
        ),
        (
            "latency = true",
            "sensors.odometry.latency",
            "expected a number",
        ),
    ] {
        let text = format!("{EXAMPLE}\n[sensors.odometry]\n{bad}\n");
        let e = parse_err(&text);
        assert_field(&e, field, line_of(&text, bad));
        assert!(e.to_string().contains(says), "{e}");
    }
    let text = format!("{EXAMPLE}\n[sensors]\nnoise = 0\n");
    assert_field(
        &parse_err(&text),
        "sensors.noise",
        line_of(&text, "noise = 0"),
    );
}

#[test]
fn the_commented_sensors_block_of_the_example_states_the_defaults() {
    let at = EXAMPLE
        .find("# [sensors]")
        .expect("a commented [sensors] block");
    let block: String = EXAMPLE[at..]
        .lines()
        .map(|l| l.strip_prefix("# ").unwrap_or(l))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(block.contains("[sensors.object_mocap]"), "{block}");
    let text = format!("{}{block}", &EXAMPLE[..at]);
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.sensors, Sensors::default());
    // and each key is really there: changing one changes the result
    let text = text.replace("velocity_noise = 0.015", "velocity_noise = 0.5");
    let s = Scenario::from_str(&text, ORIGIN).unwrap();
    assert_eq!(s.sensors.object_mocap.velocity_noise, 0.5);
}
