//! The one safe-stop rule: which hazards stop the base, and which reason wins when
//! several hold at once.
//!
//! Three places need the answer: the runtime's own override of the control law
//! ([`runtime::cycle`](crate::runtime::cycle)), the task state machine
//! ([`task`](crate::task)), and the status a record stands for
//! ([`reported_task`](crate::runtime::cycle::reported_task)). They all go through
//! [`Hazards::reason`] and [`more_urgent`], so they cannot disagree on the order.
//!
//! A rejected input sample is not a hazard: it is counted and dropped, the last
//! valid sample of its stream stays in use, and only a stream that goes stale stops
//! the base (issue 17). [`SafeStopReason::BadInput`] is therefore never produced; the
//! code stays on the wire so that older recordings and tools still read.

use basepush_ipc_types::SafeStopReason;

/// The safe-stop reasons in the order they win: an earlier one is reported when
/// several hazards hold in the same cycle. Shutdown first (it is what the operator
/// asked for), then the HAL (the command path itself is broken), then the inputs
/// (robot before object: without the robot's pose nothing is safe), then the solver.
pub const PRECEDENCE: [SafeStopReason; 5] = [
    SafeStopReason::Shutdown,
    SafeStopReason::HalFault,
    SafeStopReason::StaleRobotState,
    SafeStopReason::StaleObjectState,
    SafeStopReason::SolverFailure,
];

/// What can force a safe stop in one cycle, as one caller sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Hazards {
    /// Shutdown was requested.
    pub shutdown: bool,
    /// The HAL reports a fault.
    pub hal_fault: bool,
    /// The robot state is stale or missing where one is needed.
    pub robot_stale: bool,
    /// The object state is stale or missing where one is needed.
    pub object_stale: bool,
    /// The solver left no usable command.
    pub solver_failure: bool,
}

impl Hazards {
    /// The reason to stop for, [`SafeStopReason::None`] when no hazard holds: the
    /// first of [`PRECEDENCE`] whose hazard holds.
    pub fn reason(&self) -> SafeStopReason {
        let holds = [
            self.shutdown,
            self.hal_fault,
            self.robot_stale,
            self.object_stale,
            self.solver_failure,
        ];
        PRECEDENCE
            .iter()
            .zip(holds)
            .find_map(|(r, h)| h.then_some(*r))
            .unwrap_or(SafeStopReason::None)
    }
}

/// Rank of `r` in [`PRECEDENCE`] (smaller wins); reasons outside it (the retired
/// `BadInput`) rank after every listed one, and `None` last of all.
fn rank(r: SafeStopReason) -> usize {
    match r {
        SafeStopReason::None => usize::MAX,
        r => PRECEDENCE
            .iter()
            .position(|p| *p == r)
            .unwrap_or(PRECEDENCE.len()),
    }
}

/// Of two reasons (say, the control law's and the runtime's), the one that wins by
/// [`PRECEDENCE`]; `None` only when both are `None`.
pub fn more_urgent(a: SafeStopReason, b: SafeStopReason) -> SafeStopReason {
    if rank(b) < rank(a) { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_hazard_no_reason() {
        assert_eq!(Hazards::default().reason(), SafeStopReason::None);
    }

    /// Sets one hazard.
    type SetHazard = fn(&mut Hazards);

    #[test]
    fn each_hazard_alone_gives_its_reason() {
        let set: [(SetHazard, SafeStopReason); 5] = [
            (|h| h.shutdown = true, SafeStopReason::Shutdown),
            (|h| h.hal_fault = true, SafeStopReason::HalFault),
            (|h| h.robot_stale = true, SafeStopReason::StaleRobotState),
            (|h| h.object_stale = true, SafeStopReason::StaleObjectState),
            (|h| h.solver_failure = true, SafeStopReason::SolverFailure),
        ];
        for (f, want) in set {
            let mut h = Hazards::default();
            f(&mut h);
            assert_eq!(h.reason(), want);
        }
    }

    #[test]
    fn every_combination_reports_the_first_in_precedence() {
        for bits in 1u32..32 {
            let h = Hazards {
                shutdown: bits & 1 != 0,
                hal_fault: bits & 2 != 0,
                robot_stale: bits & 4 != 0,
                object_stale: bits & 8 != 0,
                solver_failure: bits & 16 != 0,
            };
            let first = PRECEDENCE[bits.trailing_zeros() as usize];
            assert_eq!(h.reason(), first, "hazards {bits:05b}");
        }
    }

    #[test]
    fn more_urgent_agrees_with_the_hazard_order_and_is_symmetric() {
        use SafeStopReason as R;
        let all = [
            R::None,
            R::Shutdown,
            R::HalFault,
            R::StaleRobotState,
            R::StaleObjectState,
            R::SolverFailure,
            R::BadInput,
        ];
        for a in all {
            for b in all {
                assert_eq!(more_urgent(a, b), more_urgent(b, a), "{a} vs {b}");
                assert!(more_urgent(a, b) == a || more_urgent(a, b) == b);
            }
            assert_eq!(more_urgent(a, R::None), a);
        }
        assert_eq!(more_urgent(R::StaleObjectState, R::HalFault), R::HalFault);
        assert_eq!(more_urgent(R::BadInput, R::SolverFailure), R::SolverFailure);
        // the pairwise order is the hazards' order
        for (i, a) in PRECEDENCE.iter().enumerate() {
            for b in &PRECEDENCE[i + 1..] {
                assert_eq!(more_urgent(*a, *b), *a);
            }
        }
    }
}
