//! The MPC in closed loop against its own prediction model (no model error, no noise):
//! known outcomes of simple pushes, and the fallback rules.

use basepush_daemon::mpc::{CommandSource, Input, Mpc, MpcConfig, MpcRequest, State, Target};
use basepush_dynamics::{BoxParams, RobotParams};

/// The prediction step of the default configuration (0.1 s), ns: one control period
/// of the paper's 10 Hz loop.
const STEP_NS: u64 = 100_000_000;

fn mpc() -> Mpc {
    Mpc::new(
        MpcConfig::default(),
        BoxParams::paper(),
        RobotParams::pmb2(),
    )
    .unwrap()
}

/// Runs the MPC against its model from a centred push at 0.1 m/s; returns the final
/// state, the largest |y_c| and the smallest v seen.
fn closed_loop(m: &mut Mpc, target: Target, cycles: usize) -> (State, f64, f64, usize) {
    let mut x = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
    let mut u_prev = Input::zeros();
    let (mut yc_max, mut v_min) = (0.0f64, f64::INFINITY);
    let mut solved = 0;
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
            now_ns: c * STEP_NS,
        };
        let r = m.solve(&req);
        if r.source == CommandSource::Solved {
            solved += 1;
        }
        u_prev = r.input;
        x = m.model(0).step(&x, &r.input);
        yc_max = yc_max.max(basepush_dynamics::prediction::contact_y(&x).abs());
        v_min = v_min.min(x[3]);
    }
    (x, yc_max, v_min, solved)
}

#[test]
fn a_straight_push_reaches_the_goal_and_stops_with_contact_kept() {
    let mut m = mpc();
    let target = Target {
        x: 1.5,
        y: 0.0,
        theta: 0.0,
    };
    let (x, yc, vmin, solved) = closed_loop(&mut m, target, 150);
    assert_eq!(solved, 150, "every cycle's SQP was accepted");
    let err = (x[5] - 1.5).hypot(x[6]);
    assert!(err < 0.03, "box {:.3} m from the goal", err);
    assert!(x[7].abs() < 0.02, "heading {:.4}", x[7]);
    assert!(yc < 0.01, "contact stayed centred: |y_c| ≤ {yc}");
    assert!(vmin >= -1e-9, "never reversed: v_min {vmin}");
    assert!(x[3].abs() < 0.02, "the robot came to rest: v = {}", x[3]);
}

#[test]
fn a_turning_push_reaches_position_and_heading() {
    let mut m = mpc();
    let target = Target {
        x: 2.5,
        y: 0.5,
        theta: 0.4,
    };
    let (x, yc, vmin, _) = closed_loop(&mut m, target, 120);
    let err = (x[5] - 2.5).hypot(x[6] - 0.5);
    let yaw = (x[7] - 0.4).abs();
    assert!(err < 0.05, "box {:.3} m from the goal", err);
    assert!(
        yaw < 5f64.to_radians(),
        "heading error {:.2} deg",
        yaw.to_degrees()
    );
    let lim = m.limits(0).yc_max;
    assert!(yc <= lim + 0.02, "|y_c| {yc} within the face (bound {lim})");
    assert!(vmin >= -1e-9);
}

/// A fresh MPC and the request of a centred push at 0.2 m/s towards a goal 2 m
/// straight ahead, at `now_ns`.
fn straight_push(now_ns: u64) -> (Mpc, MpcRequest) {
    let m = mpc();
    let x = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.2, 0.0, 0.0, 0.0);
    let req = MpcRequest {
        orientation: 0,
        x0: x,
        target: Target {
            x: 2.0,
            y: 0.0,
            theta: 0.0,
        },
        path_start: None,
        yc_ref: 0.0,
        u_prev: Input::zeros(),
        budget_ns: None,
        stops: None,
        now_ns,
    };
    (m, req)
}

