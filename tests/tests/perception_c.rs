//! The C perception API (`capi/`, issue 16) against the real processes. Run one at a
//! time: `cargo test -p basepush-tests --test perception_c -- --test-threads=1
//! --nocapture`. Needs a C compiler (`cc`).
//!
//! * `basepush.h`'s structs and codes equal the Rust payloads' sizes, alignments,
//!   offsets and codes (a C program compiled here prints them; they are compared with
//!   the description generated from the Rust definitions);
//! * the C example perception process, compiled with `cc` against the shared library,
//!   publishes the box at 30 Hz and closes the loop in real time with `basepush-sim
//!   --no-object-state` and `basepushd`: the box reaches the goal;
//! * NaN, infinite, out-of-range, stale and future-stamped samples sent through the C
//!   API are rejected by the daemon, counted, and never used (lockstep: the counts are
//!   exact).

mod perception_common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use anyhow::{Context, bail, ensure};
use basepush_ipc_types::layout::{codes, payload_layouts};
use basepush_tests::{Process, library_dir, scratch_dir, unique_prefix, workspace_root};
use nix::sys::signal::Signal;
use perception_common::{
    Mode, Run, build_binaries, describe, ensure_goal_reached, ensure_rejected, goal_command,
    nothing_bad_reached_the_controller, time_to_done, wait_for_line,
};

/// The directory of `libbasepush_capi.so`, built for this test's profile.
fn capi_dir() -> anyhow::Result<PathBuf> {
    let dir = library_dir("basepush-capi")?;
    ensure!(
        dir.join("libbasepush_capi.so").exists(),
        "no libbasepush_capi.so in {} after the build",
        dir.display()
    );
    Ok(dir)
}

/// Compiles `source` (relative to the workspace) with `cc` against the C API.
fn compile(source: &str, out: &Path) -> anyhow::Result<()> {
    let lib = capi_dir()?;
    let status = Command::new("cc")
        .current_dir(workspace_root())
        .args([
            "-std=gnu11",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            "-I",
            "capi/include",
            source,
            "-o",
        ])
        .arg(out)
        .arg(format!("-L{}", lib.display()))
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-lbasepush_capi", "-lm"])
        .status()
        .context("running cc (is a C compiler installed?)")?;
    ensure!(status.success(), "cc {source} failed: {status}");
    Ok(())
}

#[test]
fn the_c_header_matches_the_rust_definitions() -> anyhow::Result<()> {
    let dir = scratch_dir("c-layout")?;
    let exe = dir.join("print_layout");
    compile("capi/tests/print_layout.c", &exe)?;
    let out = Command::new(&exe).output()?;
    ensure!(out.status.success(), "print_layout failed");
    let text = String::from_utf8(out.stdout)?;
    let rust = payload_layouts();
    let mut checked = 0;
    let mut errors = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.first() == Some(&"code") {
            let [_, e, v, c] = w[..] else {
                bail!("unexpected line {line}");
            };
            let rust = codes();
            let found = rust
                .iter()
                .find(|(name, _)| *name == e)
                .and_then(|(_, vs)| vs.iter().find(|(n, _)| *n == v));
            match found {
                Some((_, code)) if code.to_string() == c => {}
                _ => errors.push(format!("{line}: Rust {found:?}")),
            }
            checked += 1;
            continue;
        }
        let Some(p) = w
            .first()
            .and_then(|n| rust.iter().find(|p| p.rust_name == *n))
        else {
            bail!("no Rust payload for {line}");
        };
        match w[1..] {
            ["size", size, "align", align] => {
                if size.parse::<usize>()? != p.size || align.parse::<usize>()? != p.align {
                    errors.push(format!("{line}: Rust size {} align {}", p.size, p.align));
                }
            }
            ["field", name, offset, size] => {
                let f = p.fields.iter().find(|f| f.name == name);
                match f {
                    Some(f)
                        if f.offset == offset.parse::<usize>()?
                            && f.size == size.parse::<usize>()? => {}
                    _ => errors.push(format!("{line}: Rust {f:?}")),
                }
            }
            _ => bail!("unexpected line {line}"),
        }
        checked += 1;
    }
    // Every field of the payloads the header declares is printed (no field left out).
    for name in ["ObjectState", "RobotState", "ControllerStatus", "SimTruth"] {
        let p = rust.iter().find(|p| p.rust_name == name).context(name)?;
        let printed = text
            .lines()
            .filter(|l| l.starts_with(&format!("{name} field ")))
            .count();
        if printed != p.fields.len() {
            errors.push(format!(
                "{name}: {printed} fields printed, Rust has {}",
                p.fields.len()
            ));
        }
    }
    // Every code of the enums the header declares is printed.
    for (e, variants) in codes() {
        if e == "CommandMode" {
            continue;
        }
        let printed = text
            .lines()
            .filter(|l| l.starts_with(&format!("code {e} ")))
            .count();
        if printed != variants.len() {
            errors.push(format!(
                "{e}: {printed} codes printed, Rust has {}",
                variants.len()
            ));
        }
    }
    println!("{checked} layout lines of basepush.h checked");
    ensure!(
        errors.is_empty(),
        "basepush.h differs from the Rust payloads:\n{}",
        errors.join("\n")
    );
    Ok(())
}

