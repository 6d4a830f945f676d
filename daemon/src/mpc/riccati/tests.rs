//! The solver against Clarabel on small random OCP-structured QPs, and its answers to
//! bad data.

use super::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

const NX: usize = 3;
const NU: usize = 2;

/// A small deterministic pseudo-random generator (xorshift), so that the tests do not
/// depend on a crate's stream.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// A random well-posed problem: PSD state weights (one state unweighted), PD input
/// weights, box bounds (one side infinite on one input), 2 rows per stage.
/// `NA` < `NX`: only the leading states are propagated (A zero elsewhere).
fn random_problem<const NA: usize>(seed: u64, n: usize) -> Problem<NX, NU, NA> {
    let mut g = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut p = Problem::<NX, NU, NA>::new(&vec![2; n + 1]);
    p.x0 = SVector::from_fn(|_, _| g.next());
    for k in 0..=n {
        let m = SMatrix::<f64, NX, NX>::from_fn(|_, _| g.next());
        let mut q = m.tr_mul(&m);
        q.row_mut(2).fill(0.0);
        q.column_mut(2).fill(0.0);
        p.q[k] = q;
        p.qv[k] = SVector::from_fn(|_, _| g.next());
        // no linear cost on the unweighted state: the problem stays bounded below
        p.qv[k][2] = 0.0;
        for i in p.rows(k) {
            p.cx[i] = SVector::from_fn(|_, _| g.next());
            p.cu[i] = if k < n {
                SVector::from_fn(|_, _| g.next())
            } else {
                SVector::zeros()
            };
            p.d[i] = 0.5 + g.next().abs(); // made feasible below
        }
        if k == n {
            break;
        }
        p.r[k] = SMatrix::from_fn(|i, j| if i == j { 0.5 + g.next().abs() } else { 0.0 });
        p.s[k] = SMatrix::from_fn(|_, _| 0.1 * g.next());
        p.rv[k] = SVector::from_fn(|_, _| g.next());
        p.a[k] = SMatrix::from_fn(|i, j| 0.3 * g.next() + if i == j { 1.0 } else { 0.0 });
        p.b[k] = SMatrix::from_fn(|_, _| g.next());
        p.c[k] = SVector::from_fn(|_, _| 0.1 * g.next());
        p.lb[k] = SVector::from_fn(|_, _| -0.3 - g.next().abs());
        p.ub[k] = SVector::from_fn(|_, _| 0.3 + g.next().abs());
        p.ub[k][1] = f64::INFINITY;
    }
    // feasible by construction: u = 0 (inside the bounds) and its trajectory satisfy
    // every row with a margin of at least 0.5
    let mut x = p.x0;
    for k in 0..=n {
        for i in p.rows(k) {
            p.d[i] += p.cx[i].dot(&x);
        }
        if k < n {
            x = super::lq::a_mul(&p.a[k], &x) + p.c[k];
        }
    }
    p
}

