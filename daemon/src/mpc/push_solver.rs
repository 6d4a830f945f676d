//! The push phase's solver as the controller sees it, so that another optimiser (the
//! peers of `basepush bench peers`) can replace our [`Mpc`] inside the same closed loop:
//! same task logic, same contact state, same command limits.
//!
//! [`Controller::with_push_solver`](crate::controller::Controller::with_push_solver)
//! takes one; [`Controller::new`](crate::controller::Controller::new) runs [`Mpc`]
//! directly, without the trait object.

use super::{Mpc, MpcRequest, MpcResult, State};

/// What the controller's push branch needs from a solver.
///
/// The controller calls [`reset`](Self::reset) when a push begins and
/// [`solve`](Self::solve) once per push cycle with the request it would give [`Mpc`]:
/// the state on the contact manifold of the request's `orientation` (0: the box as
/// given, 1: depth and width swapped, see [`Mpc::model`] and [`Mpc::limits`]), the goal
/// in that frame, the last input, the cycle's budget.
///
/// A solve never fails: a solver that cannot give a usable input returns one with a
/// fallback [`CommandSource`](super::CommandSource) (`ShiftedPlan` for a held or
/// shifted input, `Braking` when the controller should count a solver failure), as
/// [`Mpc::solve`] does. `solve_ns` must be non-zero whenever the solver ran: the
/// controller reports 0 as "the MPC did not run".
///
/// Implementations that run in the daemon must not allocate, lock, log or block in
/// `solve` (the control loop's rules); benchmark adapters may, and say so.
pub trait PushSolver: Send {
    /// Forgets the warm start: the next solve starts a new push.
    fn reset(&mut self);

    /// One push cycle.
    fn solve(&mut self, req: &MpcRequest) -> MpcResult;

    /// The predicted states x̄_0 … x̄_N behind the last result, for the plan the
    /// controller publishes; empty (the default) publishes no plan (`plan.len = 0`).
    fn predicted_states(&self) -> &[State] {
        &[]
    }
}

impl PushSolver for Mpc {
    fn reset(&mut self) {
        Mpc::reset(self);
    }

    fn solve(&mut self, req: &MpcRequest) -> MpcResult {
        Mpc::solve(self, req)
    }

    fn predicted_states(&self) -> &[State] {
        Mpc::predicted_states(self)
    }
}
