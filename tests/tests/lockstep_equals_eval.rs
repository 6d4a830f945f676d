//! Issue 5's check "the same seed twice gives identical command streams, equal to the
//! in-process episode's": one `basepush eval` task run in-process, then the same task
//! through `basepush-sim --mode lockstep` + `basepushd --lockstep` as processes over
//! iceoryx2, twice (daemon first, then simulator first). The three wheel-command
//! streams must agree bit for bit (the f64 bits are in the logs).
//!
//! The task is task 22 of seed 1: the box goes 1.45 m with a 84° turn, which the
//! controller of this commit finishes in about 56 s of simulated time. The goal check
//! is conditional, and the test says which case it met: when the in-process episode
//! succeeded, the process run's true box must end within the success tolerances too;
//! when it did not (the controller is being tuned), only the identity of long,
//! non-trivial streams is asserted. Run one at a time:
//! `cargo test -p basepush-tests --test lockstep_equals_eval -- --test-threads=1`.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, ensure};
use basepush_tests::{Process, binary, scratch_dir, sim_binary, unique_prefix, workspace_root};
use nix::sys::signal::Signal;

const SEED: &str = "1";
const TASK: &str = "22";
/// Simulated seconds of each run: the eval time limit and the simulator's duration.
const SECONDS: &str = "60";
/// The eval's success tolerances (tools/src/cmd/eval/episode.rs).
const POS_TOL: f64 = 0.05;
const YAW_TOL_DEG: f64 = 5.0;

fn path_str(p: &Path) -> anyhow::Result<&str> {
    p.to_str().context("non-UTF-8 path")
}

/// The data lines of a command log (`seq stamp_ns mode left_bits right_bits …`).
fn commands(path: &Path) -> anyhow::Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(str::to_owned)
        .collect())
}

/// The three values after `flag` in the simulator's flags.
fn flag3(args: &[String], flag: &str) -> anyhow::Result<[f64; 3]> {
    let i = args
        .iter()
        .position(|a| a == flag)
        .with_context(|| format!("{flag} missing from sim.args"))?;
    let v: Vec<f64> = args[i + 1..i + 4]
        .iter()
        .map(|s| s.parse::<f64>())
        .collect::<Result<_, _>>()?;
    Ok([v[0], v[1], v[2]])
}

/// The box pose (x_o, y_o, θ_o) in the last row of a truth file.
fn final_box(path: &Path) -> anyhow::Result<[f64; 3]> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let last = text.lines().last().context("empty truth file")?;
    let cols: Vec<f64> = last
        .split(',')
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .with_context(|| format!("truth row {last:?}"))?;
    ensure!(cols.len() >= 9, "truth row {last:?}");
    Ok([cols[6], cols[7], cols[8]])
}

/// One process run of the exported task; returns the command log's path.
fn process_run(
    dir: &Path,
    name: &str,
    sim_args: &[String],
    daemon_first: bool,
) -> anyhow::Result<std::path::PathBuf> {
    let prefix = unique_prefix(&format!("lkeval{name}"));
    let cmds = dir.join(format!("{name}.cmd"));
    let truth = dir.join(format!("{name}.csv"));
    let config = dir.join("basepushd.toml");
    let daemon_args = [
        "--config",
        path_str(&config)?,
        "--lockstep",
        "--prefix",
        &prefix,
    ];
    let mut sim_argv: Vec<&str> = sim_args.iter().map(String::as_str).collect();
    sim_argv.extend([
        "--prefix",
        &prefix,
        // sim.args ends the run by itself: `--duration` is the eval's time limit
        "--commands-out",
        path_str(&cmds)?,
        "--truth-out",
        path_str(&truth)?,
        "--lockstep-timeout",
        "60",
    ]);
    let daemon_bin = binary("basepush-daemon", "basepushd")?;
    let sim_bin = sim_binary()?;
    let daemon_err = dir.join(format!("{name}-basepushd.err"));
    let sim_err = dir.join(format!("{name}-sim.err"));
    let (mut daemon, mut sim) = if daemon_first {
        let d = Process::spawn(&daemon_bin, &daemon_args, &daemon_err)?;
        std::thread::sleep(Duration::from_millis(300));
        (d, Process::spawn(&sim_bin, &sim_argv, &sim_err)?)
    } else {
        let s = Process::spawn(&sim_bin, &sim_argv, &sim_err)?;
        std::thread::sleep(Duration::from_millis(300));
        (Process::spawn(&daemon_bin, &daemon_args, &daemon_err)?, s)
    };
    let status = sim.wait(Duration::from_secs(300))?;
    ensure!(
        status.success(),
        "basepush-sim exited {status}:\n{}\nbasepushd:\n{}",
        sim.stderr_text(),
        daemon.stderr_text()
    );
    daemon.signal(Signal::SIGTERM)?;
    let status = daemon.wait(Duration::from_secs(20))?;
    ensure!(
        status.success(),
        "basepushd exited {status}:\n{}",
        daemon.stderr_text()
    );
    Ok(cmds)
}

