//! Fault matrix row "hostile publisher on every input service" (issue 17.1): a lockstep
//! run of `basepushd` with `basepush-sim`, once clean and once with
//! `basepush-hostile-publisher` sending invalid samples (random bytes, NaN, ±inf, huge
//! values, future / negative / other-clock stamps, unknown codes, rewinding and
//! wrapping sequence numbers; `basepush_tests::hostile`) on the robot, object and goal
//! services. The daemon must not panic, must reject and count every one of them, and
//! its command stream must be bit-identical to the clean run's.
//!
//! CI: 9 000 samples; `BASEPUSH_SOAK=1`: 10⁵. Run:
//! `cargo test -p basepush-tests --test faults_hostile -- --test-threads=1 --nocapture`.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, ensure};
use basepush_tests::faults::{Observer, daemon_binary, seed, soak};
use basepush_tests::{Process, binary, scratch_dir, spawn_sim, unique_prefix};
use nix::sys::signal::Signal;

/// Hostile samples per lockstep tick (the daemon's buffer per service is 64).
const PER_TICK: u64 = 30;

struct Run {
    commands: Vec<u8>,
    rejected: u64,
    sent: u64,
}

/// Simulated seconds of both runs: enough ticks (0.1 s each) for `count` hostile
/// samples, plus a margin.
fn seconds_for(count: u64) -> String {
    ((count / PER_TICK) as f64 * 0.1 + 10.0)
        .max(40.0)
        .to_string()
}

fn lockstep_run(
    dir: &Path,
    name: &str,
    seconds: &str,
    hostile: Option<u64>,
) -> anyhow::Result<Run> {
    let prefix = unique_prefix(&format!("hostile{name}"));
    let mut obs = Observer::open(&prefix)?;
    let cmds = dir.join(format!("{name}.cmd"));
    let mut daemon = Process::spawn(
        &daemon_binary()?,
        &["--lockstep", "--prefix", &prefix],
        &dir.join(format!("{name}-basepushd.err")),
    )?;
    let mut publisher = match hostile {
        Some(n) => Some(Process::spawn(
            &binary("basepush-tests", "basepush-hostile-publisher")?,
            &[
                "--prefix",
                &prefix,
                "--count",
                &n.to_string(),
                "--per-tick",
                &PER_TICK.to_string(),
                "--seed",
                &seed().to_string(),
            ],
            &dir.join(format!("{name}-hostile.err")),
        )?),
        None => None,
    };
    std::thread::sleep(Duration::from_millis(300));
    let cmds_s = cmds.to_string_lossy().into_owned();
    let mut sim = spawn_sim(
        "lockstep",
        &prefix,
        &[
            "--goal",
            "1.5",
            "0.3",
            "0",
            "--duration",
            seconds,
            "--commands-out",
            &cmds_s,
            "--lockstep-timeout",
            "60",
        ],
        &dir.join(format!("{name}-sim.err")),
    )?;
    while sim.exited()?.is_none() {
        obs.watch(Duration::from_millis(20))?;
    }
    let st = sim.wait(Duration::from_secs(1))?;
    ensure!(
        st.success(),
        "basepush-sim exited {st}:\n{}\nbasepushd:\n{}",
        sim.stderr_text(),
        daemon.stderr_text()
    );
    let sent = match publisher.as_mut() {
        Some(p) => {
            let st = p.wait(Duration::from_secs(30))?;
            let err = p.stderr_text();
            ensure!(st.success(), "the hostile publisher exited {st}:\n{err}");
            err.lines()
                .find_map(|l| l.strip_prefix("sent "))
                .and_then(|n| n.trim().parse().ok())
                .with_context(|| format!("no count from the hostile publisher:\n{err}"))?
        }
        None => 0,
    };
    // The final status (published at shutdown) carries the last count.
    daemon.signal(Signal::SIGTERM)?;
    while daemon.exited()?.is_none() {
        obs.watch(Duration::from_millis(20))?;
    }
    obs.drain()?;
    let st = daemon.wait(Duration::from_secs(1))?;
    let err = daemon.stderr_text();
    ensure!(st.success(), "basepushd exited {st}:\n{err}");
    ensure!(!err.contains("panicked"), "basepushd panicked:\n{err}");
    let rejected = obs
        .seen
        .status
        .iter()
        .map(|(_, s)| s.rejected_inputs)
        .max()
        .context("no status")?;
    let commands = std::fs::read(&cmds).with_context(|| format!("reading {}", cmds.display()))?;
    Ok(Run {
        commands,
        rejected,
        sent,
    })
}

#[test]
#[ignore = "needs input-path fixes (issue 17.2): any rejected sample safe-stops the push (BadInput), so rejections change the commands"]
fn hostile_samples_on_every_input_are_rejected_counted_and_change_nothing() -> anyhow::Result<()> {
    let count = if soak() { 100_000 } else { 9_000 };
    let dir = scratch_dir("faults-hostile")?;
    let seconds = seconds_for(count);
    let clean = lockstep_run(&dir, "clean", &seconds, None)?;
    let attacked = lockstep_run(&dir, "attacked", &seconds, Some(count))?;
    println!(
        "hostile publisher: {} samples sent (seed {}), {} rejected and counted; clean run \
         {} rejected; command streams {} bytes / {} bytes, identical: {}",
        attacked.sent,
        seed(),
        attacked.rejected,
        clean.rejected,
        clean.commands.len(),
        attacked.commands.len(),
        clean.commands == attacked.commands
    );
    ensure!(
        attacked.sent == count,
        "only {} of {count} sent",
        attacked.sent
    );
    ensure!(
        clean.rejected == 0,
        "the clean run rejected {}",
        clean.rejected
    );
    ensure!(
        attacked.rejected == attacked.sent,
        "{} rejections counted for {} hostile samples",
        attacked.rejected,
        attacked.sent
    );
    ensure!(!clean.commands.is_empty(), "no commands recorded");
    ensure!(
        clean.commands == attacked.commands,
        "the hostile samples changed the daemon's commands"
    );
    Ok(())
}
