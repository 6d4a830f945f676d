//! `SimCore::submit` and `SimCore::step` allocate nothing after construction: the
//! in-process episode runs them inside the controller's loop (allocations counted on
//! the test's own thread).

use basepush_dynamics::RobotParams;
use basepush_dynamics::scenario::Scenario;
use basepush_hal::sim::{SimCore, SimOptions};
use basepush_ipc_types::{CommandMode, WheelCommand};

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
    let mut samples = 0;
    let info = allocation_counter::measure(|| {
        for k in 5..60 {
            let mut c = command(k);
            if k % 7 == 0 {
                c.left = f64::NAN; // rejected: the rejection path must not allocate either
            }
            let out = sim.tick(if k % 11 == 0 { None } else { Some(&c) });
            samples += out.robot_mocap.len() + out.odometry.len() + out.object_mocap.len();
        }
    });
    assert!(samples > 1_000, "{samples}");
    assert!(sim.counters().commands.rejected > 0);
    assert_eq!(info.count_total, 0, "SimCore allocated while ticking");
}
