//! `basepush rollout` as a process: exact output format, byte-identical reruns, the
//! command timing, and one message with exit code 2 for every malformed input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_basepush");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
const HEADER: &str =
    "t,x_r,y_r,theta_r,v_r,omega_r,x_o,y_o,theta_o,vx_o,vy_o,omega_o,push_force,in_contact";

fn example_scenario() -> PathBuf {
    Path::new(ROOT).join("config/scenarios/tiago-box.toml")
}

fn example_commands() -> PathBuf {
    Path::new(ROOT).join("config/scenarios/tiago-box-commands.csv")
}

/// A scratch path unique to this test, under cargo's per-target temporary folder.
fn scratch(test: &str, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("rollout-cli")
        .join(test);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

fn write(test: &str, name: &str, text: &str) -> PathBuf {
    let p = scratch(test, name);
    std::fs::write(&p, text).unwrap();
    p
}

fn rollout(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("rollout")
        .args(args)
        .output()
        .expect("the basepush binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts exit code 2 with exactly one non-empty line on stderr that contains every
/// one of `says`, and nothing on stdout.
fn assert_rejected(out: &Output, says: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(out.stdout.is_empty(), "stdout: {:?}", out.stdout);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "no message");
    for want in says {
        assert!(err.contains(want), "{want:?} not in {err}");
    }
    // clap's usage errors start "error:" and add a usage or `--help` hint; ours are a
    // single line that starts with the command's name
    if !lines[0].starts_with("error:") {
        assert_eq!(lines.len(), 1, "one message: {err}");
        assert!(lines[0].starts_with("basepush rollout: "), "{err}");
    }
}

#[test]
fn two_runs_give_byte_identical_files_with_the_exact_header() {
    let a = scratch("identical", "a.csv");
    let b = scratch("identical", "b.csv");
    for out in [&a, &b] {
        let run = rollout(&[
            "--scenario",
            s(&example_scenario()),
            "--commands",
            s(&example_commands()),
            "--out",
            s(out),
            "--duration",
            "6",
        ]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{err}");
        assert!(err.contains("6001 rows") && err.contains(s(out)), "{err}");
    }
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ta, tb, "two runs differ");
    let text = String::from_utf8(ta).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6001);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 14);
        // time is the step index times dt, printed shortest round-trip
        assert_eq!(row[0], format!("{}", k as f64 * 0.001), "row {k}");
        // every float cell is the shortest text of its value: parse and print agree
        for cell in &row[..13] {
            let x: f64 = cell.parse().unwrap();
            assert_eq!(&format!("{x}"), cell);
            assert!(x.is_finite());
        }
        assert!(row[13] == "0" || row[13] == "1", "{}", row[13]);
    }
    // the example starts in contact and pushes at about mu m g = 5.886 N at 0.3 m/s
    assert_eq!(rows[0][13], "1");
    let force: f64 = rows[4000][12].parse().unwrap();
    assert!(
        (force - 0.4 * 1.5 * 9.81).abs() < 0.05,
        "push force {force}"
    );
}

