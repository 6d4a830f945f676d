/*
 * basepush C API: feed basepushd from C or C++ perception over iceoryx2.
 *
 * Link with -lbasepush_capi (target/<profile>/libbasepush_capi.so, built by
 * `cargo build -p basepush-capi`). The structs below mirror the Rust payloads of
 * ipc_types/src/payloads.rs byte for byte; a test (tests/tests/perception_c.rs)
 * compiles a program that prints their sizes and offsets and compares them against
 * the Rust definitions.
 *
 * Units and frames: world frame, metres, radians (counter-clockwise), m/s, rad/s.
 * Stamps: nanoseconds on CLOCK_MONOTONIC of the daemon's host (bp_monotonic_ns()), or
 * the simulator's clock in lockstep (the stamp of its truth). See docs/perception.md.
 *
 * Every function returns a bp_status; none crashes on a bad argument (NULL pointers,
 * an invalid prefix, a closed handle is the caller's duty: pass each handle to
 * bp_close exactly once). A handle is used from one thread at a time.
 */
#ifndef BASEPUSH_H
#define BASEPUSH_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes. */
typedef enum bp_status {
    BP_OK = 0,
    /* A required pointer argument was NULL. */
    BP_ERR_NULL = 1,
    /* The prefix (or node name) is not valid UTF-8, empty, or not a valid iceoryx2 name. */
    BP_ERR_NAME = 2,
    /* iceoryx2 could not create the node, service or port (see the message on stderr). */
    BP_ERR_IPC = 3,
    /* Publishing failed. */
    BP_ERR_SEND = 4,
    /* bp_check_*: the sample would be rejected by the daemon's content checks. */
    BP_ERR_INVALID = 5,
    /* bp_read_*: nothing new since the last read. */
    BP_NO_DATA = 6,
    /* An internal error was caught at the API boundary (a bug: please report it). */
    BP_ERR_INTERNAL = 7
} bp_status;

/* Source codes (ipc_types/src/codes.rs). */
enum { BP_ROBOT_MOTION_CAPTURE = 1, BP_ROBOT_ODOMETRY = 2, BP_ROBOT_GROUND_TRUTH = 3 };
enum { BP_OBJECT_MOTION_CAPTURE = 1, BP_OBJECT_VISION = 2, BP_OBJECT_GROUND_TRUTH = 3 };
enum {
    BP_TASK_IDLE = 0, BP_TASK_APPROACH = 1, BP_TASK_ENGAGE = 2, BP_TASK_PUSH = 3,
    BP_TASK_DONE = 4, BP_TASK_SAFE_STOP = 5, BP_TASK_FAILED = 6
};
enum { BP_CONTACT_UNKNOWN = 0, BP_CONTACT_OPEN = 1, BP_CONTACT_CLOSED = 2 };
enum {
    BP_STOP_NONE = 0, BP_STOP_STALE_ROBOT_STATE = 1, BP_STOP_STALE_OBJECT_STATE = 2,
    BP_STOP_BAD_INPUT = 3, BP_STOP_HAL_FAULT = 4, BP_STOP_SOLVER_FAILURE = 5,
    BP_STOP_SHUTDOWN = 6, BP_STOP_GAVE_UP = 7
};

typedef struct bp_pose2 { double x, y, theta; } bp_pose2;
typedef struct bp_twist2 { double vx, vy, omega; } bp_twist2;
typedef struct bp_latency_stats { uint64_t p50_ns, p99_ns, max_ns; } bp_latency_stats;

/* basepush::ObjectState: the box's footprint centroid. */
typedef struct bp_object_state {
    uint64_t stamp_ns;  /* time of measurement */
    uint64_t seq;       /* 0: the library numbers the samples 1, 2, 3, ... */
    bp_pose2 pose;
    bp_twist2 twist;    /* world frame */
    uint32_t valid;     /* 1: tracked; 0: lost (the daemon then safe-stops) */
    uint32_t source;    /* BP_OBJECT_* */
} bp_object_state;

/* basepush::RobotState: the base's pose and body velocities. */
typedef struct bp_robot_state {
    uint64_t stamp_ns;
    uint64_t seq;       /* 0: numbered by the library */
    bp_pose2 pose;
    double v;           /* forward, m/s */
    double omega;       /* yaw rate, rad/s */
    double wheel_left;  /* rad/s (0 when unknown) */
    double wheel_right;
    uint32_t source;    /* BP_ROBOT_* */
    uint32_t reserved;  /* 0 */
} bp_robot_state;

/* basepush::ControllerStatus (read only). rejected_inputs counts every input sample
 * the daemon dropped, split by stream (rejected_robot/object/goal) and by cause
 * (rejected_marked_invalid/stamp/seq/content). */
typedef struct bp_controller_status {
    uint64_t stamp_ns, seq, cycle, goal_id, cancelled_goal_id;
    uint32_t task_state;        /* BP_TASK_* */
    uint32_t contact_state;     /* BP_CONTACT_* */
    uint32_t safe_stop_reason;  /* BP_STOP_* */
    uint32_t qp_iterations;
    uint64_t last_solve_ns, deadline_misses;
    uint64_t rejected_inputs, rejected_robot, rejected_object, rejected_goal;
    uint64_t rejected_marked_invalid, rejected_stamp, rejected_seq, rejected_content;
    uint64_t contact_losses, receive_errors, hal_errors, clamped_commands;
    double cost, distance_to_goal, yaw_error;
    bp_latency_stats lateness, compute, solve;
} bp_controller_status;

/* basepush::SimTruth of basepush-sim (read only; stamp: simulated ns). */
typedef struct bp_sim_truth {
    uint64_t stamp_ns, seq;
    bp_pose2 robot;
    double v, omega;
    bp_pose2 object;
    bp_twist2 object_twist;
    double push_force;
    uint32_t in_contact, reserved;
} bp_sim_truth;

/* An open connection to one service prefix. */
typedef struct bp_client bp_client;

/* Opens a client on the services under `prefix` (e.g. "basepush"); node_name may be
 * NULL (default "basepush-c-<pid>"). Ports are created on first use. */
bp_status bp_open(const char *prefix, const char *node_name, bp_client **out);

/* Publishes on <prefix>/object_state (resp. robot_state). Values are sent as given:
 * the daemon validates them (bp_check_* runs the same content checks first). */
bp_status bp_publish_object(bp_client *client, const bp_object_state *state);
bp_status bp_publish_robot(bp_client *client, const bp_robot_state *state);

/* The daemon's content checks (finite, within its default limits, known codes);
 * stamps are checked by the daemon only, it alone knows "now". */
bp_status bp_check_object(const bp_object_state *state);
bp_status bp_check_robot(const bp_robot_state *state);

/* The newest sample since the last call, BP_NO_DATA when none. */
bp_status bp_read_status(bp_client *client, bp_controller_status *out);
bp_status bp_read_truth(bp_client *client, bp_sim_truth *out);

/* Closes the client (NULL is ignored). */
void bp_close(bp_client *client);

/* CLOCK_MONOTONIC now, ns. */
uint64_t bp_monotonic_ns(void);

/* A static description of a status code. */
const char *bp_status_str(bp_status status);

#ifdef __cplusplus
}
#endif
#endif /* BASEPUSH_H */
