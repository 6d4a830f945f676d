//! Who may drive the base (issue 17.4): iceoryx2's resources are the service user's and
//! group's only (vendored iceoryx2-cal: files `0660`/`0440`, directories `0770`), so a
//! publisher running as another user outside the group is refused by the kernel and
//! nothing it meant to send reaches the controller, while a process of the group gets
//! through. Needs root (to start the publisher as `nobody` with `setpriv`); run with
//! `cargo test -p basepush-tests --test access -- --test-threads=1 --nocapture`.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use basepush_ipc_types::CommandMode;
use basepush_tests::faults::{Observer, drives};
use basepush_tests::{Process, binary, private_iceoryx2_root, scratch_dir, unique_prefix};
use nix::sys::signal::Signal;

/// `setpriv` runs a program with other ids; without it (or without root) the check
/// cannot run.
fn can_switch_users() -> bool {
    nix::unistd::Uid::effective().is_root()
        && std::process::Command::new("setpriv")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
}

/// Runs the test publisher as `uid:gid` (no supplementary groups) in `dir` while
/// `observer` watches; returns its exit status and stderr.
fn publish_as(
    (uid, gid): (u32, u32),
    dir: &Path,
    prefix: &str,
    goal_id: u64,
    observer: &mut Observer,
) -> anyhow::Result<(ExitStatus, String)> {
    let publisher = PathBuf::from(env!("CARGO_BIN_EXE_basepush-test-publisher"));
    let (uid, gid, id) = (
        format!("--reuid={uid}"),
        format!("--regid={gid}"),
        goal_id.to_string(),
    );
    let program = publisher.to_string_lossy().into_owned();
    let args = [
        uid.as_str(),
        gid.as_str(),
        "--clear-groups",
        "--",
        program.as_str(),
        "--prefix",
        prefix,
        "--duration",
        "2.5",
        "--goal-id",
        id.as_str(),
    ];
    let err_file = dir.join(format!("publisher-{goal_id}.err"));
    let mut p = Process::spawn_in(dir, Path::new("setpriv"), &args, &err_file)?;
    let start = Instant::now();
    let status = loop {
        observer.drain()?;
        if let Some(s) = p.exited()? {
            break s;
        }
        ensure!(
            start.elapsed() < Duration::from_secs(20),
            "the publisher hangs"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    // What was on its way when it exited.
    observer.watch(Duration::from_millis(300))?;
    Ok((status, p.stderr_text()))
}

/// Every file and directory under `root` with a permission bit for "others".
fn open_to_others(root: &Path) -> anyhow::Result<Vec<(PathBuf, u32)>> {
    let mut found = Vec::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(dir) = todo.pop() {
        for entry in
            std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))?
        {
            let entry = entry?;
            let meta = entry.metadata()?;
            if meta.permissions().mode() & 0o007 != 0 {
                found.push((entry.path(), meta.mode() & 0o7777));
            }
            if meta.is_dir() {
                todo.push(entry.path());
            }
        }
    }
    Ok(found)
}

#[test]
fn a_publisher_outside_the_group_is_refused_and_a_group_member_gets_through() -> anyhow::Result<()>
{
    if !can_switch_users() {
        eprintln!(
            "\n!!!!!!!! SKIPPED: needs root and setpriv (util-linux) to run a publisher as \
             another user !!!!!!!!\n"
        );
        return Ok(());
    }
    let nobody = nix::unistd::User::from_name("nobody")?.context("no user `nobody`")?;
    let nogroup = nobody.gid.as_raw();
    ensure!(nogroup != 0, "nobody's group is root's");
    let daemon_gid = nix::unistd::Gid::effective().as_raw();

    let dir = scratch_dir("access")?;
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755))?;
    let (config, config_file) = private_iceoryx2_root(&dir)?;
    // SAFETY: this test binary runs this one test, on one thread, and sets the
    // variable before it starts any thread or process; every child inherits it.
    unsafe { std::env::set_var(basepush_ipc_types::ipc::ICEORYX2_CONFIG_ENV, &config_file) };
    let prefix = unique_prefix("access");
    let mut daemon = Process::spawn_in(
        &dir,
        &binary("basepush-daemon", "basepushd")?,
        &["--prefix", &prefix, "--period", "0.1", "--realtime"],
        &dir.join("basepushd.err"),
    )?;
    let mut obs = Observer::open_in(&config, &prefix)?;
    let start = Instant::now();
    while obs.seen.status.is_empty() {
        ensure!(
            start.elapsed() < Duration::from_secs(15),
            "no status from basepushd:\n{}",
            daemon.stderr_text()
        );
        obs.watch(Duration::from_millis(20))?;
    }

    // 1. nobody, in its own group: refused before anything is mapped.
    let (before_c, before_s) = (obs.seen.commands.len(), obs.seen.status.len());
    let (status, err) = publish_as((nobody.uid.as_raw(), nogroup), &dir, &prefix, 41, &mut obs)?;
    println!("as nobody:{nogroup}: {status}; {}", err.trim());
    ensure!(
        status.code() == Some(3),
        "the outsider was not refused ({status}):\n{err}"
    );
    ensure!(err.contains("refused"), "{err}");
    let (c1, s1) = (&obs.seen.commands[before_c..], &obs.seen.status[before_s..]);
    ensure!(!c1.is_empty() && !s1.is_empty(), "the daemon fell silent");
    ensure!(
        c1.iter().all(|(_, c)| c.mode == CommandMode::Stop.code()),
        "the daemon drove while only an outsider published"
    );
    ensure!(
        s1.iter().all(|(_, s)| s.goal_id == 0),
        "the outsider's goal reached the daemon"
    );
    ensure!(
        s1.iter().all(|(_, s)| s.rejected_inputs == 0),
        "samples of the outsider reached the daemon (and were rejected)"
    );

    // 2. the same user with the daemon's group: it gets through, the daemon drives.
    let before_c = obs.seen.commands.len();
    let (status, err) = publish_as(
        (nobody.uid.as_raw(), daemon_gid),
        &dir,
        &prefix,
        42,
        &mut obs,
    )?;
    println!("as nobody:{daemon_gid}: {status}");
    ensure!(
        status.success(),
        "the group member was refused ({status}):\n{err}"
    );
    ensure!(
        obs.seen.status.iter().any(|(_, s)| s.goal_id == 42),
        "the group member's goal never reached the daemon:\n{}",
        daemon.stderr_text()
    );
    ensure!(
        obs.seen.commands[before_c..].iter().any(|(_, c)| drives(c)),
        "the daemon never drove on the group member's samples"
    );

    // Nothing under iceoryx2's root is open to others.
    let open = open_to_others(&dir.join("iox2"))?;
    ensure!(open.is_empty(), "open to others: {open:?}");

    daemon.signal(Signal::SIGTERM)?;
    let st = daemon.wait(Duration::from_secs(10))?;
    ensure!(
        st.success(),
        "basepushd exited {st}:\n{}",
        daemon.stderr_text()
    );
    Ok(())
}
