//! `SimCore::submit` and `SimCore::step` allocate nothing after construction: the
//! in-process episode runs them inside the controller's loop. One test per binary,
//! because the counting allocator is global.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use basepush_dynamics::RobotParams;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::{CommandMode, WheelCommand};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
fn ticks_do_not_allocate() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/scenarios/tiago-box.toml"
    );
    let scenario = Scenario::load(path).unwrap();
    let mut sim = SimCore::new(&scenario, SimOptions::lockstep(9, 100_000_000)).unwrap();
    let robot = RobotParams::pmb2();
    let command = |k: u64| {
        let (left, right) = robot.wheels_from_body((0.04 * (k + 1) as f64).min(0.3), 0.05);
        WheelCommand {
            stamp_ns: k * 100_000_000,
            seq: k,
            left,
            right,
            mode: CommandMode::Drive.code(),
            reserved: 0,
        }
    };
    for k in 0..5 {
        sim.tick(Some(&command(k)));
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut samples = 0;
    for k in 5..60 {
        let mut c = command(k);
        if k % 7 == 0 {
            c.left = f64::NAN; // rejected: the rejection path must not allocate either
        }
        let out = sim.tick(if k % 11 == 0 { None } else { Some(&c) });
        samples += out.robot_mocap.len() + out.odometry.len() + out.object_mocap.len();
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(samples > 1_000, "{samples}");
    assert!(sim.counters().commands.rejected > 0);
    assert_eq!(after - before, 0, "SimCore allocated while ticking");
}
