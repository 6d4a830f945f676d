//! JSON forms of every basepush payload, and the list of services a recording holds.

use basepush_ipc_types::{
    BridgeHeartbeat, ControllerStatus, LatencyStats, LockstepTick, ObjectState, Plan, Pose2,
    PushGoal, RobotState, ServiceNames, SimTruth, Twist2, WheelCommand,
};

use crate::codec::JsonField;
use crate::json_struct;

json_struct!(Pose2, "basepush::Pose2", { x, y, theta });
json_struct!(Twist2, "basepush::Twist2", { vx, vy, omega });
json_struct!(LatencyStats, "basepush::LatencyStats", { p50_ns, p99_ns, max_ns });
json_struct!(RobotState, "basepush::RobotState", {
    stamp_ns, seq, pose, v, omega, wheel_left, wheel_right, source, reserved
});
json_struct!(ObjectState, "basepush::ObjectState", {
    stamp_ns, seq, pose, twist, valid, source
});
json_struct!(PushGoal, "basepush::PushGoal", {
    stamp_ns, seq, id, pose, pos_tolerance, yaw_tolerance
});
json_struct!(WheelCommand, "basepush::WheelCommand", {
    stamp_ns, seq, left, right, mode, reserved
});
json_struct!(ControllerStatus, "basepush::ControllerStatus", {
    stamp_ns, seq, cycle, goal_id, cancelled_goal_id, task_state, contact_state, safe_stop_reason,
    qp_iterations, last_solve_ns, deadline_misses, rejected_inputs, rejected_robot,
    rejected_object, rejected_goal, rejected_marked_invalid, rejected_stamp, rejected_seq,
    rejected_content, contact_losses, receive_errors, hal_errors, clamped_commands, cost,
    distance_to_goal, yaw_error, lateness, compute, solve
});
json_struct!(Plan, "basepush::Plan", {
    stamp_ns, seq, node_dt_ns, len, reserved, robot, object
});
json_struct!(SimTruth, "basepush::SimTruth", {
    stamp_ns, seq, robot, v, omega, object, object_twist, push_force, in_contact, reserved
});
json_struct!(LockstepTick, "basepush::LockstepTick", {
    stamp_ns, seq, period_ns, last, reserved
});
json_struct!(BridgeHeartbeat, "basepush::BridgeHeartbeat", {
    stamp_ns, seq, ros_link_up, commanding, ros_connects, commands_received,
    commands_rejected, commands_clamped, twists_published, stale_stops,
    odometry_received, odometry_rejected, last_odometry_ns, last_v, last_omega
});

/// A message type that has a channel of its own in a recording.
pub trait Payload: JsonField {
    /// The schema name in the file; for iceoryx2 payloads it is their `type_name`.
    const SCHEMA_NAME: &'static str;
    /// The producer's stamp, written as the MCAP `publish_time`.
    fn stamp_ns(&self) -> u64;
}

macro_rules! payload {
    ($ty:ty, $name:expr) => {
        impl Payload for $ty {
            const SCHEMA_NAME: &'static str = $name;
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
        }
    };
}

payload!(RobotState, "basepush::RobotState");
payload!(ObjectState, "basepush::ObjectState");
payload!(PushGoal, "basepush::PushGoal");
payload!(WheelCommand, "basepush::WheelCommand");
payload!(ControllerStatus, "basepush::ControllerStatus");
payload!(Plan, "basepush::Plan");
payload!(SimTruth, "basepush::SimTruth");
payload!(LockstepTick, "basepush::LockstepTick");
payload!(BridgeHeartbeat, "basepush::BridgeHeartbeat");

/// The payload type a service carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadKind {
    /// [`RobotState`].
    RobotState,
    /// [`ObjectState`].
    ObjectState,
    /// [`PushGoal`].
    PushGoal,
    /// [`WheelCommand`].
    WheelCommand,
    /// [`ControllerStatus`].
    ControllerStatus,
    /// [`Plan`].
    Plan,
    /// [`SimTruth`].
    SimTruth,
    /// [`LockstepTick`].
    LockstepTick,
    /// [`BridgeHeartbeat`].
    BridgeHeartbeat,
}