/// The compiled C example.
fn example() -> anyhow::Result<PathBuf> {
    let exe = scratch_dir("c-example")?.join("sim_perception");
    compile("capi/examples/sim_perception.c", &exe)?;
    Ok(exe)
}

/// The C example in `mode` with `extra` flags, once it has subscribed to the truth.
fn spawn_example(
    exe: &Path,
    prefix: &str,
    mode: &str,
    extra: &[&str],
    stderr: &Path,
) -> anyhow::Result<Process> {
    build_binaries()?;
    let mut args = vec![prefix, mode];
    args.extend_from_slice(extra);
    let mut p = Process::spawn(exe, &args, stderr)?;
    wait_for_line(&mut p, "ready", Duration::from_secs(10))?;
    Ok(p)
}

#[test]
fn the_c_example_at_30_hz_closes_the_loop_in_real_time() -> anyhow::Result<()> {
    let exe = example()?;
    let prefix = unique_prefix("crt");
    let dir = scratch_dir("c-rt")?;
    let mut perception = spawn_example(
        &exe,
        &prefix,
        "realtime",
        &["--rate", "30"],
        &dir.join("perception.err"),
    )?;
    let mut run = Run::start(&prefix, &dir, Mode::Realtime, 120)?;
    goal_command(&prefix)?;
    let reached = run.until_done(Duration::from_secs(90))?;
    let started = run.started;
    let seen = run.stop()?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!("{}", describe("C closed loop, real time, 30 Hz", &seen));
    println!(
        "goal reached after {:?} (wall clock from the start); perception: {}",
        time_to_done(&seen, started),
        perception.stderr_text().trim()
    );
    ensure!(reached, "no status reported the task done within 90 s");
    ensure_goal_reached(&seen, &perception)?;
    nothing_bad_reached_the_controller(&seen)
}

#[test]
fn bad_c_samples_are_rejected_counted_and_never_used() -> anyhow::Result<()> {
    let exe = example()?;
    let prefix = unique_prefix("cbad");
    let dir = scratch_dir("c-bad")?;
    let bad = ["nan@20", "inf@40", "range@60", "stale@80", "future@100"];
    let mut extra = Vec::new();
    for b in &bad {
        extra.extend_from_slice(&["--bad", b]);
    }
    let mut perception = spawn_example(
        &exe,
        &prefix,
        "lockstep",
        &extra,
        &dir.join("perception.err"),
    )?;
    let seen =
        Run::start(&prefix, &dir, Mode::Lockstep(1.0), 15)?.finish(Duration::from_secs(120))?;
    let _ = perception.signal(Signal::SIGTERM);
    let _ = perception.wait(Duration::from_secs(10));
    println!("{}", describe("C bad input", &seen));
    println!("perception: {}", perception.stderr_text().trim());
    // nan, inf, range: content; stale, future: stamp.
    ensure_rejected(&seen, 3, 2)
}