/// Solves `p` with Clarabel in the variables [x_1..x_N, u_0..u_{N−1}]; returns the
/// objective (with the x_0 terms) and the inputs.
///
/// Long: the reference, assembled densely in one piece and written apart from the
/// code it checks, so that a mistake shared by both is unlikely.
fn clarabel_solve<const NA: usize>(
    p: &Problem<NX, NU, NA>,
) -> Option<(f64, Vec<SVector<f64, NU>>)> {
    let n = p.horizon();
    let nv = n * (NX + NU);
    let xi = |k: usize| (k - 1) * NX;
    let ui = |k: usize| n * NX + k * NU;
    let mut hp = vec![vec![0.0; nv]; nv];
    let mut q = vec![0.0; nv];
    let konst = 0.5 * p.x0.dot(&(p.q[0] * p.x0)) + p.qv[0].dot(&p.x0);
    for k in 0..=n {
        if k >= 1 {
            for i in 0..NX {
                for j in 0..NX {
                    hp[xi(k) + i][xi(k) + j] += p.q[k][(i, j)];
                }
                q[xi(k) + i] += p.qv[k][i];
            }
        }
        if k < n {
            for i in 0..NU {
                for j in 0..NU {
                    hp[ui(k) + i][ui(k) + j] += p.r[k][(i, j)];
                }
                q[ui(k) + i] += p.rv[k][i];
                for j in 0..NX {
                    if k >= 1 {
                        hp[ui(k) + i][xi(k) + j] += p.s[k][(i, j)];
                        hp[xi(k) + j][ui(k) + i] += p.s[k][(i, j)];
                    } else {
                        q[ui(k) + i] += p.s[k][(i, j)] * p.x0[j];
                    }
                }
            }
        }
    }
    // rows: dynamics (equalities), general rows, bounds
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for k in 0..n {
        for i in 0..NX {
            let mut r = vec![(xi(k + 1) + i, 1.0)];
            let mut rhs = p.c[k][i];
            // A is zero outside its leading NA × NA block
            for j in 0..NX {
                let a = if i < NA && j < NA {
                    p.a[k][(i, j)]
                } else {
                    0.0
                };
                if k >= 1 {
                    r.push((xi(k) + j, -a));
                } else {
                    rhs += a * p.x0[j];
                }
            }
            for j in 0..NU {
                r.push((ui(k) + j, -p.b[k][(i, j)]));
            }
            rows.push((r, rhs));
        }
    }
    let neq = rows.len();
    for k in 0..=n {
        for i in p.rows(k) {
            let mut r = Vec::new();
            let mut rhs = p.d[i];
            for j in 0..NX {
                if k >= 1 {
                    r.push((xi(k) + j, p.cx[i][j]));
                } else {
                    rhs -= p.cx[i][j] * p.x0[j];
                }
            }
            if k < n {
                for j in 0..NU {
                    r.push((ui(k) + j, p.cu[i][j]));
                }
            }
            rows.push((r, rhs));
        }
        if k < n {
            for j in 0..NU {
                if p.lb[k][j].is_finite() {
                    rows.push((vec![(ui(k) + j, -1.0)], -p.lb[k][j]));
                }
                if p.ub[k][j].is_finite() {
                    rows.push((vec![(ui(k) + j, 1.0)], p.ub[k][j]));
                }
            }
        }
    }
    let mut pt = vec![vec![0.0; nv]; nv];
    for i in 0..nv {
        for j in i..nv {
            pt[i][j] = hp[i][j];
        }
    }
    let pm = CscMatrix::from(&pt);
    let mut am = vec![vec![0.0; nv]; rows.len()];
    let mut b = Vec::new();
    for (ri, (r, rhs)) in rows.iter().enumerate() {
        for &(c, v) in r {
            am[ri][c] += v;
        }
        b.push(*rhs);
    }
    let am = CscMatrix::from(&am);
    let cones = [
        SupportedConeT::ZeroConeT(neq),
        SupportedConeT::NonnegativeConeT(rows.len() - neq),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-9)
        .tol_gap_rel(1e-9)
        .tol_feas(1e-9)
        .max_iter(200)
        .build()
        .unwrap();
    let mut s = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).unwrap();
    s.solve();
    // Clarabel sometimes stalls short of 1e-9 (InsufficientProgress): no reference then
    if s.solution.status != SolverStatus::Solved {
        return None;
    }
    let x = &s.solution.x;
    let u = (0..n)
        .map(|k| SVector::from_fn(|i, _| x[ui(k) + i]))
        .collect();
    Some((s.solution.obj_val + konst, u))
}

fn tight() -> Settings {
    Settings {
        max_iter: 100,
        tol_feas: 1e-11,
        tol_gap_abs: 1e-11,
        tol_gap_rel: 1e-12,
        ..Settings::default()
    }
}

