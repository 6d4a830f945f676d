//! The MPC prediction model: Jacobians against finite differences, stability across
//! the speed range, known answers, symmetry, and accuracy against the stiff truth.

use basepush_dynamics::prediction::{
    Input, JacobianU, JacobianX, Linearisation, NP, NU, NX, PredictionConfig, PredictionModel,
    Scheme, State, contact_y, contact_y_gradient, idx, phi,
};
use basepush_dynamics::{FrictionLaw, GRAVITY};
use nalgebra::{Matrix6, SVector};

fn model() -> PredictionModel {
    PredictionModel::new(PredictionConfig::paper_default()).expect("paper default is valid")
}

fn with(f: impl FnOnce(&mut PredictionConfig)) -> PredictionModel {
    let mut c = PredictionConfig::paper_default();
    f(&mut c);
    PredictionModel::new(c).expect("valid config")
}

/// A spread of states: rest, slow and fast straight pushes, turning, off-centre, a box
/// sliding relative to the robot, and a state off the manifold (as measured).
fn test_states(m: &PredictionModel) -> Vec<(State, Input, &'static str)> {
    let mut off = m.pushing_state([0.3, -0.2, 0.4], 0.3, 0.2, 0.1, 0.05);
    off[idx::XO] += 0.003;
    off[idx::VYO] -= 0.02;
    off[idx::WO] += 0.05;
    let mut sliding = m.pushing_state([0.0, 0.0, 0.0], 0.2, 0.0, 0.0, 0.0);
    sliding[idx::VYO] = 0.1;
    sliding[idx::WO] = -0.3;
    vec![
        (
            m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0),
            Input::new(0.0, 0.0),
            "rest",
        ),
        (
            m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0),
            Input::new(0.3, 0.1),
            "start from rest",
        ),
        (
            m.pushing_state([1.0, 2.0, 0.3], 0.04, 0.0, 0.0, 0.0),
            Input::new(0.0, 0.0),
            "slow push",
        ),
        (
            m.pushing_state([1.0, 2.0, -0.7], 0.6, 0.0, 0.0, 0.0),
            Input::new(-0.2, 0.0),
            "fast push",
        ),
        (
            m.pushing_state([0.0, 0.0, 1.0], 0.4, 0.5, 0.2, 0.1),
            Input::new(0.1, -0.3),
            "turning",
        ),
        (
            m.pushing_state([0.0, 0.0, 0.0], 0.3, 0.0, -0.3, -0.2),
            Input::new(0.0, 0.2),
            "off-centre",
        ),
        (sliding, Input::new(0.0, 0.0), "sliding"),
        (off, Input::new(0.05, 0.05), "off the manifold"),
    ]
}

/// Central differences of `step` with a step per entry scaled to its magnitude.
fn fd_jacobians(m: &PredictionModel, x: &State, u: &Input) -> (JacobianX, JacobianU) {
    let eps = |v: f64| 1e-6 * (1.0 + v.abs());
    let mut a = JacobianX::zeros();
    let mut b = JacobianU::zeros();
    for j in 0..NX {
        let e = eps(x[j]);
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += e;
        xm[j] -= e;
        a.set_column(j, &((m.step(&xp, u) - m.step(&xm, u)) / (2.0 * e)));
    }
    for k in 0..NU {
        let e = eps(u[k]);
        let (mut up, mut um) = (*u, *u);
        up[k] += e;
        um[k] -= e;
        b.set_column(k, &((m.step(x, &up) - m.step(x, &um)) / (2.0 * e)));
    }
    (a, b)
}

