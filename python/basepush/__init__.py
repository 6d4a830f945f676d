"""basepush: feed ``basepushd`` from Python over iceoryx2 shared memory.

>>> from basepush import Perception                     # doctest: +SKIP
>>> p = Perception(prefix="basepush")                   # doctest: +SKIP
>>> p.publish_object(1.0, 0.2, 0.0, stamp_ns=camera_ns)  # doctest: +SKIP
>>> p.push(2.0, 0.5, 0.3)                              # doctest: +SKIP

See ``docs/perception.md`` of the repository for frames, units, clocks and what the
daemon rejects.
"""

from .client import (
    CANCEL_ID,
    PROTOCOL_KEY,
    PROTOCOL_VERSION,
    QOS,
    BasepushError,
    Perception,
    ServiceNames,
    monotonic_ns,
)
from .payloads import (
    CODES,
    PAYLOADS,
    CommandMode,
    ContactState,
    ControllerStatus,
    LatencyStats,
    LockstepTick,
    ObjectSource,
    ObjectState,
    Pose2,
    PushGoal,
    RobotSource,
    RobotState,
    SafeStopReason,
    SimTruth,
    TaskState,
    Twist2,
    WheelCommand,
)

__all__ = [
    "CANCEL_ID",
    "PROTOCOL_KEY",
    "PROTOCOL_VERSION",
    "QOS",
    "BasepushError",
    "Perception",
    "ServiceNames",
    "monotonic_ns",
    "CODES",
    "PAYLOADS",
    "CommandMode",
    "ContactState",
    "ControllerStatus",
    "LatencyStats",
    "LockstepTick",
    "ObjectSource",
    "ObjectState",
    "Pose2",
    "PushGoal",
    "RobotSource",
    "RobotState",
    "SafeStopReason",
    "SimTruth",
    "TaskState",
    "Twist2",
    "WheelCommand",
]