#[test]
fn lockstep_processes_give_the_in_process_episodes_command_stream_bit_for_bit() -> anyhow::Result<()>
{
    let dir = scratch_dir("lockstep-equals-eval")?;
    let eval_cmds = dir.join("eval.cmd");
    let report = dir.join("eval.json");
    let out = std::process::Command::new(binary("basepush-tools", "basepush")?)
        .current_dir(workspace_root())
        .args([
            "eval",
            "--seed",
            SEED,
            "--task",
            TASK,
            "--time-limit",
            SECONDS,
        ])
        .args(["--export-task", path_str(&dir)?])
        .args(["--commands-out", path_str(&eval_cmds)?])
        .args(["--out", path_str(&report)?])
        .output()
        .context("running basepush eval")?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    ensure!(
        out.status.success(),
        "basepush eval failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let succeeded = stdout.contains("eval: 1/1 succeeded");
    let sim_args: Vec<String> = std::fs::read_to_string(dir.join("sim.args"))?
        .lines()
        .map(str::to_owned)
        .collect();
    let goal = flag3(&sim_args, "--goal")?;

    let first = process_run(&dir, "first", &sim_args, true)?;
    let second = process_run(&dir, "second", &sim_args, false)?;
    let (a, b, e) = (commands(&first)?, commands(&second)?, commands(&eval_cmds)?);

    // The two process runs: identical, whichever process started first.
    ensure!(
        a.len() == 600,
        "{} commands in the first process run",
        a.len()
    );
    if let Some(k) = (0..a.len()).find(|&k| a.get(k) != b.get(k)) {
        anyhow::bail!(
            "the process runs differ at command {k}:\n{:?}\n{:?}",
            a[k],
            b.get(k)
        );
    }
    ensure!(a.len() == b.len(), "{} vs {} commands", a.len(), b.len());
    // The in-process episode: the same stream, up to where it stopped (done and at
    // rest, or the time limit).
    // A 1.45 m push takes well over 10 s of simulated time whatever the tuning.
    ensure!(
        e.len() >= 100,
        "the episode wrote only {} commands",
        e.len()
    );
    if let Some(k) = (0..e.len()).find(|&k| a.get(k) != e.get(k)) {
        anyhow::bail!(
            "the in-process episode differs from the processes at command {k}:\n\
             eval:      {:?}\nprocesses: {:?}",
            e[k],
            a.get(k)
        );
    }
    // Non-trivial: most commands drive the wheels, at many different speeds.
    let moving: Vec<&str> = e
        .iter()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            (f.get(2) == Some(&"0") && f.get(3) != Some(&"0000000000000000")).then(|| f[3])
        })
        .collect();
    let mut distinct = moving.clone();
    distinct.sort_unstable();
    distinct.dedup();
    ensure!(
        moving.len() >= e.len() / 2 && distinct.len() >= e.len() / 4,
        "{} driving commands, {} distinct left wheel speeds of {}",
        moving.len(),
        distinct.len(),
        e.len()
    );

    let [x, y, th] = final_box(&dir.join("first.csv"))?;
    let pos_err = (x - goal[0]).hypot(y - goal[1]);
    let d = th - goal[2];
    let yaw_err_deg = d.sin().atan2(d.cos()).abs().to_degrees();
    if succeeded {
        ensure!(
            pos_err <= POS_TOL && yaw_err_deg <= YAW_TOL_DEG,
            "the episode succeeded in-process but the process run's box ends {pos_err:.3} m / \
             {yaw_err_deg:.2}° from the goal"
        );
        println!(
            "goal reached: {} identical commands (eval {}), box {pos_err:.3} m / \
             {yaw_err_deg:.2}° from the goal",
            a.len(),
            e.len()
        );
    } else {
        println!(
            "goal NOT reached in {SECONDS} s by this controller (eval: {}); asserted only that \
             {} long, non-trivial command streams are identical; box {pos_err:.3} m / \
             {yaw_err_deg:.2}° from the goal",
            stdout.trim(),
            a.len()
        );
    }
    Ok(())
}

#[test]
fn bad_task_flags_exit_2_naming_the_flag() -> anyhow::Result<()> {
    let sim = sim_binary()?;
    for (args, named) in [
        (&["--goal", "1", "nan", "0"][..], "--goal"),
        (
            &["--goal", "1", "0", "0", "--goal-tolerance", "0", "3"][..],
            "--goal-tolerance",
        ),
        (&["--robot-pose", "-1", "inf", "0"][..], "--robot-pose"),
        (&["--box", "-1", "0.5", "0.5", "0.4"][..], "--box MASS"),
    ] {
        let out = std::process::Command::new(&sim)
            .current_dir(workspace_root())
            .args(args)
            .args(["--prefix", &unique_prefix("badflags")])
            .output()?;
        let err = String::from_utf8_lossy(&out.stderr);
        ensure!(
            out.status.code() == Some(2),
            "{args:?}: {:?} {err}",
            out.status
        );
        ensure!(err.contains(named), "{args:?}: {err}");
    }
    let out = std::process::Command::new(binary("basepush-tools", "basepush")?)
        .current_dir(workspace_root())
        .args(["eval", "--print-task"])
        .output()?;
    ensure!(
        out.status.code() == Some(2),
        "eval --print-task without --task"
    );
    Ok(())
}