/// Solves random problems with `NA` propagated states and compares with Clarabel.
fn agrees_with_clarabel<const NA: usize>() {
    let mut compared = 0;
    let mut almost = 0;
    for seed in 0..40 {
        let n = 3 + (seed as usize % 9);
        let p = random_problem::<NA>(seed, n);
        let mut solver = Solver::new(&p, tight());
        let info = solver
            .solve(&p, &vec![SVector::zeros(); n], |_| false)
            .unwrap_or_else(|e| panic!("seed {seed}: {e:?}"));
        // rounding may end a solve at the reduced tolerances near the optimum (see the
        // module documentation); its answer must agree all the same
        assert!(
            matches!(info.status, Status::Solved | Status::AlmostSolved),
            "seed {seed}: {info:?}"
        );
        almost += usize::from(info.status == Status::AlmostSolved);
        let Some((obj, u)) = clarabel_solve(&p) else {
            continue;
        };
        compared += 1;
        let rel = (info.objective - obj).abs() / obj.abs().max(1.0);
        assert!(rel < 1e-7, "seed {seed}: {} vs {obj}", info.objective);
        for (k, (mine, theirs)) in solver.u().iter().zip(&u).take(n).enumerate() {
            let d = (mine - theirs).amax();
            assert!(d < 1e-5, "seed {seed}, u_{k}: {d:e}");
        }
        assert!(
            info.iterations < 40,
            "seed {seed}: {} iterations",
            info.iterations
        );
    }
    assert!(compared >= 30, "Clarabel solved only {compared} of 40");
    assert!(
        almost <= 2,
        "{almost} of 40 solves ended at the reduced tolerances"
    );
}

#[test]
fn random_structured_qps_have_clarabels_optimum() {
    agrees_with_clarabel::<NX>();
}

#[test]
fn random_qps_with_input_set_states_have_clarabels_optimum() {
    // state 2 is set by the inputs alone, as the MPC's previous input and slacks are
    agrees_with_clarabel::<2>();
}

#[test]
fn solves_are_bit_identical() {
    let p = random_problem::<NX>(7, 10);
    let mut a = Solver::new(&p, Settings::default());
    let mut b = Solver::new(&p, Settings::default());
    let u0 = vec![SVector::from_element(0.1); 10];
    let ia = a.solve(&p, &u0, |_| false).unwrap();
    // b solves something else first: no state may leak into the next solve
    b.solve(&random_problem::<NX>(8, 10), &u0, |_| false)
        .unwrap();
    let ib = b.solve(&p, &u0, |_| false).unwrap();
    assert_eq!(ia.objective.to_bits(), ib.objective.to_bits());
    assert_eq!(ia.iterations, ib.iterations);
    for k in 0..10 {
        for j in 0..NU {
            assert_eq!(a.u()[k][j].to_bits(), b.u()[k][j].to_bits());
        }
    }
}

/// Every build of the iteration this CPU runs gives the same bits (see [`Kernel`]).
#[test]
fn the_kernels_give_the_same_bits() {
    let kernels = Kernel::available();
    eprintln!("kernels here: {kernels:?}");
    for seed in 0..6 {
        let p = random_problem::<2>(seed, 12);
        let u0 = vec![SVector::from_element(0.05); 12];
        let mut first: Option<(Info, Vec<SVector<f64, NU>>)> = None;
        for &kernel in &kernels {
            let mut s = Solver::new(&p, Settings::default());
            assert!(s.set_kernel(kernel));
            let info = s.solve(&p, &u0, |_| false).unwrap();
            match &first {
                None => first = Some((info, s.u().to_vec())),
                Some((i0, u)) => {
                    assert_eq!(info.iterations, i0.iterations, "{kernel:?}");
                    assert_eq!(
                        info.objective.to_bits(),
                        i0.objective.to_bits(),
                        "{kernel:?}"
                    );
                    for (a, b) in s.u().iter().zip(u) {
                        for j in 0..NU {
                            assert_eq!(a[j].to_bits(), b[j].to_bits(), "{kernel:?}");
                        }
                    }
                }
            }
        }
    }
}

