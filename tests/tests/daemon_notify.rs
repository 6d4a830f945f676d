//! `basepushd` under a stand-in for systemd's notify socket: `READY=1` once it runs,
//! `WATCHDOG=1` while its control loop advances, `STOPPING=1` on SIGTERM, exit 0.

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_tests::{binary, scratch_dir, unique_prefix, workspace_root};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

#[test]
fn ready_watchdog_and_stopping_reach_the_notify_socket() -> anyhow::Result<()> {
    let dir = scratch_dir("daemon-notify")?;
    let socket_path = dir.join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).context("binding the notify socket")?;
    socket.set_read_timeout(Some(Duration::from_millis(100)))?;
    let prefix = unique_prefix("notify");
    let err = std::fs::File::create(dir.join("basepushd.err"))?;
    let daemon = binary("basepush-daemon", "basepushd")?;
    // systemd sets WATCHDOG_PID to the service's pid: `exec` keeps the shell's.
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("WATCHDOG_PID=$$ exec \"$0\" --prefix \"$1\" --period 0.01")
        .arg(&daemon)
        .arg(&prefix)
        .current_dir(workspace_root())
        .env("NOTIFY_SOCKET", &socket_path)
        // 200 ms: WATCHDOG=1 is due every 100 ms from a loop that advances.
        .env("WATCHDOG_USEC", "200000")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()?;

    let mut messages: Vec<(Duration, String)> = Vec::new();
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    let mut terminated = false;
    while start.elapsed() < Duration::from_secs(8) {
        if let Ok(n) = socket.recv(&mut buf) {
            let text = String::from_utf8_lossy(&buf[..n]).into_owned();
            messages.push((start.elapsed(), text));
        }
        if !terminated && start.elapsed() > Duration::from_secs(3) {
            kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM)?;
            terminated = true;
        }
        if let Some(status) = child.try_wait()? {
            ensure!(status.success(), "basepushd exited {status}");
            break;
        }
    }
    let _ = child.kill();
    let status = child.wait()?;
    let has = |m: &str| messages.iter().any(|(_, t)| t.lines().any(|l| l == m));
    let watchdogs = messages
        .iter()
        .filter(|(_, t)| t.lines().any(|l| l == "WATCHDOG=1"))
        .count();
    println!(
        "notify: {} messages, {watchdogs} WATCHDOG=1; first: {:?}",
        messages.len(),
        messages.first()
    );
    ensure!(status.success(), "basepushd exited {status}");
    ensure!(has("READY=1"), "no READY=1: {messages:?}");
    ensure!(has("STOPPING=1"), "no STOPPING=1: {messages:?}");
    // About 3 s of running at one every 100 ms.
    ensure!(
        watchdogs >= 10,
        "only {watchdogs} WATCHDOG=1 in 3 s: {messages:?}"
    );
    let ready_at = messages
        .iter()
        .position(|(_, t)| t.contains("READY=1"))
        .unwrap_or(usize::MAX);
    let first_watchdog = messages
        .iter()
        .position(|(_, t)| t.contains("WATCHDOG=1"))
        .unwrap_or(0);
    ensure!(
        ready_at < first_watchdog,
        "WATCHDOG=1 before READY=1: {messages:?}"
    );
    Ok(())
}