#[test]
fn set_points_take_effect_at_their_step_and_the_tail_sets_the_length() {
    let cmds = write("timing", "c.csv", "t,v,omega\n0.5,0.2,0\n");
    let out = scratch("timing", "out.csv");
    let run = rollout(&[
        "--scenario",
        s(&example_scenario()),
        "--commands",
        s(&cmds),
        "--out",
        s(&out),
        "--tail",
        "0.25",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(
        rows.len(),
        751,
        "0.5 s + 0.25 s tail at 1 ms, t = 0 included"
    );
    assert_eq!(rows[750][0], 0.75);
    // the wheels stay at rest until the set-point's step, then start turning
    assert!(rows[..=500].iter().all(|r| r[4] == 0.0), "moved early");
    assert!(rows[501][4] > 0.0, "did not start at t = 0.5");
    // the wheel model limits the acceleration: a_max = 0.5 m/s² over one step
    assert!(rows[501][4] <= 0.5 * 0.001 + 1e-12, "{}", rows[501][4]);
}

#[test]
fn standard_output_is_an_output() {
    let cmds = write("stdout", "c.csv", "t,v,omega\n0,0.1,0\n");
    let run = rollout(&[
        "--scenario",
        s(&example_scenario()),
        "--commands",
        s(&cmds),
        "--out",
        "-",
        "--duration",
        "0.01",
    ]);
    assert!(run.status.success());
    let text = String::from_utf8(run.stdout).unwrap();
    assert_eq!(text.lines().next(), Some(HEADER));
    assert_eq!(text.lines().count(), 12);
}

#[test]
fn a_bad_scenario_is_one_message_naming_file_line_and_field_and_exit_2() {
    let good = std::fs::read_to_string(example_scenario()).unwrap();
    let bad = good.replace("mass = 1.5", "mass = -1");
    let line = 1 + bad
        .lines()
        .position(|l| l.starts_with("mass = -1"))
        .unwrap();
    let scen = write("bad-scenario", "x.toml", &bad);
    let out = scratch("bad-scenario", "out.csv");
    let run = rollout(&[
        "--scenario",
        s(&scen),
        "--commands",
        s(&example_commands()),
        "--out",
        s(&out),
    ]);
    let want = format!("{}:{line}: box.mass: must be > 0 kg, got -1", s(&scen));
    assert_rejected(&run, &[&want]);
    assert!(!out.exists(), "no output for a bad input");

    let scen = write(
        "bad-scenario",
        "y.toml",
        &good.replace("[sim]", "[sim]\nsubsteps = 4"),
    );
    let run = rollout(&[
        "--scenario",
        s(&scen),
        "--commands",
        s(&example_commands()),
        "--out",
        s(&out),
    ]);
    assert_rejected(&run, &[s(&scen), "sim.substeps", "unknown key"]);
}

#[test]
fn a_bad_command_file_is_one_message_naming_line_and_field_and_exit_2() {
    let cmds = write("bad-commands", "c.csv", "t,v,omega\n0,0.1,0\n1,x,0\n");
    let out = scratch("bad-commands", "out.csv");
    let run = rollout(&[
        "--scenario",
        s(&example_scenario()),
        "--commands",
        s(&cmds),
        "--out",
        s(&out),
    ]);
    let want = format!("{}:3: v: not a number: \"x\"", s(&cmds));
    assert_rejected(&run, &[&want]);
    assert!(!out.exists());
}

#[test]
fn unreadable_inputs_and_bad_arguments_exit_2() {
    let out = scratch("bad-args", "out.csv");
    let (scen, cmds) = (example_scenario(), example_commands());
    let (scen, cmds, outp) = (s(&scen), s(&cmds), s(&out));
    let missing = "/nonexistent/none.toml";
    for (args, says) in [
        (
            vec!["--scenario", missing, "--commands", cmds, "--out", outp],
            vec![missing, "cannot read"],
        ),
        (
            vec!["--scenario", scen, "--commands", missing, "--out", outp],
            vec![missing, "cannot read"],
        ),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                outp,
                "--tail",
                "-1",
            ],
            vec!["--tail", "got -1"],
        ),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                outp,
                "--duration",
                "inf",
            ],
            vec!["--duration", "got inf"],
        ),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                outp,
                "--duration",
                "1e12",
            ],
            vec!["--duration", "steps"],
        ),
        (vec!["--scenario", scen, "--commands", cmds], vec!["--out"]),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                "/nonexistent/dir/o.csv",
            ],
            vec!["--out", "/nonexistent/dir/o.csv", "cannot create"],
        ),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                outp,
                "--tail",
                "1",
                "--duration",
                "2",
            ],
            vec!["--duration"],
        ),
        (
            vec![
                "--scenario",
                scen,
                "--commands",
                cmds,
                "--out",
                outp,
                "--tail",
                "soon",
            ],
            vec!["--tail", "soon"],
        ),
    ] {
        let run = rollout(&args);
        assert_rejected(&run, &says);
        assert!(!out.exists(), "{args:?} wrote output");
    }
}
