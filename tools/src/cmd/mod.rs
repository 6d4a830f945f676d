//! One module per subcommand; each defines its clap `Args` and a `run` function.

pub mod bench_dynamics;
pub mod bench_mpc;
pub mod bench_prediction;
pub mod bench_sim;
pub mod eval;
pub mod rollout;
