//! The closed-form derivatives against the dual-number evaluation of the generic model.

use super::*;
use crate::params::{FrictionLaw, FrictionModel};
use crate::prediction::{PredictionConfig, PredictionModel};
use num_dual::DualSVec64;

type Dz = DualSVec64<NZ>;

fn seed(re: f64, i: usize) -> Dz {
    DualSVec64::from_re(re).derivative(i)
}

/// Closed-form values equal the generic f64 model bit for bit, and the derivatives
/// agree with a 10-direction dual-number evaluation of the same model, for both
/// friction laws and models, from rest (series branch) to fast sliding and turning.
#[test]
fn agrees_with_dual_numbers() {
    for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
        for model in [
            FrictionModel::Corners,
            FrictionModel::Patch { resolution: 4 },
        ] {
            let mut cfg = PredictionConfig::paper_default();
            cfg.friction.law = law;
            cfg.friction.model = model;
            let pm = PredictionModel::new(cfg).expect("config");
            let core = &pm.core;
            let cases: [([f64; 3], [f64; 3], [f64; 6]); 6] = [
                ([0.0; 3], [0.0; 3], [-0.6, 0.0, 0.0, 0.0, 0.0, 0.0]),
                (
                    [0.1, -0.05, 0.3],
                    [1e-4, -2e-4, 3e-4],
                    [-0.5, 0.1, 0.01, 0.0, 0.1, -0.2],
                ),
                (
                    [0.2, 0.1, -0.4],
                    [0.3, 0.1, 0.8],
                    [-0.4, 0.2, 0.3, 0.2, -0.3, 0.5],
                ),
                (
                    [-1.0, 2.0, 2.5],
                    [-1.0, 0.5, -0.2],
                    [-1.5, 2.4, -0.9, 0.4, 1.0, -1.0],
                ),
                (
                    [0.0, 0.0, 0.05],
                    [0.6, -0.02, 0.05],
                    [-0.58, 0.02, 0.6, 0.0, 0.2, 0.1],
                ),
                (
                    [0.5, 0.5, 1.0],
                    [0.01, 0.01, 1.5],
                    [0.0, 0.0, 0.1, 0.1, 0.0, 0.0],
                ),
            ];
            for (q, qd, r) in cases {
                let robot = RobotMotion {
                    pos: [r[0], r[1]],
                    vel: [r[2], r[3]],
                    acc: [r[4], r[5]],
                };
                let a = box_accel_jac(core, &robot, q, qd, NZ);
                let (acc, lam) = core.box_accel(&robot, q, qd);
                for (mine, reference) in a.acc.iter().zip(acc.iter()) {
                    assert_eq!(mine.to_bits(), reference.to_bits(), "{law:?} {q:?}");
                }
                assert_eq!(a.lambda.to_bits(), lam.to_bits());
                let rd = RobotMotion {
                    pos: [Dz::from_re(r[0]), Dz::from_re(r[1])],
                    vel: [seed(r[2], Z_VEL), seed(r[3], Z_VEL + 1)],
                    acc: [seed(r[4], Z_ACC), seed(r[5], Z_ACC + 1)],
                };
                let qdual = [seed(q[0], Z_Q), seed(q[1], Z_Q + 1), seed(q[2], Z_Q + 2)];
                let qddual = [
                    seed(qd[0], Z_QD),
                    seed(qd[1], Z_QD + 1),
                    seed(qd[2], Z_QD + 2),
                ];
                let (accd, lamd) = core.box_accel(&rd, qdual, qddual);
                let rows = [
                    (&accd[0], &a.d_acc[0]),
                    (&accd[1], &a.d_acc[1]),
                    (&accd[2], &a.d_acc[2]),
                    (&lamd, &a.d_lambda),
                ];
                for (dual, mine) in rows {
                    let g = super::super::model::grad(dual);
                    let scale = 1.0 + g.amax();
                    for k in 0..NZ {
                        assert!(
                            (g[k] - mine[k]).abs() <= 1e-12 * scale,
                            "{law:?} {model:?} q {q:?} qd {qd:?} col {k}: {} vs {}",
                            mine[k],
                            g[k]
                        );
                    }
                }
            }
        }
    }
}
type Ds = DualSVec64<NS>;

