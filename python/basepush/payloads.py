"""The basepush payloads as ``ctypes`` structures.

Each mirrors a ``#[repr(C)]`` struct of ``ipc_types/src/payloads.rs`` field for field,
and its static ``type_name()`` returns the Rust ``#[type_name]``: iceoryx2 connects a
Python port to the Rust services only when name, size and alignment all match.
``python/tests/test_layout.py`` compares every size, offset and name against a
description generated from the Rust definitions (``basepush_ipc_types::layout``).
"""

import ctypes

__all__ = [
    "Pose2",
    "Twist2",
    "LatencyStats",
    "RobotState",
    "ObjectState",
    "PushGoal",
    "ControllerStatus",
    "SimTruth",
    "LockstepTick",
    "WheelCommand",
    "PAYLOADS",
    "RobotSource",
    "ObjectSource",
    "CommandMode",
    "TaskState",
    "ContactState",
    "SafeStopReason",
    "CODES",
]


class Pose2(ctypes.Structure):
    """A planar pose in the world frame: x, y in m, theta in rad (counter-clockwise)."""

    _fields_ = [("x", ctypes.c_double), ("y", ctypes.c_double), ("theta", ctypes.c_double)]


class Twist2(ctypes.Structure):
    """A planar twist in the world frame: vx, vy in m/s, omega in rad/s."""

    _fields_ = [("vx", ctypes.c_double), ("vy", ctypes.c_double), ("omega", ctypes.c_double)]


class LatencyStats(ctypes.Structure):
    """Percentiles of a timing histogram, ns."""

    _fields_ = [
        ("p50_ns", ctypes.c_uint64),
        ("p99_ns", ctypes.c_uint64),
        ("max_ns", ctypes.c_uint64),
    ]


class RobotState(ctypes.Structure):
    """The robot base's state (``basepush::RobotState``)."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("pose", Pose2),
        ("v", ctypes.c_double),
        ("omega", ctypes.c_double),
        ("wheel_left", ctypes.c_double),
        ("wheel_right", ctypes.c_double),
        ("source", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::RobotState"


class ObjectState(ctypes.Structure):
    """The pushed box's state (``basepush::ObjectState``)."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("pose", Pose2),
        ("twist", Twist2),
        ("valid", ctypes.c_uint32),
        ("source", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::ObjectState"


class PushGoal(ctypes.Structure):
    """Where the box should go (``basepush::PushGoal``)."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("id", ctypes.c_uint64),
        ("pose", Pose2),
        ("pos_tolerance", ctypes.c_double),
        ("yaw_tolerance", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::PushGoal"


class ControllerStatus(ctypes.Structure):
    """What the controller is doing (``basepush::ControllerStatus``).

    ``rejected_inputs`` counts every input sample the daemon dropped; it is split by
    stream (``rejected_robot``, ``rejected_object``, ``rejected_goal``) and by cause
    (``rejected_marked_invalid``, ``rejected_stamp``, ``rejected_seq``,
    ``rejected_content``).
    """

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("cycle", ctypes.c_uint64),
        ("goal_id", ctypes.c_uint64),
        ("cancelled_goal_id", ctypes.c_uint64),
        ("task_state", ctypes.c_uint32),
        ("contact_state", ctypes.c_uint32),
        ("safe_stop_reason", ctypes.c_uint32),
        ("qp_iterations", ctypes.c_uint32),
        ("last_solve_ns", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("rejected_inputs", ctypes.c_uint64),
        ("rejected_robot", ctypes.c_uint64),
        ("rejected_object", ctypes.c_uint64),
        ("rejected_goal", ctypes.c_uint64),
        ("rejected_marked_invalid", ctypes.c_uint64),
        ("rejected_stamp", ctypes.c_uint64),
        ("rejected_seq", ctypes.c_uint64),
        ("rejected_content", ctypes.c_uint64),
        ("contact_losses", ctypes.c_uint64),
        ("receive_errors", ctypes.c_uint64),
        ("hal_errors", ctypes.c_uint64),
        ("clamped_commands", ctypes.c_uint64),
        ("cost", ctypes.c_double),
        ("distance_to_goal", ctypes.c_double),
        ("yaw_error", ctypes.c_double),
        ("lateness", LatencyStats),
        ("compute", LatencyStats),
        ("solve", LatencyStats),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::ControllerStatus"


class SimTruth(ctypes.Structure):
    """The simulator's ground truth (``basepush::SimTruth``); stamp: simulated ns."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("robot", Pose2),
        ("v", ctypes.c_double),
        ("omega", ctypes.c_double),
        ("object", Pose2),
        ("object_twist", Twist2),
        ("push_force", ctypes.c_double),
        ("in_contact", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::SimTruth"


class LockstepTick(ctypes.Structure):
    """One lockstep tick of the simulator (``basepush::LockstepTick``)."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("period_ns", ctypes.c_uint64),
        ("last", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::LockstepTick"


class WheelCommand(ctypes.Structure):
    """A wheel-velocity command (``basepush::WheelCommand``); read-only for SDK users."""

    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("left", ctypes.c_double),
        ("right", ctypes.c_double),
        ("mode", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "basepush::WheelCommand"


#: Every payload this package declares, by its Rust struct name.
PAYLOADS = {
    "RobotState": RobotState,
    "ObjectState": ObjectState,
    "PushGoal": PushGoal,
    "ControllerStatus": ControllerStatus,
    "SimTruth": SimTruth,
    "LockstepTick": LockstepTick,
    "WheelCommand": WheelCommand,
}


class RobotSource:
    """``RobotState.source`` codes (``ipc_types/src/codes.rs``)."""

    MOTION_CAPTURE = 1
    ODOMETRY = 2
    GROUND_TRUTH = 3


class ObjectSource:
    """``ObjectState.source`` codes."""

    MOTION_CAPTURE = 1
    VISION = 2
    GROUND_TRUTH = 3


class CommandMode:
    """``WheelCommand.mode`` codes."""

    DRIVE = 0
    STOP = 1


class TaskState:
    """``ControllerStatus.task_state`` codes."""

    IDLE = 0
    APPROACH = 1
    ENGAGE = 2
    PUSH = 3
    DONE = 4
    SAFE_STOP = 5
    FAILED = 6


class ContactState:
    """``ControllerStatus.contact_state`` codes."""

    UNKNOWN = 0
    OPEN = 1
    CLOSED = 2


class SafeStopReason:
    """``ControllerStatus.safe_stop_reason`` codes."""

    NONE = 0
    STALE_ROBOT_STATE = 1
    STALE_OBJECT_STATE = 2
    BAD_INPUT = 3
    HAL_FAULT = 4
    SOLVER_FAILURE = 5
    SHUTDOWN = 6
    GAVE_UP = 7


#: Every code class, by the Rust enum's name.
CODES = {
    "RobotSource": RobotSource,
    "ObjectSource": ObjectSource,
    "CommandMode": CommandMode,
    "TaskState": TaskState,
    "ContactState": ContactState,
    "SafeStopReason": SafeStopReason,
}