#[test]
fn without_a_usable_solve_the_shifted_plan_then_braking_is_used() {
    let (mut m, good) = straight_push(0);
    let x = good.x0;
    let r = m.solve(&good);
    assert_eq!(r.source, CommandSource::Solved);
    let plan: Vec<Input> = m.plan_inputs().to_vec();
    let mut bad = good;
    bad.x0[0] = f64::NAN;
    bad.now_ns = STEP_NS;
    let r = m.solve(&bad);
    assert_eq!(r.source, CommandSource::ShiftedPlan);
    assert_eq!(r.input, plan[1], "the plan's input for this period");
    // N − 1 steps after the solve the plan still holds; one more: braking within a_max
    let n = m.config().horizon as u64;
    bad.now_ns = (n - 1) * STEP_NS;
    assert_eq!(m.solve(&bad).source, CommandSource::ShiftedPlan);
    bad.now_ns = n * STEP_NS;
    let last = m.solve(&bad);
    assert_eq!(last.source, CommandSource::Braking);
    let mut fresh = mpc();
    let r = fresh.solve(&MpcRequest {
        x0: {
            let mut y = x;
            y[7] = f64::NAN;
            y[3] = 0.2;
            y
        },
        ..good
    });
    assert_eq!(r.source, CommandSource::Braking);
    assert!((r.input[0] + m.limits(0).a_max.min(0.2 / 0.1)).abs() < 1e-12);
}

#[test]
fn a_zero_budget_stops_before_the_first_iteration_after_one_measured() {
    let mut m = mpc();
    let x = m
        .model(0)
        .pushing_state([0.0, 0.0, 0.0], 0.2, 0.0, 0.0, 0.0);
    let req = MpcRequest {
        orientation: 0,
        x0: x,
        target: Target {
            x: 2.0,
            y: 0.0,
            theta: 0.0,
        },
        path_start: None,
        yc_ref: 0.0,
        u_prev: Input::zeros(),
        budget_ns: None,
        stops: None,
        now_ns: 0,
    };
    m.solve(&req);
    let r = m.solve(&MpcRequest {
        budget_ns: Some(0),
        stops: None,
        ..req
    });
    assert!(r.out_of_time);
    assert_eq!(r.sqp_accepted, 0);
    assert_eq!(r.source, CommandSource::ShiftedPlan);
}

/// A solve the wall-clock budget cut short repeats bit for bit from its recorded stop
/// points (`basepush replay` of a realtime recording): budgets from 1 µs (the first
/// QP cut at once) up to ones no solve reaches, over a short closed loop; each live
/// solve is repeated on a twin MPC with the same history, given only the stops.
#[test]
fn a_budget_limited_solve_repeats_bit_for_bit_from_its_stop_points() {
    let target = Target {
        x: 1.5,
        y: 0.2,
        theta: 0.3,
    };
    let mut cuts = 0;
    for budget_us in [1u64, 300, 1_000, 3_000, 10_000, 1_000_000] {
        let (mut live, mut twin) = (mpc(), mpc());
        let mut x = live
            .model(0)
            .pushing_state([0.0, 0.0, 0.0], 0.1, 0.0, 0.0, 0.0);
        let mut u_prev = Input::zeros();
        for cycle in 0..8u64 {
            let req = MpcRequest {
                orientation: 0,
                x0: x,
                target,
                path_start: None,
                yc_ref: 0.0,
                u_prev,
                budget_ns: Some(budget_us * 1_000),
                stops: None,
                now_ns: cycle * STEP_NS,
            };
            let a = live.solve(&req);
            let b = twin.solve(&MpcRequest {
                budget_ns: None,
                stops: Some(a.stops),
                ..req
            });
            let what = format!("budget {budget_us} µs, cycle {cycle}");
            assert_eq!(a.input[0].to_bits(), b.input[0].to_bits(), "{what}: a");
            assert_eq!(a.input[1].to_bits(), b.input[1].to_bits(), "{what}: α");
            assert_eq!(a.cost.to_bits(), b.cost.to_bits(), "{what}: cost");
            assert_eq!(
                (
                    a.source,
                    a.sqp_accepted,
                    a.qp_iterations,
                    a.out_of_time,
                    a.stops
                ),
                (
                    b.source,
                    b.sqp_accepted,
                    b.qp_iterations,
                    b.out_of_time,
                    b.stops
                ),
                "{what}"
            );
            for (p, q) in live.predicted_states().iter().zip(twin.predicted_states()) {
                assert!(
                    p.iter()
                        .zip(q.iter())
                        .all(|(u, v)| u.to_bits() == v.to_bits())
                );
            }
            cuts += usize::from(a.stops.cut);
            u_prev = a.input;
            x = live.model(0).step(&x, &a.input);
        }
    }
    // 1 µs cannot cover a rollout with Jacobians: the first QP is cut at least once
    assert!(cuts > 0, "no solve was cut by its budget");
}