/// A warm start from the last solve reaches the same optimum as a cold one, in fewer
/// iterations on a slightly changed problem; `forget_warm_start` makes it cold again.
#[test]
fn a_warm_start_reaches_the_cold_optimum() {
    let p = random_problem::<NX>(5, 10);
    let mut q = p.clone();
    for k in 0..10 {
        q.rv[k] *= 1.01;
    }
    let warm = Settings {
        warm_start: true,
        ..tight()
    };
    let u0 = vec![SVector::zeros(); 10];
    let mut w = Solver::new(&p, warm);
    w.solve(&p, &u0, |_| false).unwrap();
    let iw = w.solve(&q, &u0, |_| false).unwrap();
    let mut c = Solver::new(&q, tight());
    let ic = c.solve(&q, &u0, |_| false).unwrap();
    assert_eq!((iw.status, ic.status), (Status::Solved, Status::Solved));
    assert!(iw.iterations < ic.iterations, "{iw:?} vs {ic:?}");
    assert!((iw.objective - ic.objective).abs() < 1e-9 * ic.objective.abs().max(1.0));
    for (a, b) in w.u().iter().zip(c.u()) {
        assert!((a - b).amax() < 1e-6);
    }
    w.forget_warm_start();
    let again = w.solve(&q, &u0, |_| false).unwrap();
    assert_eq!(again.iterations, ic.iterations);
    assert_eq!(again.objective.to_bits(), ic.objective.to_bits());
}

/// A warm start on a problem whose active set has moved (linear terms reversed and
/// tripled) reaches the cold optimum, with and without the restart from the cautious
/// floors; forcing the restart (any first step shorter than 1) changes the path.
#[test]
fn a_poorly_centred_warm_start_restarts_and_reaches_the_cold_optimum() {
    let p = random_problem::<NX>(7, 10);
    let mut q = p.clone();
    for k in 0..10 {
        q.rv[k] *= -3.0;
    }
    let u0 = vec![SVector::zeros(); 10];
    let mut c = Solver::new(&q, tight());
    let ic = c.solve(&q, &u0, |_| false).unwrap();
    let mut runs = Vec::new();
    for restart in [0.0, 1.0] {
        let settings = Settings {
            warm_start: true,
            warm_restart_step: restart,
            ..tight()
        };
        let mut w = Solver::new(&p, settings);
        w.solve(&p, &u0, |_| false).unwrap();
        let iw = w.solve(&q, &u0, |_| false).unwrap();
        assert_eq!(iw.status, Status::Solved, "restart {restart}: {iw:?}");
        assert!((iw.objective - ic.objective).abs() < 1e-9 * ic.objective.abs().max(1.0));
        for (a, b) in w.u().iter().zip(c.u()) {
            assert!((a - b).amax() < 1e-6, "restart {restart}");
        }
        runs.push(iw.iterations);
    }
    assert_ne!(runs[0], runs[1], "the forced restart took the same path");
}

#[test]
fn the_stop_callback_and_the_cap_end_the_solve_where_asked() {
    let p = random_problem::<NX>(3, 8);
    let u0 = vec![SVector::zeros(); 8];
    let mut s = Solver::new(&p, Settings::default());
    let full = s.solve(&p, &u0, |_| false).unwrap();
    assert!(full.iterations > 3);
    let cut = s.solve(&p, &u0, |it| it >= 3).unwrap();
    assert_eq!((cut.status, cut.iterations), (Status::Stopped, 3));
    // the same cut twice: the same iterate
    let u_cut: Vec<_> = s.u().to_vec();
    s.solve(&p, &u0, |it| it >= 3).unwrap();
    assert_eq!(u_cut, s.u());
    s.settings_mut().max_iter = 2;
    let capped = s.solve(&p, &u0, |_| false).unwrap();
    assert_eq!(
        (capped.status, capped.iterations),
        (Status::MaxIterations, 2)
    );
    assert!(s.u().iter().all(|u| u.iter().all(|v| v.is_finite())));
}

