//! The prediction model's per-cycle methods must not allocate: the MPC calls them in
//! the real-time loop.

use basepush_dynamics::prediction::{
    Input, Linearisation, PredictionConfig, PredictionModel, Scheme, idx,
};

#[test]
fn per_cycle_methods_do_not_allocate() {
    for scheme in [Scheme::Sdirk2, Scheme::ImplicitEuler, Scheme::Rk4] {
        let mut c = PredictionConfig::paper_default();
        c.scheme = scheme;
        c.substeps = 3;
        let m = PredictionModel::new(c).expect("valid config");
        let mut x = m.pushing_state([0.2, 0.1, 0.3], 0.4, 0.2, 0.1, 0.05);
        x[idx::WO] += 0.1;
        let u = Input::new(0.1, -0.2);
        let mut lin = Linearisation::default();
        let mut lam = [0.0; 8];
        let info = allocation_counter::measure(|| {
            let mut s = x;
            for _ in 0..5 {
                s = m.step(&s, &u);
                let (_, a, b) = m.step_with_jacobians(&s, &u);
                m.linearise(&s, &u, &mut lin);
                m.push_forces(&s, &u, &mut lam);
                let _ = m.derivative(&s, &u);
                let _ = m.project(&s);
                std::hint::black_box((&a, &b, &lin, &lam));
            }
        });
        assert_eq!(
            info.count_total, 0,
            "{scheme:?}: {} allocations",
            info.count_total
        );
        // the counter does count: a heap allocation is seen
        let seen = allocation_counter::measure(|| {
            std::hint::black_box(vec![1u8; 16]);
        });
        assert_eq!(seen.count_total, 1);
    }
}
