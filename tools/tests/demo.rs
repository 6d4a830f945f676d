//! `basepush demo --mode lockstep` end to end: the real simulator and daemon as
//! processes over iceoryx2, a short goal, then the exit code, `summary.json` and the
//! plot files are checked.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, ensure};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// Builds the two binaries the demo starts, into the directory of `basepush`
/// (the demo looks for them next to itself).
fn build_children(basepush: &Path) -> anyhow::Result<()> {
    let profile_dir = basepush.parent().context("basepush has no directory")?;
    let target = profile_dir.parent().context("no target directory")?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(workspace_root())
        .args([
            "build",
            "--quiet",
            "-p",
            "basepush-hal",
            "--bin",
            "basepush-sim",
        ])
        .args(["-p", "basepush-daemon", "--bin", "basepushd"])
        .env("CARGO_TARGET_DIR", target);
    if profile_dir.ends_with("release") {
        cmd.arg("--release");
    }
    let status = cmd.status().context("running cargo build")?;
    ensure!(
        status.success(),
        "cargo build of basepush-sim/basepushd failed: {status}"
    );
    Ok(())
}

fn size(p: &Path) -> anyhow::Result<u64> {
    Ok(std::fs::metadata(p)
        .with_context(|| format!("{} missing", p.display()))?
        .len())
}

#[test]
fn lockstep_demo_reaches_the_goal_and_writes_its_report() -> anyhow::Result<()> {
    let basepush = PathBuf::from(env!("CARGO_BIN_EXE_basepush"));
    build_children(&basepush)?;
    let out = std::env::temp_dir().join(format!("basepush-demo-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(&basepush)
        .current_dir(workspace_root())
        .args(["demo", "--mode", "lockstep", "--timeout", "90"])
        .args(["--goal", "1.2", "0.3", "0.2", "--out"])
        .arg(&out)
        .output()
        .context("running basepush demo")?;
    let text = format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    ensure!(
        run.status.code() == Some(0),
        "basepush demo exited {}\n{text}",
        run.status
    );

    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).context("reading summary.json")?,
    )?;
    ensure!(json["success"] == serde_json::Value::Bool(true), "{json}");
    let time = json["time_to_goal_s"].as_f64().context("time_to_goal_s")?;
    ensure!(time > 0.5 && time < 120.0, "time_to_goal_s = {time}");
    let pos = json["final_pos_err_m"]
        .as_f64()
        .context("final_pos_err_m")?;
    ensure!((0.0..=0.05).contains(&pos), "final_pos_err_m = {pos}");
    let yaw = json["final_yaw_err_deg"]
        .as_f64()
        .context("final_yaw_err_deg")?;
    ensure!((0.0..=5.0).contains(&yaw), "final_yaw_err_deg = {yaw}");
    let misses = json["deadline_misses"]
        .as_u64()
        .context("deadline_misses")?;
    // Lockstep: the daemon waits for ticks, so no cycle can be late.
    ensure!(misses == 0, "deadline_misses = {misses}");
    for key in ["cycle_compute", "solve"] {
        for q in ["p50_ms", "p99_ms", "max_ms"] {
            let v = json[key][q]
                .as_f64()
                .with_context(|| format!("{key}.{q}"))?;
            ensure!(v.is_finite() && v >= 0.0, "{key}.{q} = {v}");
        }
    }
    ensure!(
        json["solve"]["max_ms"].as_f64().unwrap_or(0.0) > 0.0,
        "the MPC never ran: {json}"
    );

    let svg = std::fs::read_to_string(out.join("trajectory.svg")).context("trajectory.svg")?;
    ensure!(
        svg.starts_with("<svg") && svg.len() > 10_000,
        "svg: {} bytes",
        svg.len()
    );
    let png = std::fs::read(out.join("trajectory.png")).context("trajectory.png")?;
    ensure!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "png: {} bytes",
        png.len()
    );
    ensure!(size(&out.join("truth.csv"))? > 1000, "truth.csv too small");
    std::fs::remove_dir_all(&out)?;
    Ok(())
}

#[test]
fn bad_arguments_exit_2() -> anyhow::Result<()> {
    let basepush = PathBuf::from(env!("CARGO_BIN_EXE_basepush"));
    let run = Command::new(&basepush)
        .current_dir(workspace_root())
        .args(["demo", "--goal", "1", "nan", "0"])
        .output()?;
    ensure!(run.status.code() == Some(2), "exit {}", run.status);
    ensure!(String::from_utf8_lossy(&run.stderr).contains("--goal Y"));
    let run = Command::new(&basepush)
        .current_dir(workspace_root())
        .args(["demo", "--scenario", "/nonexistent.toml"])
        .output()?;
    ensure!(run.status.code() == Some(2), "exit {}", run.status);
    let run = Command::new(&basepush)
        .current_dir(workspace_root())
        .args(["demo", "--robot-pose", "1", "0", "inf"])
        .output()?;
    ensure!(run.status.code() == Some(2), "exit {}", run.status);
    ensure!(String::from_utf8_lossy(&run.stderr).contains("--robot-pose THETA"));
    Ok(())
}

/// issue 17: huge but finite durations used to panic in `Duration::from_secs_f64`;
/// every duration flag now names itself and its range, with exit 2.
#[test]
fn huge_durations_and_bad_goal_flags_exit_2() -> anyhow::Result<()> {
    let basepush = PathBuf::from(env!("CARGO_BIN_EXE_basepush"));
    let cases: [(&[&str], &str); 5] = [
        (&["goal", "1", "0", "0", "--timeout", "1e300"], "--timeout"),
        (&["status", "--once", "--timeout", "1e300"], "--timeout"),
        (&["demo", "--timeout", "1e300"], "--timeout"),
        (&["goal", "--cancel", "--timeout", "1e19"], "--timeout"),
        (
            &["goal", "1", "0", "0", "--id", "18446744073709551615"],
            "--cancel",
        ),
    ];
    for (args, needle) in cases {
        let run = Command::new(&basepush)
            .current_dir(workspace_root())
            .args(args)
            .output()?;
        let err = String::from_utf8_lossy(&run.stderr);
        ensure!(
            run.status.code() == Some(2),
            "{args:?}: exit {} {err}",
            run.status
        );
        ensure!(err.contains(needle), "{args:?}: {err}");
        ensure!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // --cancel takes no target
    let run = Command::new(&basepush)
        .args(["goal", "--cancel", "1", "0", "0"])
        .output()?;
    ensure!(run.status.code() == Some(2), "exit {}", run.status);
    let sim = basepush.with_file_name("basepush-sim");
    if !sim.exists() {
        build_children(&basepush)?;
    }
    let run = Command::new(sim)
        .current_dir(workspace_root())
        .args(["--lockstep-timeout", "1e300"])
        .output()?;
    let err = String::from_utf8_lossy(&run.stderr);
    ensure!(
        run.status.code() == Some(2),
        "sim: exit {} {err}",
        run.status
    );
    ensure!(
        err.contains("--lockstep-timeout") && !err.contains("panicked"),
        "{err}"
    );
    Ok(())
}
