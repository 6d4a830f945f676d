//! The binary's configuration errors: named key, exit code 2, before anything starts.

use std::process::Command;

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_basepush-tiago-bridge"))
        .args(args)
        .output()
        .expect("run the bridge");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn write(name: &str, text: &str) -> String {
    let p = std::env::temp_dir().join(format!("bridge-cli-{}-{name}.toml", std::process::id()));
    std::fs::write(&p, text).expect("write config");
    p.display().to_string()
}

#[test]
fn unknown_key_exits_2_naming_it() {
    let p = write("unknown", "[timing]\ncommand_timeout = 0.2\n");
    let (code, err) = run(&["--config", &p, "--check-config"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("command_timeout") && err.contains("command_timeout_s"),
        "{err}"
    );
}

#[test]
fn bad_value_exits_2_naming_key_value_and_range() {
    let p = write("bad", "[base]\nomega_max = -1.0\n");
    let (code, err) = run(&["--config", &p, "--check-config"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("base.omega_max") && err.contains("-1") && err.contains("0.01 ≤ rad/s ≤ 10"),
        "{err}"
    );
    let (code, err) = run(&["--cmd-vel-topic", "nav vel", "--check-config"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("ros.cmd_vel_topic"), "{err}");
}

#[test]
fn missing_file_exits_2_and_the_shipped_file_checks() {
    let (code, err) = run(&[
        "--config",
        "/nonexistent/tiago-bridge.toml",
        "--check-config",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/nonexistent/tiago-bridge.toml"), "{err}");
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/tiago-bridge.toml");
    let (code, err) = run(&["--config", shipped, "--check-config"]);
    assert_eq!(code, Some(0), "{err}");
}