/// At a control period shorter than the prediction step (10 ms against 0.1 s) the
/// warm start and the fallback follow the plan's own clock: the plan's input for the
/// moment is the one of the step that moment falls in (rounded to the nearest step),
/// and the fallback lasts N − 1 steps of time, not N − 1 cycles.
#[test]
fn at_a_10_ms_period_the_plan_moves_one_step_every_ten_cycles() {
    const MS: u64 = 1_000_000;
    let (mut m, good) = straight_push(5_000 * MS);
    assert_eq!(m.solve(&good).source, CommandSource::Solved);
    let plan: Vec<Input> = m.plan_inputs().to_vec();
    assert_ne!(
        plan[0], plan[1],
        "the test needs a plan whose inputs differ"
    );
    let mut bad = good;
    bad.x0[0] = f64::NAN;
    // (ms after the solve, the plan step whose input applies)
    for (t_ms, step) in [(10, 0), (40, 0), (60, 1), (110, 1), (160, 2), (240, 2)] {
        bad.now_ns = good.now_ns + t_ms * MS;
        let r = m.solve(&bad);
        assert_eq!(r.source, CommandSource::ShiftedPlan, "{t_ms} ms");
        assert_eq!(r.input, plan[step], "{t_ms} ms: the input of step {step}");
    }
    let n = m.config().horizon as u64;
    let mut t = 250;
    while t < (n - 1) * 100 {
        t += 10;
        bad.now_ns = good.now_ns + t * MS;
        assert_eq!(m.solve(&bad).source, CommandSource::ShiftedPlan, "{t} ms");
    }
    bad.now_ns = good.now_ns + n * 100 * MS;
    assert_eq!(
        m.solve(&bad).source,
        CommandSource::Braking,
        "{} ms",
        n * 100
    );
}

/// A push's first cycle starts from the push-start template ([`Mpc::reset`]): on push
/// starts unlike the template's own (elsewhere, turned, the contact off the centre,
/// the goal farther and to the side), the Riccati backend's two QPs take fewer
/// interior-point iterations than from the cold start ([`Mpc::reset_cold`]).
/// The template is built from the configuration alone: the same bits every time.
#[test]
fn a_push_start_from_the_template_takes_fewer_iterations_than_a_cold_one() {
    use basepush_daemon::mpc::QpSolver;
    use basepush_daemon::mpc::ocp::ix;
    let build = || {
        Mpc::new(
            MpcConfig {
                qp_solver: QpSolver::Riccati,
                ..MpcConfig::default()
            },
            BoxParams::paper(),
            RobotParams::pmb2(),
        )
        .unwrap()
    };
    let mut m = build();
    let again = build();
    assert!(
        m.push_start_inputs()
            .iter()
            .zip(again.push_start_inputs())
            .all(|(a, b)| a
                .iter()
                .zip(b.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits()))
    );
    assert!(
        m.push_start_inputs().iter().any(|u| u[0] > 0.0),
        "the template accelerates"
    );
    // push starts unlike the template's (elsewhere, turned, off-centre, the goal
    // farther and to the side): with the default early tolerances a single one can
    // cost the same either way, so the sum over several is compared
    let (mut templated, mut cold) = (0, 0);
    for (pose, yc, goal, side, turn) in [
        ([0.7, -0.4, 0.5], 0.04, 2.5, 0.6, 0.3),
        ([-1.0, 0.8, -1.2], -0.05, 1.5, -0.4, -0.4),
        ([0.2, 0.3, 2.5], 0.0, 3.0, 0.2, 0.1),
        ([1.5, -1.0, -2.8], 0.08, 1.2, 0.5, 0.6),
    ] {
        let x0 = m.model(0).pushing_state(pose, 0.0, 0.0, 0.03, yc);
        let (bx, by, bt) = (x0[ix::XO], x0[ix::YO], x0[ix::TO]);
        let (s, c) = bt.sin_cos();
        let req = MpcRequest {
            orientation: 0,
            x0,
            target: Target {
                x: bx + goal * c - side * s,
                y: by + goal * s + side * c,
                theta: bt + turn,
            },
            path_start: Some([bx, by, bt]),
            yc_ref: 0.0,
            u_prev: Input::zeros(),
            budget_ns: None,
            stops: None,
            now_ns: 0,
        };
        m.reset();
        let t = m.solve(&req);
        m.reset_cold();
        let c = m.solve(&req);
        for r in [&t, &c] {
            assert_eq!(r.source, CommandSource::Solved);
            assert_eq!(r.sqp_accepted, 2);
        }
        templated += t.qp_iterations;
        cold += c.qp_iterations;
    }
    assert!(
        templated < cold,
        "template {templated} against cold {cold} iterations"
    );
}

