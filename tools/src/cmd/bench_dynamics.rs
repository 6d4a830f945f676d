//! (in progress: being written by its owner)

use std::process::ExitCode;

/// Arguments of `bench friction` (in progress).
#[derive(Debug, clap::Args)]
pub struct FrictionArgs {}

/// Arguments of `bench rollout` (in progress).
#[derive(Debug, clap::Args)]
pub struct RolloutArgs {}

/// Runs `bench friction`.
pub fn run_friction(_args: FrictionArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("this subcommand is not built yet")
}

/// Runs `bench rollout`.
pub fn run_rollout(_args: RolloutArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("this subcommand is not built yet")
}
