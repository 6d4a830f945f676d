//! `basepush-tiago-bridge`: iceoryx2 ⇄ ROS 1 / ROS 2 bridge to the PAL Tiago base.
//!
//! Exit codes: 0 after a clean stop (SIGINT/SIGTERM), 2 on a configuration error,
//! 1 on any other failure at start-up.

use anyhow::Context;
use basepush_tiago_bridge::config::{BridgeConfig, ConfigError};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// iceoryx2 ⇄ ROS 1 / ROS 2 bridge between basepushd and the Tiago base controller.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Configuration file (TOML); without it the built-in defaults apply.
    #[arg(long, short)]
    config: Option<PathBuf>,
    /// Overrides `ipc.prefix`.
    #[arg(long)]
    prefix: Option<String>,
    /// Overrides `ros.version` (1: ROS 1, 2: ROS 2).
    #[arg(long)]
    ros_version: Option<u8>,
    /// Overrides `ros2.domain_id` (ROS 2).
    #[arg(long)]
    domain_id: Option<u16>,
    /// Overrides `ros.master_uri` (ROS 1).
    #[arg(long)]
    master_uri: Option<String>,
    /// Overrides `ros.cmd_vel_topic`.
    #[arg(long)]
    cmd_vel_topic: Option<String>,
    /// Overrides `ros.node_name`.
    #[arg(long)]
    node_name: Option<String>,
    /// Validate the configuration, print it and exit.
    #[arg(long)]
    check_config: bool,
}

fn load(cli: &Cli) -> Result<BridgeConfig, ConfigError> {
    let mut cfg = match &cli.config {
        Some(p) => BridgeConfig::load(p)?,
        None => BridgeConfig::default(),
    };
    if let Some(p) = &cli.prefix {
        cfg.ipc.prefix.clone_from(p);
    }
    if let Some(v) = cli.ros_version {
        cfg.ros.version = v;
    }
    if let Some(d) = cli.domain_id {
        cfg.ros2.domain_id = d;
    }
    if let Some(m) = &cli.master_uri {
        cfg.ros.master_uri.clone_from(m);
    }
    if let Some(t) = &cli.cmd_vel_topic {
        cfg.ros.cmd_vel_topic.clone_from(t);
    }
    if let Some(n) = &cli.node_name {
        cfg.ros.node_name.clone_from(n);
    }
    let origin = cli
        .config
        .as_ref()
        .map_or_else(|| "defaults".to_string(), |p| p.display().to_string());
    cfg.validate().map_err(|source| ConfigError::Invalid {
        path: origin,
        source,
    })?;
    Ok(cfg)
}

fn main() -> ExitCode {
    // rosrust logs every failed retry at error level while the master is away; the
    // link thread says it once. RUST_LOG=info,rosrust=debug shows rosrust's messages.
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,rosrust=off"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let cfg = match load(&cli) {
        Ok(c) => c,
        Err(e) => {
            // every ConfigError names its file (or "defaults") and the key
            eprintln!("basepush-tiago-bridge: configuration error: {e}");
            return ExitCode::from(2);
        }
    };
    if cli.check_config {
        println!("{cfg:#?}");
        return ExitCode::SUCCESS;
    }
    // rosrust reads the master and its own address from the environment.
    if cfg.ros.version == 1 {
        // SAFETY: no other thread exists yet (the ROS link and iceoryx2 start below),
        // so nothing can read the environment concurrently.
        unsafe {
            std::env::set_var("ROS_MASTER_URI", &cfg.ros.master_uri);
            if !cfg.ros.ros_ip.is_empty() {
                std::env::set_var("ROS_IP", &cfg.ros.ros_ip);
            }
        }
    }
    match basepush_tiago_bridge::bridge::run(&cfg).context("basepush-tiago-bridge") {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e:#}");
            ExitCode::from(1)
        }
    }
}
