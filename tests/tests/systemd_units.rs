//! The hardened systemd units (issue 17.5): for `basepushd.service` and
//! `basepush-tiago-bridge.service`, `systemd-analyze security --offline=true` rates the
//! exposure ≤ 3.0 ("SAFE" or "OK"), `systemd-analyze verify` accepts the unit with the
//! real binary, and the sandboxing keeps what real time and iceoryx2 need; the
//! tmpfiles entry creates iceoryx2's root for the service's user and group only.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail, ensure};
use basepush_tests::{binary, scratch_dir, workspace_root};

/// Target of issue 17: exposure at most this, rated "OK" or better.
const MAX_EXPOSURE: f64 = 3.0;

fn analyze_available() -> bool {
    Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn unit_text(name: &str) -> anyhow::Result<String> {
    let path = workspace_root().join("systemd").join(name);
    std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))
}

/// `text` saved as `dir/name`.
fn save(dir: &Path, name: &str, text: &str) -> anyhow::Result<PathBuf> {
    let path = dir.join(name);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// `systemd-analyze security --offline=true` of the unit file: (exposure, rating,
/// everything printed).
fn exposure(unit: &Path) -> anyhow::Result<(f64, String, String)> {
    let out = Command::new("systemd-analyze")
        .args(["security", "--offline=true", "--no-pager"])
        .arg(unit)
        .env("SYSTEMD_LOG_COLOR", "0")
        .env("SYSTEMD_COLORS", "0")
        .output()
        .context("running systemd-analyze security")?;
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // "→ Overall exposure level for basepushd.service: 0.8 SAFE 😀"
    let line = printed
        .lines()
        .find(|l| l.contains("Overall exposure level"))
        .with_context(|| format!("no overall exposure in:\n{printed}"))?;
    let rest = line
        .rsplit_once(": ")
        .map(|(_, r)| r)
        .context("no score after the colon")?;
    let mut words = rest.split_whitespace();
    let score: f64 = words
        .next()
        .context("no score")?
        .parse()
        .with_context(|| format!("score in `{line}`"))?;
    let rating = words.next().context("no rating")?.to_owned();
    Ok((score, rating, printed))
}

/// `systemd-analyze verify` of `text` with `exec` pointing at `binary`: (success,
/// printed lines about the unit).
fn verify(
    dir: &Path,
    name: &str,
    text: &str,
    exec: &str,
    binary: &Path,
) -> anyhow::Result<(bool, String)> {
    let local = text.replace(exec, &binary.to_string_lossy());
    let path = save(dir, name, &local)?;
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .env("SYSTEMD_LOG_COLOR", "0")
        .output()
        .context("running systemd-analyze verify")?;
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let about: Vec<&str> = printed.lines().filter(|l| l.contains(name)).collect();
    Ok((out.status.success() && about.is_empty(), printed))
}

/// The unit without its sandboxing section (everything from "# Sandboxing" to the
/// next section header): what the exposure check must fail on.
fn without_sandboxing(text: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        if line.starts_with("# Sandboxing") {
            skipping = true;
        } else if line.starts_with('[') {
            skipping = false;
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The values of every `key=` line of the unit.
fn values<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    text.lines()
        .map(str::trim)
        .filter_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
        .collect()
}

fn check_unit(name: &str, exec: &str, package: &str, bin: &str) -> anyhow::Result<f64> {
    let text = unit_text(name)?;
    let dir = scratch_dir(&format!("unit-{bin}"))?;
    let (score, rating, printed) = exposure(&save(&dir, name, &text)?)?;
    println!("{name}: exposure {score} {rating}");
    ensure!(
        score <= MAX_EXPOSURE && (rating == "SAFE" || rating == "OK"),
        "{name}: exposure {score} {rating}, wanted ≤ {MAX_EXPOSURE} OK:\n{printed}"
    );
    // The check can fail: the same unit without its sandboxing is far above it.
    let bare_dir = dir.join("bare");
    std::fs::create_dir_all(&bare_dir)?;
    let (bare, bare_rating, _) = exposure(&save(&bare_dir, name, &without_sandboxing(&text))?)?;
    println!("{name} without sandboxing: exposure {bare} {bare_rating}");
    ensure!(
        bare > MAX_EXPOSURE,
        "{name}: the unsandboxed unit scores {bare}"
    );

    let (ok, printed) = verify(&dir, name, &text, exec, &binary(package, bin)?)?;
    ensure!(ok, "systemd-analyze verify {name}:\n{printed}");

    // What sandboxing must leave alone (systemd/README.md).
    ensure!(values(&text, "RemoveIPC") == ["no"], "{name}: RemoveIPC=no");
    ensure!(
        values(&text, "DynamicUser").is_empty(),
        "{name}: DynamicUser forces RemoveIPC"
    );
    ensure!(
        values(&text, "PrivateTmp") == ["no"],
        "{name}: /tmp/iceoryx2 is shared"
    );
    ensure!(
        values(&text, "ReadWritePaths")
            .iter()
            .any(|v| v.split_whitespace().any(|p| p == "/tmp/iceoryx2")),
        "{name}: iceoryx2's root must stay writable"
    );
    ensure!(
        values(&text, "PrivateUsers").is_empty(),
        "{name}: file owners must stay real"
    );
    Ok(score)
}

#[test]
fn the_daemon_unit_is_hardened_to_ok_and_keeps_real_time() -> anyhow::Result<()> {
    if !analyze_available() {
        eprintln!("\n!!!!!!!! SKIPPED: systemd-analyze is not installed here !!!!!!!!\n");
        return Ok(());
    }
    check_unit(
        "basepushd.service",
        "/usr/local/bin/basepushd",
        "basepush-daemon",
        "basepushd",
    )?;
    let text = unit_text("basepushd.service")?;
    // SCHED_FIFO (sched_setscheduler: @resources), mlockall (@memlock), the rlimits.
    ensure!(
        values(&text, "RestrictRealtime") == ["no"],
        "SCHED_FIFO needs RestrictRealtime=no"
    );
    for filter in values(&text, "SystemCallFilter") {
        for group in ["@resources", "@memlock", "@system-service"] {
            ensure!(
                !filter.split_whitespace().any(|g| g == format!("~{group}")),
                "SystemCallFilter={filter} refuses {group}"
            );
        }
    }
    ensure!(values(&text, "LimitMEMLOCK") == ["infinity"]);
    ensure!(!values(&text, "LimitRTPRIO").is_empty());
    ensure!(
        values(&text, "CapabilityBoundingSet") == [""],
        "no capabilities: the real-time limits are rlimits"
    );
    Ok(())
}

#[test]
fn the_bridge_unit_is_hardened_to_ok() -> anyhow::Result<()> {
    if !analyze_available() {
        eprintln!("\n!!!!!!!! SKIPPED: systemd-analyze is not installed here !!!!!!!!\n");
        return Ok(());
    }
    check_unit(
        "basepush-tiago-bridge.service",
        "/usr/local/bin/basepush-tiago-bridge",
        "basepush-tiago-bridge",
        "basepush-tiago-bridge",
    )?;
    let text = unit_text("basepush-tiago-bridge.service")?;
    let families = values(&text, "RestrictAddressFamilies");
    ensure!(
        families.iter().any(|f| f.contains("AF_INET")),
        "ROS 1 needs TCP: {families:?}"
    );
    Ok(())
}

#[test]
fn the_tmpfiles_entry_creates_the_iceoryx2_root_for_user_and_group_only() -> anyhow::Result<()> {
    let ok = Command::new("systemd-tmpfiles")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok || !nix::unistd::Uid::effective().is_root() {
        eprintln!("\n!!!!!!!! SKIPPED: needs root and systemd-tmpfiles !!!!!!!!\n");
        return Ok(());
    }
    let conf = std::fs::read_to_string(workspace_root().join("systemd/basepush-tmpfiles.conf"))?;
    // The basepush user does not exist on a test machine: root stands in for it.
    let root_conf = conf.replace("basepush basepush", "root root");
    ensure!(
        root_conf != conf,
        "the entry names no basepush user and group"
    );
    let root = scratch_dir("tmpfiles")?;
    std::fs::create_dir_all(root.join("etc"))?;
    std::fs::create_dir_all(root.join("tmp"))?;
    for f in ["passwd", "group"] {
        std::fs::copy(Path::new("/etc").join(f), root.join("etc").join(f))?;
    }
    let file = save(&root, "basepush.conf", &root_conf)?;
    let out = Command::new("systemd-tmpfiles")
        .arg(format!("--root={}", root.display()))
        .arg("--create")
        .arg(&file)
        .output()?;
    if !out.status.success() {
        bail!("systemd-tmpfiles: {}", String::from_utf8_lossy(&out.stderr));
    }
    let meta = std::fs::metadata(root.join("tmp/iceoryx2")).context("/tmp/iceoryx2 not created")?;
    ensure!(meta.is_dir());
    let mode = meta.permissions().mode() & 0o7777;
    ensure!(mode == 0o770, "mode {mode:o}, wanted 770");
    Ok(())
}