impl PayloadKind {
    /// The schema name of the payload type.
    pub fn schema_name(self) -> &'static str {
        match self {
            PayloadKind::RobotState => RobotState::SCHEMA_NAME,
            PayloadKind::ObjectState => ObjectState::SCHEMA_NAME,
            PayloadKind::PushGoal => PushGoal::SCHEMA_NAME,
            PayloadKind::WheelCommand => WheelCommand::SCHEMA_NAME,
            PayloadKind::ControllerStatus => ControllerStatus::SCHEMA_NAME,
            PayloadKind::Plan => Plan::SCHEMA_NAME,
            PayloadKind::SimTruth => SimTruth::SCHEMA_NAME,
            PayloadKind::LockstepTick => LockstepTick::SCHEMA_NAME,
            PayloadKind::BridgeHeartbeat => BridgeHeartbeat::SCHEMA_NAME,
        }
    }
}

/// One iceoryx2 service a recording holds: its name (also the MCAP topic) and type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceSpec {
    /// The service name, e.g. `basepush/robot_state`.
    pub name: String,
    /// Its payload type.
    pub kind: PayloadKind,
}

/// Every basepush service under `names`' prefix that carries a payload with a schema,
/// in a fixed order (the recorder polls them in this order).
pub fn all_services(names: &ServiceNames) -> Vec<ServiceSpec> {
    use PayloadKind as K;
    [
        (names.robot_state(), K::RobotState),
        (names.robot_odometry(), K::RobotState),
        (names.object_state(), K::ObjectState),
        (names.push_goal(), K::PushGoal),
        (names.sim_wheel_command(), K::WheelCommand),
        (names.tiago_wheel_command(), K::WheelCommand),
        (names.controller_status(), K::ControllerStatus),
        (names.plan(), K::Plan),
        (names.sim_truth(), K::SimTruth),
        (names.sim_tick(), K::LockstepTick),
        (names.tiago_heartbeat(), K::BridgeHeartbeat),
    ]
    .into_iter()
    .map(|(name, kind)| ServiceSpec { name, kind })
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round<T: JsonField>(x: &T) -> T {
        let bytes = serde_json::to_vec(&x.to_json()).unwrap();
        T::from_json(&serde_json::from_slice(&bytes).unwrap()).unwrap()
    }

    #[test]
    fn payloads_round_trip() {
        let mut plan = Plan {
            stamp_ns: 5,
            seq: 6,
            node_dt_ns: 100_000_000,
            len: 2,
            ..Plan::default()
        };
        plan.robot[1] = Pose2::new(0.5, -0.25, 1e-17);
        plan.object[63] = Pose2::new(f64::NAN, -0.0, 3.0);
        let back = round(&plan);
        assert_eq!(back.robot, plan.robot);
        assert!(back.object[63].x.is_nan() && back.object[63].y.to_bits() == (-0.0f64).to_bits());

        let status = ControllerStatus {
            stamp_ns: u64::MAX,
            distance_to_goal: f64::NAN,
            lateness: LatencyStats {
                p50_ns: 1,
                p99_ns: 2,
                max_ns: 3,
            },
            ..ControllerStatus::default()
        };
        let back = round(&status);
        assert_eq!(back.stamp_ns, u64::MAX);
        assert_eq!(back.lateness, status.lateness);
        assert!(back.distance_to_goal.is_nan());

        let truth = SimTruth {
            push_force: 3.25,
            in_contact: 1,
            ..SimTruth::default()
        };
        assert_eq!(round(&truth), truth);
    }

    #[test]
    fn decode_errors_name_the_field() {
        let mut v = RobotState::default().to_json();
        v["pose"]["theta"] = serde_json::json!(true);
        let e = RobotState::from_json(&v).unwrap_err();
        assert_eq!(e.path, "pose.theta");
        v.as_object_mut().unwrap().remove("seq");
        v["pose"]["theta"] = serde_json::json!(0.0);
        assert_eq!(RobotState::from_json(&v).unwrap_err().path, "seq");
    }

    #[test]
    fn schemas_list_every_field() {
        let s = ControllerStatus::schema();
        let props = s["properties"].as_object().unwrap();
        assert_eq!(props.len(), 29);
        assert_eq!(
            s["properties"]["lateness"]["properties"]["p99_ns"]["type"],
            "integer"
        );
        assert_eq!(Plan::schema()["properties"]["robot"]["maxItems"], 64);
    }

    #[test]
    fn services_are_unique() {
        let list = all_services(&ServiceNames::new("p"));
        let mut names: Vec<_> = list.iter().map(|s| s.name.clone()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), list.len());
    }
}