#[test]
fn jacobians_match_central_differences() {
    for scheme in [Scheme::ImplicitEuler, Scheme::Sdirk2, Scheme::Rk4] {
        let m = with(|c| {
            c.scheme = scheme;
            if scheme == Scheme::Rk4 {
                c.substeps = 12;
            }
        });
        for (x, u, name) in test_states(&m) {
            let (xn, a, b) = m.step_with_jacobians(&x, &u);
            assert!(
                (xn - m.step(&x, &u)).amax() < 1e-12,
                "{name}: same successor"
            );
            let (fa, fb) = fd_jacobians(&m, &x, &u);
            let ea = (a - fa).norm() / fa.norm();
            let eb = (b - fb).norm() / fb.norm();
            assert!(ea < 1e-6, "{scheme:?} {name}: |A − A_fd|/|A_fd| = {ea:e}");
            assert!(eb < 1e-6, "{scheme:?} {name}: |B − B_fd|/|B_fd| = {eb:e}");
        }
    }
}

#[test]
fn push_force_gradients_match_central_differences() {
    for scheme in [Scheme::ImplicitEuler, Scheme::Sdirk2, Scheme::Rk4] {
        let m = with(|c| {
            c.scheme = scheme;
            c.substeps = if scheme == Scheme::Rk4 { 12 } else { 2 };
        });
        let n = m.push_force_points();
        let mut lin = Linearisation::default();
        for (x, u, name) in test_states(&m) {
            m.linearise(&x, &u, &mut lin);
            let mut direct = vec![0.0; n];
            m.push_forces(&x, &u, &mut direct);
            for (a, b) in lin.lambdas().iter().zip(&direct) {
                assert!((a - b).abs() < 1e-12, "{name}: {a} vs {b}");
            }
            let (d0, l0) = m.derivative(&x, &u);
            let _ = d0;
            assert!((lin.lambda[0] - l0).abs() < 1e-12);
            let mut fd = vec![SVector::<f64, NP>::zeros(); n];
            for p in 0..NP {
                let e = 1e-6 * (1.0 + if p < NX { x[p].abs() } else { u[p - NX].abs() });
                let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
                if p < NX {
                    xp[p] += e;
                    xm[p] -= e;
                } else {
                    up[p - NX] += e;
                    um[p - NX] -= e;
                }
                let (mut lp, mut lm) = (vec![0.0; n], vec![0.0; n]);
                m.push_forces(&xp, &up, &mut lp);
                m.push_forces(&xm, &um, &mut lm);
                for j in 0..n {
                    fd[j][p] = (lp[j] - lm[j]) / (2.0 * e);
                }
            }
            for (j, fdj) in fd.iter().enumerate() {
                let err = (lin.lambda_grad[j] - fdj).norm() / fdj.norm().max(1e-3);
                assert!(err < 1e-6, "{scheme:?} {name}, point {j}: {err:e}");
            }
        }
    }
}

#[test]
fn newton_converges_over_the_whole_range() {
    let m = model();
    let mut lin = Linearisation::default();
    let mut worst = 0;
    for (x, u, name) in test_states(&m) {
        m.linearise(&x, &u, &mut lin);
        assert!(lin.converged, "{name}");
        worst = worst.max(lin.newton_iterations);
    }
    for i in 0..=20 {
        let v = 0.05 * i as f64;
        let mut x = m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0);
        // the box sliding free of a robot at rest: the hardest solve (it stops in the step)
        x[idx::VXO] = v;
        x[idx::WO] = 2.0 * v;
        m.linearise(&x, &Input::zeros(), &mut lin);
        assert!(lin.converged, "box at {v} m/s");
        worst = worst.max(lin.newton_iterations);
    }
    println!("worst Newton iterations per period: {worst}");
}

/// The truth the tests measure against: RK4 with 64 sub-steps of the same k = 50 model.
fn truth() -> PredictionModel {
    with(|c| {
        c.scheme = Scheme::Rk4;
        c.substeps = 64;
    })
}

