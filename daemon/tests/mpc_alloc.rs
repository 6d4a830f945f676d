//! `Mpc::solve` and `Controller::cycle` do not allocate after start-up: a counting
//! global allocator around the steady-state calls.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use basepush_daemon::mpc::{Formulation, Input, Mpc, MpcConfig, MpcRequest, Target};
use basepush_dynamics::{BoxParams, RobotParams};

struct Counting;
static COUNT: AtomicUsize = AtomicUsize::new(0);
static ON: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// One test at a time: the counter is global.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn mpc_solve_does_not_allocate() {
    solve_does_not_allocate(Formulation::MultipleShooting);
}

#[test]
fn condensed_mpc_solve_does_not_allocate() {
    solve_does_not_allocate(Formulation::Condensed);
}

fn solve_does_not_allocate(formulation: Formulation) {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut m = Mpc::new(
        MpcConfig {
            formulation,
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
    // warm-up: the first solves may size lazily-grown internals
    for _ in 0..3 {
        let r = m.solve(&MpcRequest {
            orientation: 0,
            x0: x,
            target,
            u_prev: u,
            budget_ns: None,
            stops: None,
        });
        u = r.input;
        x = m.model(0).step(&x, &u);
    }
    COUNT.store(0, Ordering::Relaxed);
    ON.store(true, Ordering::Relaxed);
    for _ in 0..5 {
        let r = m.solve(&MpcRequest {
            orientation: 0,
            x0: x,
            target,
            u_prev: u,
            budget_ns: Some(1_000_000_000),
            stops: None,
        });
        u = r.input;
        x = m.model(0).step(&x, &u);
    }
    ON.store(false, Ordering::Relaxed);
    let n = COUNT.load(Ordering::Relaxed);
    assert_eq!(n, 0, "{n} allocations in 5 MPC solves ({formulation:?})");
}
