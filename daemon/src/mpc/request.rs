//! The MPC's call and its answer: the request of one cycle, the result, where a solve
//! stopped (for replays), and the errors of building or refilling the MPC.

use std::time::Instant;

use basepush_dynamics::prediction::PredictionError;
use clarabel::solver::SolverStatus;
use thiserror::Error;

use super::linearisation::{Input, State};
use super::ocp::Target;

/// Why the MPC could not be built or refilled.
#[derive(Debug, Error)]
pub enum MpcError {
    /// The prediction model rejected its configuration.
    #[error(transparent)]
    Prediction(#[from] PredictionError),
    /// The box geometry is invalid.
    #[error("box footprint: {0}")]
    Geometry(#[from] basepush_dynamics::geometry::GeometryError),
    /// A configuration value is out of range.
    #[error("mpc configuration: {name} = {value} is invalid; allowed: {allowed}")]
    Config {
        /// The key.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is accepted.
        allowed: &'static str,
    },
    /// Clarabel refused the problem or an update.
    #[error("QP solver: {0}")]
    Solver(String),
}

/// What one QP solve gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpOutcome {
    /// The iterate is usable.
    pub ok: bool,
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// QP objective.
    pub cost: f64,
    /// Largest slack of the soft constraints (0: all satisfied in the linearisation).
    pub max_slack: f64,
}

/// Where the command of a cycle came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CommandSource {
    /// This cycle's SQP.
    #[default]
    Solved,
    /// The previous plan, shifted.
    ShiftedPlan,
    /// The braking command (no plan left).
    Braking,
}

/// One MPC call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcRequest {
    /// 0: the box as given (pushed on its −x face); 1: depth and width swapped (the
    /// box re-labelled to push one of its ±y faces).
    pub orientation: usize,
    /// The current state, on the contact manifold (see [`super::Mpc::contact_state`]).
    pub x0: State,
    /// The goal in the same (re-labelled) frame; the cost's pose references are the
    /// box's path to it ([`super::reference`]).
    pub target: Target,
    /// The box's pose [x, y, θ] (same frame) where the push's path starts: the
    /// controller passes the pose at the push's first cycle, so that the path stays
    /// put while the box follows it; `None`: from x0's box pose (a path re-planned
    /// every cycle).
    pub path_start: Option<[f64; 3]>,
    /// The contact coordinate y_c the cost's `w_yc` term pulls towards, m (0: the
    /// face's centre; off it for a push that is to turn the box).
    pub yc_ref: f64,
    /// The input applied last cycle.
    pub u_prev: Input,
    /// Wall-clock budget, ns; `None`: only the iteration caps bound the solve.
    pub budget_ns: Option<u64>,
    /// Stop where a recorded solve stopped instead of at the budget (replay): the
    /// solve then depends on no clock. Overrides `budget_ns`.
    pub stops: Option<SolveStops>,
    /// The cycle's clock, ns (monotonic, or the simulator's in lockstep): the warm
    /// start and the fallback shift the last plan by the time elapsed since it started.
    pub now_ns: u64,
}

/// Where a solve stopped, in iterations: enough to repeat a budget-limited solve bit
/// for bit without the wall clock (`basepush replay`).
///
/// The budget can end a solve in two places only: before an SQP iteration (the time
/// used plus the last iteration's time would pass it), or inside the QP running when
/// the deadline passes (Clarabel's termination callback, checked at the top of each
/// interior-point iteration). A QP that the deadline cut is always the last one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolveStops {
    /// QPs started (SQP iterations that passed the budget check).
    pub qps: u32,
    /// The deadline cut the last started QP.
    pub cut: bool,
    /// Interior-point iterations of that QP when it was cut (0 unless `cut`).
    pub cut_at: u32,
}

/// The word the QP's termination callback reads: `u64::MAX` none; bit 63 set: an
/// interior-point iteration cap in the low bits (replay); else a deadline in ns since
/// the MPC's epoch. One atomic word, so that the callback stays a plain load.
pub(super) const CAP_FLAG: u64 = 1 << 63;

/// Whether the QP's termination callback should stop the solver (see [`CAP_FLAG`]).
pub(crate) fn stop_now(word: u64, epoch: Instant, iterations: u32) -> bool {
    if word == u64::MAX {
        false
    } else if word & CAP_FLAG != 0 {
        u64::from(iterations) >= word & !CAP_FLAG
    } else {
        epoch.elapsed().as_nanos() as u64 >= word
    }
}

/// The result of one MPC call.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcResult {
    /// The input for this period.
    pub input: Input,
    /// Where it came from.
    pub source: CommandSource,
    /// SQP iterations whose QP was accepted.
    pub sqp_accepted: usize,
    /// Interior-point iterations, summed.
    pub qp_iterations: u32,
    /// Objective of the last accepted QP.
    pub cost: f64,
    /// Largest soft-constraint slack of the last accepted QP.
    pub max_slack: f64,
    /// Wall-clock time of the call, ns.
    pub solve_ns: u64,
    /// The budget stopped the SQP loop or a QP early.
    pub out_of_time: bool,
    /// Where the solve stopped (for a replay of a budget-limited solve).
    pub stops: SolveStops,
    /// Time spent in the rollouts with linearisation, ns.
    pub linearise_ns: u64,
    /// Time spent refilling and solving the QPs, ns.
    pub qp_ns: u64,
}