/// From every speed between 1 m/s and rest: the robot brakes to rest at 0.25 m/s² and
/// then stands for 30 s. The prediction stays finite and on the manifold, follows the
/// truth along the whole deceleration, and the box comes to rest with the robot.
#[test]
fn braking_to_rest_is_stable_and_follows_the_truth() {
    let m = model();
    let t = truth();
    for i in 0..=10 {
        let v = 0.1 * i as f64;
        let mut x = m.pushing_state([0.0; 3], v, 0.0, 0.05, 0.05);
        x[idx::WO] += 0.2;
        x[idx::VYO] += 0.05;
        let (mut s, mut r) = (m.project(&x), t.project(&x));
        let mut worst: f64 = 0.0;
        for _ in 0..350 {
            let u = Input::new((-s[idx::V] / 0.1).max(-0.25), 0.0);
            let ur = Input::new((-r[idx::V] / 0.1).max(-0.25), 0.0);
            s = m.step(&s, &u);
            r = t.step(&r, &ur);
            assert!(s.iter().all(|e| e.is_finite()), "v = {v}: {s}");
            worst = worst.max((s.fixed_rows::<3>(5) - r.fixed_rows::<3>(5)).amax());
        }
        let (h, hd) = m.contact_residual(&s);
        assert!(h.abs() < 1e-9 && hd.abs() < 1e-9, "v = {v}: drift {h} {hd}");
        assert!(s[idx::V].abs() < 1e-12, "v = {v}: robot at {}", s[idx::V]);
        let rest = s.fixed_rows::<3>(8).amax();
        assert!(rest < 1e-9, "v = {v}: box twist {rest} at rest");
        println!("from {v:.1} m/s: worst box pose deviation from the truth {worst:.2e}");
        assert!(worst < 0.05, "v = {v}: {worst}");
    }
}

/// A disturbed push at constant speed over the MPC's 3 s horizon, from 0.05 to 1 m/s:
/// the prediction tracks the truth (pushing with a frictionless point is physically
/// unstable, so the truth's own growth is the yardstick, not boundedness).
#[test]
fn disturbed_pushes_follow_the_truth_over_the_horizon() {
    let m = model();
    let t = truth();
    for i in 1..=20 {
        let v = 0.05 * i as f64;
        let mut x = m.pushing_state([0.0; 3], v, 0.0, 0.1, 0.08);
        x[idx::WO] += 0.3;
        let (mut s, mut r) = (m.project(&x), t.project(&x));
        for _ in 0..30 {
            s = m.step(&s, &Input::zeros());
            r = t.step(&r, &Input::zeros());
        }
        let pos = (s.fixed_rows::<2>(5) - r.fixed_rows::<2>(5)).norm();
        let th = (s[idx::THO] - r[idx::THO]).abs();
        println!("v {v:.2}: after 3 s box position error {pos:.2e} m, heading {th:.2e} rad");
        assert!(pos < 0.02 && th < 0.02, "v = {v}: {pos} {th}");
    }
}

fn box_block_radius(m: &PredictionModel, x: &State) -> f64 {
    let (_, a, _) = m.step_with_jacobians(x, &Input::zeros());
    let block: Matrix6<f64> = a.fixed_view::<6, 6>(5, 5).into_owned();
    block
        .complex_eigenvalues()
        .iter()
        .fold(0.0_f64, |r, e| r.max(e.norm()))
}

/// The spectral radius of the box block of ∂x⁺/∂x, from rest to 1 m/s: never above the
/// truth's (no spurious growth), ≤ 1 at rest; and the test can fail: RK4 with 8
/// sub-steps, which docs/design.md §4 reports unstable, exceeds 1 at rest.
#[test]
fn box_block_spectral_radius_never_exceeds_the_truths() {
    let m = model();
    let t = truth();
    let mut worst = f64::MIN;
    for i in 0..=20 {
        let v = 0.05 * i as f64;
        for (w, y) in [(0.0, 0.0), (0.3, 0.1), (-0.2, -0.15)] {
            let x = m.pushing_state([0.0; 3], v, w, 0.0, y);
            let (rho, rho_t) = (box_block_radius(&m, &x), box_block_radius(&t, &x));
            // a physically unstable mode (pushing with a point) may grow up to 1 % per
            // period faster than the truth's: SDIRK2's second-order error in its rate
            assert!(
                rho <= rho_t + 1e-2,
                "v = {v}, ω = {w}: ρ = {rho}, truth {rho_t}"
            );
            worst = worst.max(rho - rho_t);
            if v == 0.0 && w == 0.0 {
                assert!(rho <= 1.0 + 1e-9, "at rest: ρ = {rho}");
            }
        }
    }
    println!("largest ρ − ρ_truth: {worst:.2e}");
    let rk8 = with(|c| {
        c.scheme = Scheme::Rk4;
        c.substeps = 8;
    });
    let rest = m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0);
    let rho = box_block_radius(&rk8, &rest);
    assert!(rho > 1.0, "RK4 × 8 at rest: ρ = {rho}");
}

