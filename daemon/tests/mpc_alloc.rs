//! `Mpc::solve` and `Controller::cycle` do not allocate after start-up: a counting
//! global allocator (`allocation-counter`, per thread) around the steady-state calls.

use basepush_daemon::mpc::{Formulation, Input, Mpc, MpcConfig, MpcRequest, QpSolver, Target};
use basepush_dynamics::{BoxParams, RobotParams};

#[test]
fn mpc_solve_does_not_allocate() {
    solve_does_not_allocate(Formulation::MultipleShooting, QpSolver::Clarabel);
}

#[test]
fn condensed_mpc_solve_does_not_allocate() {
    solve_does_not_allocate(Formulation::Condensed, QpSolver::Clarabel);
}

#[test]
fn riccati_mpc_solve_does_not_allocate() {
    solve_does_not_allocate(Formulation::MultipleShooting, QpSolver::Riccati);
}

fn solve_does_not_allocate(formulation: Formulation, qp_solver: QpSolver) {
    let mut m = Mpc::new(
        MpcConfig {
            formulation,
            qp_solver,
            ..MpcConfig::default()
        },
        BoxParams::paper(),
        RobotParams::pmb2(),
    )
    .unwrap();
    let mut x = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
    let target = Target {
        x: 2.5,
        y: 0.5,
        theta: 0.4,
    };
    let mut u = Input::zeros();
    let mut now_ns = 0;
    // one closed-loop period (one prediction step) on the prediction model
    let mut period = |m: &mut Mpc, budget_ns| {
        now_ns += 100_000_000;
        let r = m.solve(&MpcRequest {
            orientation: 0,
            x0: x,
            target,
            path_start: None,
            yc_ref: 0.0,
            u_prev: u,
            budget_ns,
            stops: None,
            now_ns,
        });
        u = r.input;
        x = m.model(0).step(&x, &u);
    };
    // warm-up: the first solves may size lazily-grown internals
    for _ in 0..3 {
        period(&mut m, None);
    }
    let info = allocation_counter::measure(|| {
        for i in 0..5 {
            if i == 2 {
                // a push's start: the template's inputs and multipliers are copied in
                m.reset();
            }
            period(&mut m, Some(1_000_000_000));
        }
    });
    let n = info.count_total;
    assert_eq!(
        n, 0,
        "{n} allocations in 5 MPC solves, one after a reset ({formulation:?}, {qp_solver:?})"
    );
}
