/* Prints the layout of basepush.h's structs, one line each:
 *   <Payload> size <bytes> align <bytes>
 *   <Payload> field <dotted.name> <offset> <size>
 *   code <Enum> <Variant> <value>
 * tests/tests/perception_c.rs compiles it with `cc` and compares every line against
 * the Rust definitions (basepush_ipc_types::layout). */
#include <stddef.h>
#include <stdio.h>
#include <stdalign.h>
#include "basepush.h"

#define TYPE(name, T) printf("%s size %zu align %zu\n", name, sizeof(T), alignof(T))
#define CODE(e, v, c) printf("code %s %s %d\n", e, v, (int)(c))
#define FIELD(name, T, f) printf("%s field %s %zu %zu\n", name, #f, offsetof(T, f), sizeof(((T *)0)->f))

int main(void) {
    TYPE("ObjectState", bp_object_state);
    FIELD("ObjectState", bp_object_state, stamp_ns);
    FIELD("ObjectState", bp_object_state, seq);
    FIELD("ObjectState", bp_object_state, pose.x);
    FIELD("ObjectState", bp_object_state, pose.y);
    FIELD("ObjectState", bp_object_state, pose.theta);
    FIELD("ObjectState", bp_object_state, twist.vx);
    FIELD("ObjectState", bp_object_state, twist.vy);
    FIELD("ObjectState", bp_object_state, twist.omega);
    FIELD("ObjectState", bp_object_state, valid);
    FIELD("ObjectState", bp_object_state, source);

    TYPE("RobotState", bp_robot_state);
    FIELD("RobotState", bp_robot_state, stamp_ns);
    FIELD("RobotState", bp_robot_state, seq);
    FIELD("RobotState", bp_robot_state, pose.x);
    FIELD("RobotState", bp_robot_state, pose.y);
    FIELD("RobotState", bp_robot_state, pose.theta);
    FIELD("RobotState", bp_robot_state, v);
    FIELD("RobotState", bp_robot_state, omega);
    FIELD("RobotState", bp_robot_state, wheel_left);
    FIELD("RobotState", bp_robot_state, wheel_right);
    FIELD("RobotState", bp_robot_state, source);
    FIELD("RobotState", bp_robot_state, reserved);

    TYPE("ControllerStatus", bp_controller_status);
    FIELD("ControllerStatus", bp_controller_status, stamp_ns);
    FIELD("ControllerStatus", bp_controller_status, seq);
    FIELD("ControllerStatus", bp_controller_status, cycle);
    FIELD("ControllerStatus", bp_controller_status, goal_id);
    FIELD("ControllerStatus", bp_controller_status, cancelled_goal_id);
    FIELD("ControllerStatus", bp_controller_status, task_state);
    FIELD("ControllerStatus", bp_controller_status, contact_state);
    FIELD("ControllerStatus", bp_controller_status, safe_stop_reason);
    FIELD("ControllerStatus", bp_controller_status, qp_iterations);
    FIELD("ControllerStatus", bp_controller_status, last_solve_ns);
    FIELD("ControllerStatus", bp_controller_status, deadline_misses);
    FIELD("ControllerStatus", bp_controller_status, rejected_inputs);
    FIELD("ControllerStatus", bp_controller_status, rejected_robot);
    FIELD("ControllerStatus", bp_controller_status, rejected_object);
    FIELD("ControllerStatus", bp_controller_status, rejected_goal);
    FIELD("ControllerStatus", bp_controller_status, rejected_marked_invalid);
    FIELD("ControllerStatus", bp_controller_status, rejected_stamp);
    FIELD("ControllerStatus", bp_controller_status, rejected_seq);
    FIELD("ControllerStatus", bp_controller_status, rejected_content);
    FIELD("ControllerStatus", bp_controller_status, contact_losses);
    FIELD("ControllerStatus", bp_controller_status, receive_errors);
    FIELD("ControllerStatus", bp_controller_status, hal_errors);
    FIELD("ControllerStatus", bp_controller_status, clamped_commands);
    FIELD("ControllerStatus", bp_controller_status, cost);
    FIELD("ControllerStatus", bp_controller_status, distance_to_goal);
    FIELD("ControllerStatus", bp_controller_status, yaw_error);
    FIELD("ControllerStatus", bp_controller_status, lateness.p50_ns);
    FIELD("ControllerStatus", bp_controller_status, lateness.p99_ns);
    FIELD("ControllerStatus", bp_controller_status, lateness.max_ns);
    FIELD("ControllerStatus", bp_controller_status, compute.p50_ns);
    FIELD("ControllerStatus", bp_controller_status, compute.p99_ns);
    FIELD("ControllerStatus", bp_controller_status, compute.max_ns);
    FIELD("ControllerStatus", bp_controller_status, solve.p50_ns);
    FIELD("ControllerStatus", bp_controller_status, solve.p99_ns);
    FIELD("ControllerStatus", bp_controller_status, solve.max_ns);

    TYPE("SimTruth", bp_sim_truth);
    FIELD("SimTruth", bp_sim_truth, stamp_ns);
    FIELD("SimTruth", bp_sim_truth, seq);
    FIELD("SimTruth", bp_sim_truth, robot.x);
    FIELD("SimTruth", bp_sim_truth, robot.y);
    FIELD("SimTruth", bp_sim_truth, robot.theta);
    FIELD("SimTruth", bp_sim_truth, v);
    FIELD("SimTruth", bp_sim_truth, omega);
    FIELD("SimTruth", bp_sim_truth, object.x);
    FIELD("SimTruth", bp_sim_truth, object.y);
    FIELD("SimTruth", bp_sim_truth, object.theta);
    FIELD("SimTruth", bp_sim_truth, object_twist.vx);
    FIELD("SimTruth", bp_sim_truth, object_twist.vy);
    FIELD("SimTruth", bp_sim_truth, object_twist.omega);
    FIELD("SimTruth", bp_sim_truth, push_force);
    FIELD("SimTruth", bp_sim_truth, in_contact);
    FIELD("SimTruth", bp_sim_truth, reserved);

    CODE("RobotSource", "MotionCapture", BP_ROBOT_MOTION_CAPTURE);
    CODE("RobotSource", "Odometry", BP_ROBOT_ODOMETRY);
    CODE("RobotSource", "GroundTruth", BP_ROBOT_GROUND_TRUTH);
    CODE("ObjectSource", "MotionCapture", BP_OBJECT_MOTION_CAPTURE);
    CODE("ObjectSource", "Vision", BP_OBJECT_VISION);
    CODE("ObjectSource", "GroundTruth", BP_OBJECT_GROUND_TRUTH);
    CODE("TaskState", "Idle", BP_TASK_IDLE);
    CODE("TaskState", "Approach", BP_TASK_APPROACH);
    CODE("TaskState", "Engage", BP_TASK_ENGAGE);
    CODE("TaskState", "Push", BP_TASK_PUSH);
    CODE("TaskState", "Done", BP_TASK_DONE);
    CODE("TaskState", "SafeStop", BP_TASK_SAFE_STOP);
    CODE("TaskState", "Failed", BP_TASK_FAILED);
    CODE("ContactState", "Unknown", BP_CONTACT_UNKNOWN);
    CODE("ContactState", "Open", BP_CONTACT_OPEN);
    CODE("ContactState", "Closed", BP_CONTACT_CLOSED);
    CODE("SafeStopReason", "None", BP_STOP_NONE);
    CODE("SafeStopReason", "StaleRobotState", BP_STOP_STALE_ROBOT_STATE);
    CODE("SafeStopReason", "StaleObjectState", BP_STOP_STALE_OBJECT_STATE);
    CODE("SafeStopReason", "BadInput", BP_STOP_BAD_INPUT);
    CODE("SafeStopReason", "HalFault", BP_STOP_HAL_FAULT);
    CODE("SafeStopReason", "SolverFailure", BP_STOP_SOLVER_FAILURE);
    CODE("SafeStopReason", "Shutdown", BP_STOP_SHUTDOWN);
    CODE("SafeStopReason", "GaveUp", BP_STOP_GAVE_UP);
    return 0;
}
