//! Fault matrix row "truncated and mutated configuration files" (issue 17.1): every
//! file of the corpus in `tests/fuzz/config/` (regenerated, seeded, by
//! `tests/fuzz/gen_config_corpus.py`) goes to `basepushd --check-config` or
//! `basepush-tiago-bridge --check-config`. Each must answer exit 0 (the mutation is a
//! legal configuration) or exit 2 with a message that names the file and, where the
//! mutation hit a key, that key; never a panic, a signal or another status. Values no
//! key may take (NaN, ±inf, integers past i64, arrays, tables), duplicate and unknown
//! keys and broken headers must be exit 2.
//!
//! With `BASEPUSH_SOAK=1` the shipped files are also cut at every 3rd byte.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail, ensure};
use basepush_tests::{binary, scratch_dir, workspace_root};

/// One row of `MANIFEST.tsv`.
struct Case {
    file: PathBuf,
    binary: String,
    kind: String,
    must_reject: bool,
    key: Option<String>,
}

fn manifest() -> anyhow::Result<Vec<Case>> {
    let dir = workspace_root().join("tests/fuzz/config");
    let text = std::fs::read_to_string(dir.join("MANIFEST.tsv")).context("reading MANIFEST.tsv")?;
    let mut cases = Vec::new();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let f: Vec<&str> = line.split('\t').collect();
        ensure!(f.len() == 5, "bad manifest line `{line}`");
        cases.push(Case {
            file: dir.join(f[0]),
            binary: f[1].to_owned(),
            kind: f[2].to_owned(),
            must_reject: f[3] == "reject",
            key: (f[4] != "-").then(|| f[4].to_owned()),
        });
    }
    Ok(cases)
}

fn program(name: &str) -> anyhow::Result<PathBuf> {
    match name {
        "basepushd" => binary("basepush-daemon", "basepushd"),
        "tiago-bridge" => binary("basepush-tiago-bridge", "basepush-tiago-bridge"),
        other => bail!("unknown binary `{other}` in the manifest"),
    }
}

/// Runs `program --config file --check-config`: (exit code, stderr). A panic or a
/// signal is an error.
fn check(program: &Path, file: &Path) -> anyhow::Result<(i32, String)> {
    let out = Command::new(program)
        .arg("--config")
        .arg(file)
        .arg("--check-config")
        .env("RUST_BACKTRACE", "0")
        .output()
        .with_context(|| format!("running {}", program.display()))?;
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let code = out.status.code().with_context(|| {
        format!(
            "{} killed by a signal on {}:\n{err}",
            program.display(),
            file.display()
        )
    })?;
    ensure!(
        !err.contains("panicked"),
        "{} panicked on {}:\n{err}",
        program.display(),
        file.display()
    );
    ensure!(
        code == 0 || code == 2,
        "{} exited {code} on {} (wanted 0 or 2):\n{err}",
        program.display(),
        file.display()
    );
    if code == 2 {
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        ensure!(
            err.contains(&name),
            "the error does not name the file {name}:\n{err}"
        );
    }
    Ok((code, err))
}

#[test]
fn every_corpus_file_is_accepted_or_refused_with_file_and_key_never_a_panic() -> anyhow::Result<()>
{
    let cases = manifest()?;
    ensure!(
        cases.len() >= 80,
        "the corpus shrank to {} files",
        cases.len()
    );
    // (binary, kind) → (accepted, refused)
    let mut tally: BTreeMap<(String, String), (u32, u32)> = BTreeMap::new();
    let mut failures = Vec::new();
    for case in &cases {
        let program = program(&case.binary)?;
        let result = check(&program, &case.file).and_then(|(code, err)| {
            if case.must_reject {
                ensure!(
                    code == 2,
                    "{}: accepted, must be refused",
                    case.file.display()
                );
            }
            if let (2, Some(key)) = (code, &case.key) {
                ensure!(
                    err.contains(key.as_str()),
                    "{}: the error does not name `{key}`:\n{err}",
                    case.file.display()
                );
            }
            Ok(code)
        });
        match result {
            Ok(code) => {
                let t = tally
                    .entry((case.binary.clone(), case.kind.clone()))
                    .or_default();
                if code == 0 { t.0 += 1 } else { t.1 += 1 }
            }
            Err(e) => failures.push(format!("{e:#}")),
        }
    }
    for ((bin, kind), (ok, refused)) in &tally {
        println!("{bin:>13} {kind:<12} accepted {ok:>3}  refused (exit 2) {refused:>3}");
    }
    ensure!(
        failures.is_empty(),
        "{} of {} files failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n---\n")
    );
    Ok(())
}

#[test]
fn soak_every_truncation_of_the_shipped_files() -> anyhow::Result<()> {
    if std::env::var_os("BASEPUSH_SOAK").is_none() {
        eprintln!("soak off: BASEPUSH_SOAK=1 cuts the shipped configurations at every 3rd byte");
        return Ok(());
    }
    let dir = scratch_dir("config-soak")?;
    let mut runs = 0;
    for (bin, file) in [
        ("basepushd", "config/basepushd.toml"),
        ("tiago-bridge", "config/tiago-bridge.toml"),
    ] {
        let program = program(bin)?;
        let text = std::fs::read(workspace_root().join(file))?;
        for cut in (0..text.len()).step_by(3) {
            let path = dir.join(format!("{bin}-cut{cut}.toml"));
            std::fs::write(&path, &text[..cut])?;
            check(&program, &path)?;
            runs += 1;
        }
    }
    println!("{runs} truncations, no panic");
    Ok(())
}
