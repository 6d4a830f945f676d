//! The prediction model's per-cycle methods must not allocate: the MPC calls them in
//! the real-time loop.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use basepush_dynamics::prediction::{
    Input, Linearisation, PredictionConfig, PredictionModel, Scheme, idx,
};

/// Counts the allocations of the current thread (the harness's other threads may
/// allocate at any time).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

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
        // the counter is allocated lazily by the first use; touch it before measuring
        let before = allocations();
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
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{scheme:?}: {} allocations",
            after - before
        );
        // the counter does count: a heap allocation is seen
        let v = std::hint::black_box(vec![1u8; 16]);
        assert!(allocations() > after, "{}", v.len());
    }
}