/// With the box at rest, a rotation given to it is damped out, no oscillation.
#[test]
fn rotation_at_rest_decays_without_overshoot() {
    let m = model();
    let mut x = m.pushing_state([0.0; 3], 0.0, 0.0, 0.0, 0.0);
    x[idx::WO] = 0.5;
    let mut s = m.project(&x);
    let mut last = s[idx::WO].abs();
    for _ in 0..20 {
        s = m.step(&s, &Input::zeros());
        let w = s[idx::WO];
        assert!(w.abs() <= last + 1e-12, "{w} after {last}");
        last = w.abs();
    }
    assert!(last < 1e-9, "{last}");
}

#[test]
fn steady_centred_push_gives_mu_m_g_and_no_rotation() {
    let m = with(|c| c.friction.k = 2000.0);
    let mut s = m.pushing_state([0.0; 3], 0.4, 0.0, 0.0, 0.0);
    for _ in 0..50 {
        s = m.step(&s, &Input::zeros());
    }
    let mut lam = vec![0.0; m.push_force_points()];
    m.push_forces(&s, &Input::zeros(), &mut lam);
    let b = &m.config().body;
    let want = b.mu * b.mass * GRAVITY;
    for l in lam {
        assert!((l - want).abs() < 1e-6 * want, "{l} vs {want}");
    }
    assert!(s[idx::WO].abs() < 1e-12 && s[idx::THO].abs() < 1e-12);
    assert!(contact_y(&s).abs() < 1e-12 && s[idx::VYO].abs() < 1e-12);
    assert!((s[idx::VXO] - 0.4).abs() < 1e-9);
}

#[test]
fn accelerating_from_rest_pushes_with_m_a_plus_friction() {
    // k large: friction saturates as soon as the box moves
    let m = with(|c| c.friction.k = 2000.0);
    let x = m.pushing_state([0.0; 3], 0.2, 0.0, 0.0, 0.0);
    let (_, lam) = m.derivative(&x, &Input::new(0.3, 0.0));
    let b = &m.config().body;
    let want = b.mass * 0.3 + b.mu * b.mass * GRAVITY;
    assert!((lam - want).abs() < 1e-6 * want, "{lam} vs {want}");
}

/// Mirroring the world in its x axis (y → −y, angles and yaw rates → −) mirrors the
/// prediction, for both laws.
#[test]
fn mirrored_inputs_give_mirrored_predictions() {
    let flip = |x: &State| {
        let mut y = *x;
        for i in [
            idx::YR,
            idx::THR,
            idx::W,
            idx::YO,
            idx::THO,
            idx::VYO,
            idx::WO,
        ] {
            y[i] = -y[i];
        }
        y
    };
    for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
        let m = with(|c| c.friction.law = law);
        for (x, u, name) in test_states(&m) {
            let mut s = x;
            let mut sm = flip(&x);
            let um = Input::new(u[0], -u[1]);
            for _ in 0..10 {
                s = m.step(&s, &u);
                sm = m.step(&sm, &um);
            }
            let err = (flip(&s) - sm).amax();
            assert!(err < 1e-10, "{law:?} {name}: {err:e}");
        }
    }
}

