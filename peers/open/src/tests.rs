use super::*;
use basepush_daemon::mpc::ocp::Target;
use basepush_daemon::mpc::prediction_model;
use basepush_dynamics::{BoxParams, RobotParams};

fn setup() -> (MpcConfig, PredictionModel, OcpLimits) {
    let cfg = MpcConfig {
        horizon: 8,
        ..MpcConfig::default()
    };
    let body = BoxParams::paper();
    let robot = RobotParams::pmb2();
    let model = match prediction_model(&cfg, &body, &robot, false) {
        Ok(m) => m,
        Err(e) => panic!("model: {e}"),
    };
    let lim = OcpLimits::resolve(&cfg, &robot, body.width, body.friction_deceleration());
    (cfg, model, lim)
}

fn instance(cfg: &MpcConfig, model: &PredictionModel, lim: OcpLimits) -> (Instance, Vec<Input>) {
    let x0 = model.pushing_state([0.1, -0.2, 0.3], 0.15, 0.1, 0.05, 0.02);
    let warm: Vec<Input> = (0..cfg.horizon)
        .map(|k| Input::new(0.1 - 0.02 * k as f64, 0.05 * (k as f64).sin()))
        .collect();
    let goal = Target {
        x: 2.0,
        y: 0.5,
        theta: 0.6,
    };
    let req = MpcRequest {
        orientation: 0,
        x0,
        target: goal,
        // a path that started behind the box: the references follow it
        path_start: Some([-0.2, -0.3, 0.25]),
        yc_ref: 0.0,
        u_prev: Input::new(0.05, -0.02),
        budget_ns: None,
        stops: None,
        now_ns: 0,
    };
    let inst = Instance::new(cfg, model, lim, &req, &warm);
    (inst, warm)
}

fn z_of(warm: &[Input]) -> Vec<f64> {
    let mut z: Vec<f64> = warm.iter().flat_map(|u| [u[0], u[1]]).collect();
    z.extend((0..warm.len()).map(|k| 0.01 * k as f64));
    z
}

#[test]
fn the_peer_rolls_out_the_mpcs_own_model() {
    let (cfg, model, lim) = setup();
    let peer = OpenPeer::new(cfg.clone(), model.clone(), OpenSettings::default());
    let (inst, warm) = instance(&cfg, &model, lim);
    let mut x = inst.x0;
    let mut worst: f64 = 0.0;
    for u in &warm {
        let a = peer.model().step(&x, u);
        let b = model.step(&x, u);
        worst = worst.max((a - b).amax());
        x = b;
    }
    assert!(worst <= 1e-12, "peer model differs from ours by {worst}");
}

#[test]
fn cost_and_constraint_gradients_match_central_differences() {
    let (cfg, model, lim) = setup();
    let (inst, warm) = instance(&cfg, &model, lim);
    let n = cfg.horizon;
    let nl = model.push_force_points();
    let oracle = Oracle {
        cfg: &cfg,
        model: &model,
        inst: &inst,
        n,
        n_lambda: nl,
        cache: RefCell::new(Rollout {
            z: Vec::new(),
            valid: false,
            xs: vec![State::zeros(); n],
            lin: vec![Linearisation::default(); n],
        }),
    };
    let z = z_of(&warm);
    let n1 = n * (SOFT_ROWS + nl);
    let d: Vec<f64> = (0..n1).map(|i| ((i * 7 % 11) as f64 - 5.0) * 0.1).collect();
    let mut g = vec![0.0; 3 * n];
    let mut jt = vec![0.0; 3 * n];
    assert!(oracle.df(&z, &mut g).is_ok());
    assert!(oracle.jf1t(&z, &d, &mut jt).is_ok());
    let e = 1e-6;
    for i in 0..3 * n {
        let (mut zp, mut zm) = (z.clone(), z.clone());
        zp[i] += e;
        zm[i] -= e;
        let (mut fp, mut fm) = (0.0, 0.0);
        assert!(oracle.f(&zp, &mut fp).is_ok() && oracle.f(&zm, &mut fm).is_ok());
        let fd = (fp - fm) / (2.0 * e);
        assert!(
            (fd - g[i]).abs() < 1e-5 * (1.0 + fd.abs()),
            "df[{i}]: {} vs fd {fd}",
            g[i]
        );
        let (mut rp, mut rm) = (vec![0.0; n1], vec![0.0; n1]);
        assert!(oracle.f1(&zp, &mut rp).is_ok() && oracle.f1(&zm, &mut rm).is_ok());
        let fd: f64 = (0..n1).map(|r| d[r] * (rp[r] - rm[r]) / (2.0 * e)).sum();
        assert!(
            (fd - jt[i]).abs() < 1e-5 * (1.0 + fd.abs()),
            "jf1t[{i}]: {} vs fd {fd}",
            jt[i]
        );
    }
}

#[test]
fn a_solve_lowers_the_cost_and_meets_the_rows_within_tolerance() {
    let (cfg, model, lim) = setup();
    let (inst, warm) = instance(&cfg, &model, lim);
    let mut peer = OpenPeer::new(cfg.clone(), model.clone(), OpenSettings::default());
    let r = match peer.solve(&inst, &warm) {
        Ok(r) => r,
        Err(e) => panic!("solve: {e}"),
    };
    let mut x = inst.x0;
    let xs: Vec<State> = warm
        .iter()
        .map(|u| {
            x = model.step(&x, u);
            x
        })
        .collect();
    let j0 = cost(&cfg, &inst, &xs, &warm, &vec![0.0; cfg.horizon]);
    assert!(
        r.cost < j0,
        "cost {} not below the warm start's {j0}",
        r.cost
    );
    for u in &r.inputs {
        assert!(u[0].abs() <= lim.a_max + 1e-12 && u[1].abs() <= lim.alpha_max + 1e-12);
    }
    // rows at the solution: violation at most the ALM tolerance
    let nl = model.push_force_points();
    let mut x = inst.x0;
    let mut lam = vec![0.0; nl];
    let mut out = vec![0.0; SOFT_ROWS + nl];
    for k in 0..cfg.horizon {
        model.push_forces(&x, &r.inputs[k], &mut lam);
        x = model.step(&x, &r.inputs[k]);
        node_rows(&cfg, &lim, inst.v_min[k], &x, r.slacks[k], &lam, &mut out);
        let worst = out.iter().cloned().fold(f64::MIN, f64::max);
        assert!(worst <= 1e-2, "node {k}: row violated by {worst}");
    }
    assert!(r.converged, "OpEn did not converge: {r:?}");
}