/// The first cycles of a push from rest, off-centre and turned, against the model:
/// (IP iterations, the commanded inputs) per cycle.
fn push_start_cycles(cfg: MpcConfig, cycles: usize) -> Vec<(u32, Input)> {
    let mut m = Mpc::new(cfg, BoxParams::paper(), RobotParams::pmb2()).unwrap();
    let mut x = m
        .model(0)
        .pushing_state([0.7, -0.4, 0.5], 0.0, 0.0, 0.03, 0.04);
    let (bx, by, bt) = (x[5], x[6], x[7]);
    let (s, c) = bt.sin_cos();
    let target = Target {
        x: bx + 2.5 * c - 0.6 * s,
        y: by + 2.5 * s + 0.6 * c,
        theta: bt + 0.3,
    };
    m.reset();
    let mut u_prev = Input::zeros();
    let mut out = Vec::new();
    for k in 0..cycles as u64 {
        let r = m.solve(&MpcRequest {
            orientation: 0,
            x0: x,
            target,
            path_start: Some([bx, by, bt]),
            yc_ref: 0.0,
            u_prev,
            budget_ns: None,
            stops: None,
            now_ns: k * STEP_NS,
        });
        assert_eq!(r.source, CommandSource::Solved);
        assert_eq!(r.sqp_accepted, 2);
        out.push((r.qp_iterations, r.input));
        u_prev = r.input;
        x = m.model(0).step(&x, &r.input);
    }
    out
}

/// An SQP step's first QP solved to the looser early tolerances (its answer only
/// moves the linearisation point) saves interior-point iterations where the QPs are
/// hardest, a push's first cycles, with either QP solver; the commands stay those of
/// QPs solved to the same tolerances everywhere, up to the SQP's own inexactness.
#[test]
fn loose_early_qps_save_iterations_at_a_push_start_and_keep_the_commands() {
    use basepush_daemon::mpc::QpSolver;
    use basepush_daemon::mpc::ocp::QpTolerances;
    for qp_solver in [QpSolver::Riccati, QpSolver::Clarabel] {
        let early = MpcConfig {
            qp_solver,
            ..MpcConfig::default()
        };
        let all_last = MpcConfig {
            early_qp_tol_gap: QpTolerances::LAST.gap_rel,
            early_qp_tol_feas: QpTolerances::LAST.feas,
            ..early.clone()
        };
        let a = push_start_cycles(early, 10);
        let b = push_start_cycles(all_last, 10);
        let (ia, ib): (u32, u32) = (a.iter().map(|c| c.0).sum(), b.iter().map(|c| c.0).sum());
        assert!(
            ia < ib,
            "{qp_solver:?}: {ia} iterations with early tolerances, {ib} without"
        );
        let du = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p.1 - q.1).amax())
            .fold(0.0f64, f64::max);
        eprintln!("{qp_solver:?}: {ia} against {ib} iterations, commands within {du:.2e}");
        assert!(du < 0.05, "{qp_solver:?}: commands differ by {du}");
    }
}