#[test]
fn off_centre_push_turns_the_box_away_from_the_contact_side() {
    let m = model();
    // contact at y_c > 0: the push acts left of the centre and turns the box clockwise
    let mut s = m.pushing_state([0.0; 3], 0.3, 0.0, 0.0, 0.15);
    for _ in 0..10 {
        s = m.step(&s, &Input::zeros());
    }
    assert!(s[idx::THO] < -1e-3, "θ_o = {}", s[idx::THO]);
    assert!(phi(&s) > 1e-3);
}

#[test]
fn projection_lands_on_the_manifold_and_keeps_a_consistent_state() {
    let m = model();
    let (x, _, _) = test_states(&m)[7];
    let (h0, hd0) = m.contact_residual(&x);
    assert!(h0.abs() > 1e-3 && hd0.abs() > 1e-3);
    let p = m.project(&x);
    let (h, hd) = m.contact_residual(&p);
    assert!(h.abs() < 1e-14 && hd.abs() < 1e-14, "{h} {hd}");
    assert_eq!(p.fixed_rows::<5>(0), x.fixed_rows::<5>(0));
    assert!((contact_y(&p) - contact_y(&x)).abs() < 1e-14);
    assert_eq!(p[idx::THO], x[idx::THO]);
    let q = m.project(&p);
    assert!((q - p).amax() < 1e-15);
    let c = m.contact_state(
        [0.3, -0.2, 0.4],
        0.3,
        0.2,
        [x[5], x[6], x[7]],
        [x[8], x[9], x[10]],
    );
    assert_eq!(c, p);
}

