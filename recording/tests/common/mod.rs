//! A synthetic push run with every channel, for the tests.

#![allow(dead_code)]

use basepush_ipc_types::{
    ControllerStatus, LockstepTick, ObjectState, Plan, Pose2, PushGoal, RobotState, SimTruth,
    Twist2, WheelCommand,
};
use basepush_recording::{
    CycleRecord, InputRecord, OutputRecord, RecordingWriter, RunInfo, cycle_topic, run_info_topic,
};

pub const PREFIX: &str = "t";
pub const PERIOD_NS: u64 = 100_000_000;

/// Box centre at time `t`: along a gentle arc.
pub fn box_pose(t: f64) -> Pose2 {
    Pose2::new(0.15 * t, 0.02 * t * t, 0.04 * t)
}

/// The robot right behind the box's −x face.
pub fn robot_pose(t: f64) -> Pose2 {
    let b = box_pose(t);
    let d = 0.27 + 0.565 / 2.0;
    Pose2::new(
        b.x - d * b.theta.cos(),
        b.y - d * b.theta.sin(),
        b.theta + 0.05,
    )
}

/// What one cycle of the synthetic run publishes, in publish order.
pub struct CycleMessages {
    pub log_ns: u64,
    pub tick: LockstepTick,
    pub truth: SimTruth,
    pub robot: RobotState,
    pub object: ObjectState,
    pub command: WheelCommand,
    pub status: ControllerStatus,
    pub plan: Plan,
    pub cycle: CycleRecord,
}

pub fn goal() -> PushGoal {
    PushGoal {
        stamp_ns: 1,
        seq: 0,
        id: 7,
        pose: Pose2::new(2.0, 0.5, 0.3),
        pos_tolerance: 0.05,
        yaw_tolerance: 0.1,
    }
}

pub fn cycle_messages(k: u64) -> CycleMessages {
    let t = k as f64 * 0.1;
    let stamp = k * PERIOD_NS;
    let log_ns = 1_000_000_000 + stamp + 1234;
    let robot = RobotState {
        stamp_ns: stamp,
        seq: k,
        pose: robot_pose(t),
        v: 0.15,
        omega: 0.04,
        wheel_left: 1.4,
        wheel_right: 1.6,
        source: 1,
        reserved: 0,
    };
    let object = ObjectState {
        stamp_ns: stamp,
        seq: k,
        pose: box_pose(t),
        twist: Twist2 {
            vx: 0.15,
            vy: 0.04 * t,
            omega: 0.04,
        },
        valid: 1,
        source: 1,
    };
    let mut plan = Plan {
        stamp_ns: stamp,
        seq: k,
        node_dt_ns: PERIOD_NS,
        len: 20,
        ..Plan::default()
    };
    for i in 0..20 {
        let tp = t + 0.1 * i as f64;
        plan.robot[i] = robot_pose(tp);
        plan.object[i] = box_pose(tp);
    }
    let status = ControllerStatus {
        stamp_ns: stamp,
        seq: k,
        cycle: k,
        goal_id: 7,
        task_state: 3,
        contact_state: if k < 3 { 1 } else { 2 },
        last_solve_ns: 400_000 + 10_000 * (k % 7),
        cost: 1.0 / (1.0 + t),
        distance_to_goal: 2.0 - 0.15 * t,
        yaw_error: 0.3 - 0.04 * t,
        ..ControllerStatus::default()
    };
    let output = OutputRecord {
        v: 0.15,
        omega: 0.04,
        mode: 0,
        task: 3,
        contact: status.contact_state,
        safe_stop_reason: 0,
        solve_ns: status.last_solve_ns,
        qp_iterations: 14,
        cost: status.cost,
        mpc_ok: true,
        qps_started: 2,
        qp_cut: false,
        qp_cut_at: 0,
        distance_to_goal: status.distance_to_goal,
        yaw_error: status.yaw_error,
        contact_losses: 0,
        approach_touches: 0,
        plan,
    };
    let command = WheelCommand {
        stamp_ns: stamp,
        seq: k,
        left: 1.4,
        right: 1.6,
        mode: 0,
        reserved: 0,
    };
    CycleMessages {
        log_ns,
        tick: LockstepTick {
            stamp_ns: stamp,
            seq: k,
            period_ns: PERIOD_NS,
            last: 0,
            reserved: 0,
        },
        truth: SimTruth {
            stamp_ns: stamp,
            seq: k,
            robot: robot.pose,
            v: 0.15,
            omega: 0.04,
            object: object.pose,
            object_twist: object.twist,
            push_force: if k < 3 {
                0.0
            } else {
                2.5 + 0.1 * (t * 3.0).sin()
            },
            in_contact: u32::from(k >= 3),
            reserved: 0,
        },
        robot,
        object,
        command,
        status,
        plan,
        cycle: CycleRecord {
            cycle: k,
            wake_ns: log_ns - 1000,
            read_ns: log_ns - 900,
            command_ns: log_ns - 100,
            input: InputRecord {
                now_ns: stamp,
                robot: Some(robot),
                object: Some(object),
                goal: Some(goal()),
                solve_budget_ns: None,
                ..InputRecord::default()
            },
            output,
            command,
        },
    }
}

pub fn run_info() -> RunInfo {
    RunInfo {
        stamp_ns: 0,
        version: "0.1.0".into(),
        git_revision: String::new(),
        config_toml: "[control]\nperiod_ms = 100\n".into(),
        clock: "lockstep".into(),
        period_ns: PERIOD_NS,
    }
}

/// Writes `cycles` cycles of the synthetic run to `w`, flushing every `flush_every`
/// cycles (0: never).
pub fn write_run(w: &mut RecordingWriter, cycles: u64, flush_every: u64) {
    let names = basepush_ipc_types::ServiceNames::new(PREFIX);
    w.write_to(&run_info_topic(PREFIX), 1_000_000_000, &run_info())
        .unwrap();
    w.write_to(&names.push_goal(), 1_000_000_001, &goal())
        .unwrap();
    for k in 0..cycles {
        let m = cycle_messages(k);
        w.write_to(&names.sim_tick(), m.log_ns, &m.tick).unwrap();
        w.write_to(&names.sim_truth(), m.log_ns, &m.truth).unwrap();
        w.write_to(&names.robot_state(), m.log_ns, &m.robot)
            .unwrap();
        w.write_to(&names.object_state(), m.log_ns, &m.object)
            .unwrap();
        w.write_to(&names.sim_wheel_command(), m.log_ns + 10, &m.command)
            .unwrap();
        w.write_to(&names.controller_status(), m.log_ns + 20, &m.status)
            .unwrap();
        w.write_to(&names.plan(), m.log_ns + 20, &m.plan).unwrap();
        w.write_to(&cycle_topic(PREFIX), m.log_ns + 30, &m.cycle)
            .unwrap();
        if flush_every > 0 && (k + 1) % flush_every == 0 {
            w.flush().unwrap();
        }
    }
}

/// Messages per cycle in [`write_run`], and the messages written before the first.
pub const PER_CYCLE: usize = 8;
pub const HEADER_MESSAGES: usize = 2;
