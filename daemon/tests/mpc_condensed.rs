//! The condensed QP is the multiple-shooting QP with the states eliminated: through the
//! public `Mpc`, at the MPC's own (loose, SQP-step) solver tolerances, both must give the
//! same plan on the same linearisation, and in closed loop the condensed MPC must push
//! as well. (The tight-tolerance equality of the two QPs is a unit test of
//! `mpc::condensed`.)

use basepush_daemon::mpc::{
    CommandSource, Formulation, Input, Mpc, MpcConfig, MpcRequest, QpSolver, State, Target,
};
use basepush_dynamics::{BoxParams, RobotParams};

fn mpc(formulation: Formulation, sqp_iterations: usize) -> Mpc {
    mpc_with_lag(formulation, sqp_iterations, MpcConfig::default().w_lag)
}

fn mpc_with_lag(formulation: Formulation, sqp_iterations: usize, w_lag: f64) -> Mpc {
    Mpc::new(
        MpcConfig {
            formulation,
            // the formulations are Clarabel's (the Riccati backend has its own stage form)
            qp_solver: QpSolver::Clarabel,
            sqp_iterations,
            qp_max_iter: 50,
            w_lag,
            ..MpcConfig::default()
        },
        BoxParams::paper(),
        RobotParams::pmb2(),
    )
    .unwrap()
}

/// States along a closed-loop push of the multiple-shooting MPC, with the request of each.
fn requests(target: Target, cycles: usize) -> Vec<MpcRequest> {
    let mut m = mpc(Formulation::MultipleShooting, 2);
    let mut x: State = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
    let mut u_prev = Input::zeros();
    let mut out = Vec::new();
    for c in 0..cycles as u64 {
        let req = MpcRequest {
            orientation: 0,
            x0: x,
            target,
            path_start: None,
            yc_ref: 0.0,
            u_prev,
            budget_ns: None,
            stops: None,
            now_ns: c * 100_000_000,
        };
        out.push(req);
        let r = m.solve(&req);
        u_prev = r.input;
        x = m.model(0).step(&x, &r.input);
    }
    out
}

#[test]
fn condensed_and_multiple_shooting_qps_agree_on_the_same_linearisation() {
    let target = Target {
        x: 2.0,
        y: 0.6,
        theta: 0.5,
    };
    let reqs = requests(target, 40);
    let (mut du_max, mut dcost_max) = (0.0f64, 0.0f64);
    // every third request with the default (isotropic) position weight, the others
    // with a lag weight below it (the position block's off-diagonal terms)
    for (i, req) in reqs.iter().enumerate().step_by(3) {
        let w_lag = if i % 2 == 0 {
            MpcConfig::default().w_lag
        } else {
            1.0
        };
        // one SQP iteration from a fresh plan: both linearise around the same rollout
        let mut ms = mpc_with_lag(Formulation::MultipleShooting, 1, w_lag);
        let mut cd = mpc_with_lag(Formulation::Condensed, 1, w_lag);
        let a = ms.solve(req);
        let b = cd.solve(req);
        assert_eq!(a.source, CommandSource::Solved, "request {i}");
        assert_eq!(b.source, CommandSource::Solved, "request {i}");
        let mut du = 0.0f64;
        for (ua, ub) in ms.plan_inputs().iter().zip(cd.plan_inputs()) {
            du = du.max((ua - ub).amax());
        }
        let dc = (a.cost - b.cost).abs() / a.cost.abs().max(1.0);
        du_max = du_max.max(du);
        dcost_max = dcost_max.max(dc);
        // the QPs stop at a 1e-4 duality gap, so the inputs agree only as far as the
        // cost's curvature pins them: to a few 1e-3 m/s², rad/s² with a heading weight
        // above the position weight, to 1.5e-2 with the path-following weights (w_yaw
        // 0.5: a flatter optimum), while the objectives agree to 2e-5
        assert!(
            du < 2.5e-2,
            "request {i} (w_lag {w_lag}): inputs differ by {du:e}"
        );
        assert!(
            dc < 2e-5,
            "request {i}: objectives {} vs {}",
            a.cost,
            b.cost
        );
        assert!(
            (a.max_slack - b.max_slack).abs() < 1e-3,
            "request {i}: slacks {} vs {}",
            a.max_slack,
            b.max_slack
        );
    }
    eprintln!("largest input difference {du_max:e}, relative objective difference {dcost_max:e}");
}

#[test]
fn the_condensed_mpc_pushes_straight_to_the_goal() {
    let mut m = mpc(Formulation::Condensed, 2);
    let target = Target {
        x: 1.5,
        y: 0.0,
        theta: 0.0,
    };
    let mut x: State = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
    let mut u_prev = Input::zeros();
    for c in 0..150 {
        let r = m.solve(&MpcRequest {
            orientation: 0,
            x0: x,
            target,
            path_start: None,
            yc_ref: 0.0,
            u_prev,
            budget_ns: None,
            stops: None,
            now_ns: c * 100_000_000,
        });
        assert_eq!(r.source, CommandSource::Solved, "cycle {c}");
        u_prev = r.input;
        x = m.model(0).step(&x, &r.input);
        assert!(x[3] >= -1e-9, "cycle {c}: reversed, v = {}", x[3]);
    }
    let err = (x[5] - 1.5).hypot(x[6]);
    assert!(err < 0.03, "box {err:.3} m from the goal");
    assert!(x[7].abs() < 0.02, "heading {:.4}", x[7]);
    assert!(x[3].abs() < 0.02, "the robot came to rest: v = {}", x[3]);
}
