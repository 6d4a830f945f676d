//! `basepush record`: every basepush service under a prefix into an MCAP file, with
//! receive timestamps, until Ctrl-C (or `--duration`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use basepush_recording::RecordingWriter;
use basepush_recording::live::{RecorderOptions, record};

/// Arguments of `basepush record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// Service prefix of the processes to record.
    #[arg(long, default_value = basepush_ipc_types::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Stop after this many seconds (default: at Ctrl-C / SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Close a chunk this often, s: a crash loses at most this much.
    #[arg(long, default_value_t = 1.0)]
    pub flush_every: f64,
}

fn seconds(name: &str, s: f64) -> Result<Duration> {
    if !(s.is_finite() && s > 0.0 && s < 1e9) {
        bail!("--{name} must be a positive number of seconds, got {s}");
    }
    Ok(Duration::from_secs_f64(s))
}

/// Runs `basepush record`.
pub fn run(a: Args) -> Result<ExitCode> {
    let opts = RecorderOptions {
        prefix: a.prefix.clone(),
        duration: a.duration.map(|d| seconds("duration", d)).transpose()?,
        flush_every: seconds("flush-every", a.flush_every)?,
        ..RecorderOptions::default()
    };
    let writer = RecordingWriter::create(&a.out)
        .with_context(|| format!("cannot start recording into {}", a.out.display()))?;
    let stop = AtomicBool::new(false);
    let tty = std::io::stderr().is_terminal();
    let report = record(
        writer,
        &opts,
        &stop,
        &mut |r| {
            for (name, why) in &r.skipped {
                eprintln!("basepush record: warning: not recording {name}: {why}");
            }
            eprintln!(
                "basepush record: recording {} services under {:?} into {} (Ctrl-C to stop)",
                r.per_service.len(),
                opts.prefix,
                a.out.display()
            );
        },
        &mut |n| {
            if tty {
                eprint!("\rbasepush record: {n} messages");
            }
        },
    )
    .with_context(|| format!("recording into {} failed", a.out.display()))?;
    if tty {
        eprintln!();
    }
    println!(
        "recorded {} messages into {} (stopped by {})",
        report.total(),
        a.out.display(),
        report.ended_by
    );
    for (name, n) in report.per_service.iter().filter(|x| x.1 > 0) {
        println!("  {name}: {n}");
    }
    if report.receive_errors > 0 {
        println!("  receive errors: {}", report.receive_errors);
    }
    Ok(ExitCode::SUCCESS)
}
