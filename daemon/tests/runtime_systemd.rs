//! The shipped systemd unit: `systemd-analyze verify` accepts it without a single
//! warning (with ExecStart pointed at the binary under test), and it carries the
//! settings the real-time daemon depends on.

use std::path::PathBuf;
use std::process::Command;

const UNIT: &str = include_str!("../../systemd/basepushd.service");

fn analyze_available() -> bool {
    match Command::new("systemd-analyze").arg("--version").output() {
        Ok(o) => o.status.success(),
        Err(_) => false,
    }
}

/// Runs `systemd-analyze verify` on `text` saved as `basepushd.service` in a fresh
/// directory; returns (success, everything it printed).
fn verify(text: &str, tag: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("basepushd-unit-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path: PathBuf = dir.join("basepushd.service");
    std::fs::write(&path, text).unwrap();
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .env("SYSTEMD_LOG_COLOR", "0")
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), printed)
}

fn with_local_binary(text: &str) -> String {
    text.replace("/usr/local/bin/basepushd", env!("CARGO_BIN_EXE_basepushd"))
}

#[test]
fn systemd_analyze_verify_accepts_the_unit_without_warnings() {
    if !analyze_available() {
        eprintln!(
            "\n!!!!!!!! SKIPPED: systemd-analyze is not installed here; install the \
             `systemd` package to run this check !!!!!!!!\n"
        );
        return;
    }
    let (ok, printed) = verify(&with_local_binary(UNIT), "good");
    assert!(ok, "systemd-analyze verify failed:\n{printed}");
    let relevant: Vec<&str> = printed
        .lines()
        .filter(|l| l.contains("basepushd.service"))
        .collect();
    assert!(relevant.is_empty(), "systemd-analyze warned:\n{printed}");

    // The check can fail: a typo in the type and a missing binary are caught.
    let broken = with_local_binary(UNIT)
        .replace("Type=notify", "Type=notifyy")
        .replace(env!("CARGO_BIN_EXE_basepushd"), "/nonexistent/basepushd");
    let (ok, printed) = verify(&broken, "bad");
    assert!(!ok, "a broken unit passed:\n{printed}");
    assert!(printed.contains("notifyy"), "{printed}");
}

fn value(key: &str) -> Option<&'static str> {
    UNIT.lines()
        .map(str::trim)
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

#[test]
fn the_unit_has_the_settings_the_daemon_depends_on() {
    assert_eq!(value("Type"), Some("notify"));
    assert_eq!(value("Restart"), Some("on-failure"));
    assert_eq!(value("RemoveIPC"), Some("no"));
    assert_eq!(value("LimitMEMLOCK"), Some("infinity"));
    assert_eq!(value("KillSignal"), Some("SIGTERM"));
    assert_eq!(value("RestartPreventExitStatus"), Some("2"));
    let watchdog = value("WatchdogSec").expect("WatchdogSec");
    assert!(watchdog.ends_with('s'));
    let rtprio: u32 = value("LimitRTPRIO").unwrap().parse().unwrap();
    let exec = value("ExecStart").unwrap();
    let prio: u32 = exec
        .split_whitespace()
        .skip_while(|w| *w != "--priority")
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        prio <= rtprio,
        "SCHED_FIFO {prio} above LimitRTPRIO {rtprio}"
    );
    assert!(value("CPUAffinity").is_some());
    assert_eq!(value("User"), Some("basepush"));
    assert!(
        value("DynamicUser").is_none(),
        "DynamicUser forces RemoveIPC=yes"
    );
}
