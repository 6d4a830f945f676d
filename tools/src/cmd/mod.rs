//! One module per subcommand; each defines its clap `Args` and a `run` function.

pub mod bench_dynamics;
pub mod bench_mpc;
pub mod bench_peers;
pub mod bench_prediction;
pub mod bench_sim;
pub mod demo;
pub mod eval;
pub mod goal;
pub mod latency;
pub mod machine;
pub mod plot;
#[cfg(test)]
mod qp_agreement;
pub mod record;
pub mod replay;
pub mod rollout;
pub mod status;
