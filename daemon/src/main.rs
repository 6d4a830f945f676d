//! `basepushd`: the real-time pushing controller (issue 5).
//!
//! Exit codes: 0 after a clean shutdown (SIGTERM/SIGINT, base commanded to rest),
//! 2 for a bad command line or configuration, or a shared-memory service that
//! another process holds with an incompatible payload or settings (nothing has moved),
//! 1 for a failure while running.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use basepush_daemon::config::{Config, HalBackend, Overrides};
use basepush_daemon::runtime::{daemon, law};
use clap::Parser;

/// basepushd: pushes a box with a differential-drive base, in real time.
///
/// Exit status: 0 after a clean shutdown (SIGTERM/SIGINT, base commanded to rest);
/// 2 for a bad command line or configuration, or an iceoryx2 service another process
/// holds with an incompatible payload or settings (nothing has moved); 1 for a
/// failure while running.
#[derive(Debug, Parser)]
#[command(name = "basepushd", version, about, long_about)]
struct Args {
    /// Configuration file (TOML); without it the built-in defaults apply.
    #[arg(long, short = 'c', value_name = "FILE")]
    config: Option<PathBuf>,
    /// Control period, s (overrides runtime.period_s).
    #[arg(long, value_name = "SECONDS")]
    period: Option<f64>,
    /// Service-name prefix (overrides runtime.service_prefix).
    #[arg(long, value_name = "PREFIX")]
    prefix: Option<String>,
    /// HAL backend: sim or tiago (overrides runtime.hal).
    #[arg(long, value_name = "BACKEND", value_parser = parse_backend)]
    hal: Option<HalBackend>,
    /// Follow the simulator's lockstep ticks (overrides runtime.lockstep).
    #[arg(long, conflicts_with = "realtime")]
    lockstep: bool,
    /// Run on the monotonic clock (overrides runtime.lockstep = true).
    #[arg(long)]
    realtime: bool,
    /// CPU of the control thread, -1 for none (overrides runtime.cpu).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    cpu: Option<i64>,
    /// SCHED_FIFO priority 1–99, 0 for none (overrides runtime.priority).
    #[arg(long, value_name = "P")]
    priority: Option<i32>,
    /// Do not lock memory (overrides runtime.mlockall).
    #[arg(long)]
    no_mlockall: bool,
    /// ControllerStatus rate, Hz (overrides runtime.status_rate_hz).
    #[arg(long, value_name = "HZ")]
    status_rate: Option<f64>,
    /// Record every cycle's inputs, clock and outputs, with the configuration and
    /// version, into this MCAP file (overrides runtime.record); `basepush replay FILE
    /// --check` reproduces it.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Validate the configuration, print it (as TOML) and exit.
    #[arg(long)]
    check_config: bool,
}

fn parse_backend(s: &str) -> Result<HalBackend, String> {
    s.parse()
}

impl Args {
    fn overrides(&self) -> Overrides {
        Overrides {
            period_s: self.period,
            service_prefix: self.prefix.clone(),
            hal: self.hal,
            lockstep: if self.lockstep {
                Some(true)
            } else if self.realtime {
                Some(false)
            } else {
                None
            },
            cpu: self.cpu,
            priority: self.priority,
            mlockall: self.no_mlockall.then_some(false),
            status_rate_hz: self.status_rate,
            record: self.record.clone(),
        }
    }
}

fn load(args: &Args) -> Result<Config> {
    let mut config = match &args.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    config.apply(&args.overrides());
    let origin = args.config.as_ref().map_or_else(
        || "the built-in defaults".to_owned(),
        |p| p.display().to_string(),
    );
    // Every key of every table, each against its range (exit 2 names file and key).
    config
        .validate()
        .with_context(|| format!("configuration {origin} (with the command-line overrides)"))?;
    // Building the controller once also catches what only the models can judge (a
    // box footprint the geometry refuses): a configuration error before anything
    // moves, not a failure of the control thread.
    law::build(&config).with_context(|| format!("configuration {origin}"))?;
    Ok(config)
}

/// Whether `e` says the iceoryx2 services could not be set up (an incompatible
/// service held by another process, a bad name): exit 2, nothing has been driven.
fn service_setup_failed(e: &(dyn std::error::Error + 'static)) -> bool {
    e.is::<basepush_ipc_types::ipc::IpcError>()
        || matches!(
            e.downcast_ref::<basepush_hal::OpenError>(),
            Some(basepush_hal::OpenError::Ipc(_))
        )
}

fn main() -> ExitCode {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();

    let config = match load(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("basepushd: {e:#}");
            return ExitCode::from(2);
        }
    };
    if args.check_config {
        use std::io::Write;
        let text = match config.to_toml() {
            Ok(t) => t,
            Err(e) => {
                eprintln!("basepushd: {e}");
                return ExitCode::FAILURE;
            }
        };
        // A closed pipe (`| head`) is not an error worth a panic.
        let _ = write!(std::io::stdout(), "{text}");
        return ExitCode::SUCCESS;
    }
    match daemon::run(&config, law::build) {
        Ok(summary) => {
            tracing::info!(
                cycles = summary.counters.cycles,
                deadline_misses = summary.deadline.deadline_misses(),
                "clean shutdown"
            );
            if let Some(r) = summary.recording {
                tracing::info!(
                    cycles = r.cycles,
                    missing_cycles = r.missing_cycles,
                    write_errors = r.errors,
                    "recording summary"
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("basepushd: {e:#}");
            if e.chain().any(service_setup_failed) {
                // the services could not be set up: nothing has been driven
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