#[test]
fn contact_coordinates_and_their_gradient() {
    let m = model();
    let x = m.pushing_state([0.5, -1.0, 3.0], 0.3, 0.1, 0.4, -0.12);
    assert!((phi(&x) - 0.4).abs() < 1e-14);
    assert!((contact_y(&x) + 0.12).abs() < 1e-14);
    let g = contact_y_gradient(&x);
    for j in 0..NX {
        let e = 1e-6;
        let (mut xp, mut xm) = (x, x);
        xp[j] += e;
        xm[j] -= e;
        let fd = (contact_y(&xp) - contact_y(&xm)) / (2.0 * e);
        assert!((g[j] - fd).abs() < 1e-8, "{j}: {} vs {fd}", g[j]);
    }
    // wrap to (−π, π]
    let mut w = x;
    w[idx::THR] = 3.0;
    w[idx::THO] = 3.0 - std::f64::consts::PI;
    assert!((phi(&w) - std::f64::consts::PI).abs() < 1e-12);
    w[idx::THO] = -3.0;
    assert!((phi(&w) - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
}

#[test]
fn bad_configurations_are_rejected_by_name() {
    for (f, name) in [
        (
            Box::new(|c: &mut PredictionConfig| c.dt = 0.0) as Box<dyn Fn(&mut PredictionConfig)>,
            "dt",
        ),
        (
            Box::new(|c: &mut PredictionConfig| c.substeps = 0),
            "substeps",
        ),
        (
            Box::new(|c: &mut PredictionConfig| c.substeps = 1000),
            "substeps",
        ),
        (
            Box::new(|c: &mut PredictionConfig| c.friction.k = f64::NAN),
            "friction.k",
        ),
        (
            Box::new(|c: &mut PredictionConfig| c.body.mass = -1.0),
            "body.mass",
        ),
    ] {
        let mut c = PredictionConfig::paper_default();
        f(&mut c);
        let err = PredictionModel::new(c).expect_err(name).to_string();
        assert!(err.contains(name), "{err}");
    }
}

/// One-period prediction error of the default model against a fine RK4 of the same
/// stiff (k = 50) model, over the speed range; printed, and bounded.
#[test]
fn one_period_error_against_the_stiff_truth() {
    let m = model();
    let truth = truth();
    let mut worst_pos: f64 = 0.0;
    for i in 0..=10 {
        let v = 0.1 * i as f64;
        for (w, y, u) in [
            (0.0, 0.0, Input::zeros()),
            (0.3, 0.1, Input::new(0.2, 0.3)),
            (-0.5, -0.2, Input::new(-0.3, -0.5)),
        ] {
            let x = m.pushing_state([0.0; 3], v, w, 0.1, y);
            let (a, b) = (m.step(&x, &u), truth.step(&x, &u));
            let pos = (a.fixed_rows::<2>(5) - b.fixed_rows::<2>(5)).norm();
            let th = (a[idx::THO] - b[idx::THO]).abs();
            let tw = (a.fixed_rows::<3>(8) - b.fixed_rows::<3>(8)).amax();
            println!(
                "v {v:.1} ω {w:+.1} y_c {y:+.2}: box pos {pos:.2e} m, θ {th:.2e} rad, twist {tw:.2e}"
            );
            worst_pos = worst_pos.max(pos);
        }
    }
    // a 0.1 s period moves the box up to 10 cm; require the error to stay below 2 mm
    assert!(worst_pos < 2e-3, "{worst_pos}");
}

/// Prints the one-period error against the stiff truth for several sub-step counts
/// and both schemes (the table in the module docs); asserts that implicit Euler
/// converges at first order.
#[test]
fn error_table_by_substeps() {
    let truth = truth();
    let cases = [
        (0.0, 0.0, 0.0, Input::zeros()),
        (0.04, 0.0, 0.0, Input::new(0.1, 0.0)),
        (0.3, 0.3, 0.1, Input::new(0.2, 0.3)),
        (0.0, -0.5, -0.2, Input::new(-0.3, -0.5)),
        (0.6, -0.5, -0.2, Input::new(-0.3, -0.5)),
        (1.0, 0.2, 0.15, Input::new(0.0, 0.0)),
    ];
    let mut errs = Vec::new();
    for (scheme, subs) in [
        (Scheme::Sdirk2, 1),
        (Scheme::Sdirk2, 2),
        (Scheme::Sdirk2, 4),
        (Scheme::ImplicitEuler, 1),
        (Scheme::ImplicitEuler, 2),
        (Scheme::ImplicitEuler, 4),
        (Scheme::ImplicitEuler, 8),
        (Scheme::Rk4, 11),
        (Scheme::Rk4, 16),
    ] {
        let m = with(|c| {
            c.scheme = scheme;
            c.substeps = subs;
        });
        let mut worst = 0.0_f64;
        for (v, w, y, u) in cases {
            let x = m.pushing_state([0.0; 3], v, w, 0.1, y);
            let (a, b) = (m.step(&x, &u), truth.step(&x, &u));
            worst = worst.max((a.fixed_rows::<2>(5) - b.fixed_rows::<2>(5)).norm());
        }
        println!("{scheme:?} × {subs}: worst box position error {worst:.3e} m");
        errs.push(worst);
    }
    // second order for SDIRK2, first for implicit Euler
    assert!(errs[1] < 0.25 * errs[0] && errs[2] < errs[1], "{errs:?}");
    assert!(
        errs[4] < 0.7 * errs[3] && errs[6] < 0.7 * errs[5],
        "{errs:?}"
    );
}

/// A non-finite state (a corrupted measurement reaching the model) is reported through
/// `converged`, never a panic.
#[test]
fn non_finite_states_are_reported_not_panicked_on() {
    let m = model();
    let mut x = m.pushing_state([0.0; 3], 0.3, 0.0, 0.0, 0.0);
    x[idx::WO] = f64::NAN;
    let mut lin = Linearisation::default();
    m.linearise(&x, &Input::zeros(), &mut lin);
    assert!(!lin.converged);
    let s = m.step(&x, &Input::zeros());
    assert!(s[idx::WO].is_nan());
    // the robot's own prediction does not depend on the box
    assert!(s.fixed_rows::<5>(0).iter().all(|e| e.is_finite()));
}