#[test]
fn bad_data_is_a_typed_error() {
    let n = 5;
    let base = random_problem::<NX>(11, n);
    let u0 = vec![SVector::zeros(); n];
    let mut s = Solver::new(&base, Settings::default());

    let mut p = base.clone();
    p.a[2][(1, 0)] = f64::NAN;
    assert_eq!(
        s.solve(&p, &u0, |_| false),
        Err(SolveError::NonFinite {
            what: "A",
            stage: 2
        })
    );
    let mut p = base.clone();
    p.d[3] = f64::INFINITY;
    assert!(matches!(
        s.solve(&p, &u0, |_| false),
        Err(SolveError::NonFinite {
            what: "row bound",
            ..
        })
    ));
    let mut p = base.clone();
    p.lb[1][0] = 1.0;
    p.ub[1][0] = 0.5;
    assert!(matches!(
        s.solve(&p, &u0, |_| false),
        Err(SolveError::InfeasibleBound {
            stage: 1,
            index: 0,
            ..
        })
    ));
    let mut p = base.clone();
    p.lb[0][1] = f64::NAN;
    assert!(matches!(
        s.solve(&p, &u0, |_| false),
        Err(SolveError::InfeasibleBound {
            stage: 0,
            index: 1,
            ..
        })
    ));
    // an indefinite input weight makes a stage block singular
    let mut p = base.clone();
    p.r[4] = -SMatrix::identity() * 50.0;
    p.b[4] = SMatrix::zeros();
    assert!(matches!(
        s.solve(&p, &u0, |_| false),
        Err(SolveError::Singular(Singular { stage: 4 }))
    ));
    // the solver is still fine afterwards
    let ok = s.solve(&base, &u0, |_| false).unwrap();
    assert_eq!(ok.status, Status::Solved);
}

/// Iterative refinement (`refine_steps`) reaches tolerances that rounding keeps the
/// reduced solve from: at 1e-13 the unrefined iteration ended 11 of these 40 solves
/// at the reduced tolerances (dual residual up to 1.7e-11), the refined one none
/// (at most 1.4e-14); where both end `Solved` they agree.
#[test]
fn refinement_reaches_tolerances_the_reduced_solve_does_not() {
    let tol = 1e-13;
    let (mut plain_solved, mut refined_solved) = (0, 0);
    for seed in 0..40 {
        let n = 3 + (seed as usize % 9);
        let p = random_problem::<NX>(seed, n);
        let solve = |refine_steps| {
            let s = Settings {
                tol_feas: tol,
                tol_gap_abs: tol,
                tol_gap_rel: tol,
                refine_steps,
                ..tight()
            };
            let mut solver = Solver::new(&p, s);
            let info = solver
                .solve(&p, &vec![SVector::zeros(); n], |_| false)
                .unwrap_or_else(|e| panic!("seed {seed}, {refine_steps} steps: {e:?}"));
            (info, solver.u().to_vec())
        };
        let (plain, u_plain) = solve(0);
        let (refined, u_refined) = solve(3);
        assert_eq!(refined.status, Status::Solved, "seed {seed}: {refined:?}");
        assert!(refined.dual_residual <= 1e-13, "seed {seed}: {refined:?}");
        refined_solved += 1;
        if plain.status == Status::Solved {
            plain_solved += 1;
            for (a, b) in u_plain.iter().zip(&u_refined) {
                assert!((a - b).amax() < 1e-8, "seed {seed}: {a} vs {b}");
            }
        }
    }
    eprintln!("Solved at {tol:e}: {plain_solved} unrefined, {refined_solved} refined of 40");
    assert!(
        plain_solved < refined_solved,
        "the refinement changed nothing"
    );
}
