//! `World::step` must not allocate: the simulator calls it in its real-time loop.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use basepush_dynamics::{FrictionLaw, FrictionModel, Integrator, World, WorldConfig};

/// Counts the allocations of the current thread (the test harness's other threads
/// may allocate at any time).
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
fn world_step_does_not_allocate() {
    for model in [
        FrictionModel::Corners,
        FrictionModel::Patch { resolution: 16 },
        FrictionModel::Patch { resolution: 7 },
    ] {
        for law in [FrictionLaw::Isotropic, FrictionLaw::Componentwise] {
            for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
                let mut c = WorldConfig::paper_default();
                c.friction.model = model;
                c.friction.law = law;
                c.integrator = integrator;
                c.robot.a_max = 20.0;
                let mut w = World::new(c, [-0.7, 0.1, 0.0], [0.0; 3]).unwrap();
                let before = allocations();
                // approach, close, push and turn, brake (the contact opens), slide
                w.set_body_command(0.4, 0.3);
                for _ in 0..800 {
                    w.step();
                }
                let pushed = w.state().in_contact;
                w.set_wheel_command(-1.0, -1.0);
                for _ in 0..400 {
                    w.step();
                }
                let s = w.state();
                let after = allocations();
                assert!(pushed && !s.in_contact, "{model:?} {law:?}: {s:?}");
                assert_eq!(
                    after - before,
                    0,
                    "{model:?} {law:?} {integrator:?} allocated"
                );
            }
        }
    }
    // the counter works: a Vec allocates
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(allocations() - before, 1);
    drop(v);
}