/// The stage partials by one 11-direction dual evaluation of the generic model:
/// the implementation this module replaces, kept as the reference.
fn stage_partials_dual(
    core: &Core,
    x: &[f64; NX],
    u: &[f64; NU],
    tau: f64,
    h: f64,
    w: [f64; 3],
) -> (
    SMatrix<f64, 3, NS>,
    f64,
    SVector<f64, NS>,
    [SVector<f64, NS>; 5],
) {
    let wd: [Ds; 3] = [
        super::seed(w[0], W0),
        super::seed(w[1], W0 + 1),
        super::seed(w[2], W0 + 2),
    ];
    let r: [Ds; 5] = [
        konst(x[0]),
        konst(x[1]),
        super::seed(x[2], R0),
        super::seed(x[3], R0 + 1),
        super::seed(x[4], R0 + 2),
    ];
    let ud: [Ds; 2] = [super::seed(u[0], U0), super::seed(u[1], U0 + 1)];
    let rn = robot_flow(r, ud, tau);
    let motion = RobotMotion::unicycle(rn[0], rn[1], rn[2], rn[3], rn[4], ud[0]);
    let q: [Ds; 3] = [
        wd[0] * h + super::seed::<NS>(x[5], Q0),
        wd[1] * h + super::seed::<NS>(x[6], Q0 + 1),
        wd[2] * h + super::seed::<NS>(x[7], Q0 + 2),
    ];
    let (acc, lam) = core.box_accel(&motion, q, wd);
    let mut gmat = SMatrix::<f64, 3, NS>::zeros();
    for i in 0..3 {
        let gi = wd[i] - acc[i] * h - x[8 + i];
        gmat.set_row(i, &grad(&gi).transpose());
    }
    let rg = [
        grad(&rn[0]),
        grad(&rn[1]),
        grad(&rn[2]),
        grad(&rn[3]),
        grad(&rn[4]),
    ];
    (gmat, lam.re, grad(&lam), rg)
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + scale)
}

/// Stage partials and the start-of-period push-force gradient agree with the
/// dual-number evaluation of the generic model, over states from rest to fast
/// turning pushes, for implicit Euler's and SDIRK2's stage lengths.
#[test]
fn stage_partials_agree_with_dual_numbers() {
    let pm = PredictionModel::new(PredictionConfig::paper_default()).expect("config");
    let core = &pm.core;
    let states: [([f64; NX], [f64; NU]); 5] = [
        (
            [-0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0],
        ),
        (
            [
                -0.58, 0.01, 0.02, 0.05, 0.01, 0.0, 0.0, 0.01, 0.04, 0.0, 0.002,
            ],
            [0.3, -0.2],
        ),
        (
            [-0.5, 0.1, 0.3, 0.6, 0.4, 0.1, 0.2, 0.25, 0.55, 0.2, 0.3],
            [-0.5, 0.8],
        ),
        (
            [1.4, -2.0, 2.8, 1.0, -0.5, 2.0, -2.1, 2.9, -0.9, 0.3, -0.6],
            [1.0, 1.0],
        ),
        (
            [-0.6, 0.0, 0.0, 0.0, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.7],
            [0.0, -1.5],
        ),
    ];
    for (x, u) in states {
        for (tau, eta) in [(0.1, 0.1), (0.029, 0.029), (0.1, 0.029)] {
            let w = [x[8] + 0.01, x[9] - 0.02, x[10] + 0.03];
            let a = stage_partials(core, &x, &u, tau, eta, w);
            let (gmat, lam, lg, rg) = stage_partials_dual(core, &x, &u, tau, eta, w);
            assert!(
                close(a.lambda, lam, lam.abs()),
                "{x:?}: λ {} vs {lam}",
                a.lambda
            );
            let sg = gmat.amax();
            for (mine, reference) in a.gmat.iter().zip(gmat.iter()) {
                assert!(
                    close(*mine, *reference, sg),
                    "{x:?}: G {mine} vs {reference}"
                );
            }
            let sl = lg.amax();
            for (mine, reference) in a.lg.iter().zip(lg.iter()) {
                assert!(
                    close(*mine, *reference, sl),
                    "{x:?}: λ {mine} vs {reference}"
                );
            }
            for (i, row) in rg.iter().enumerate() {
                let mine = &a.rn_grad[i];
                for k in 0..3 {
                    assert_eq!(mine[k].to_bits(), row[R0 + k].to_bits());
                }
                for k in 0..NU {
                    assert_eq!(mine[3 + k].to_bits(), row[U0 + k].to_bits());
                }
            }
        }
        // λ at the start, against all 13 directions of the continuous model
        let xd: [DualSVec64<NP>; NX] = core::array::from_fn(|j| super::seed(x[j], j));
        let udd = [super::seed::<NP>(u[0], NX), super::seed(u[1], NX + 1)];
        let (_, lref) = core.derivative(&xd, &udd);
        let (lam, g) = start_lambda_partials(core, &x, &u);
        // num-dual's arithmetic may round the real part differently by an ulp
        assert!(
            close(lam, lref.re, lref.re.abs()),
            "{x:?}: λ {lam} vs {}",
            lref.re
        );
        let gr = grad(&lref);
        for j in 0..NP {
            assert!(
                close(g[j], gr[j], gr.amax()),
                "{x:?} λ_{j}: {} vs {}",
                g[j],
                gr[j]
            );
        }
    }
}
