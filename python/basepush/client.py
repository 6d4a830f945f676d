"""Ports on basepushd's services: publish robot and box states, send goals, read the
controller's status and (in simulation) the simulator's truth and ticks.

Every service is opened the way ``ipc_types::ipc::open_service`` opens it on the Rust
side: the same quality of service (buffer, history, how many publishers, subscribers
and nodes) and the attribute ``basepush.protocol`` = ``PROTOCOL_VERSION``, required
when the service exists and defined when this process creates it. A service that exists
with other settings is refused (``BasepushError``) rather than used with its values.
``python/tests/test_layout.py`` checks these numbers against the Rust ones.
"""

import math
import os
import time
from typing import Optional

from . import _iox
from .payloads import (
    ControllerStatus,
    LockstepTick,
    ObjectSource,
    ObjectState,
    Pose2,
    PushGoal,
    RobotSource,
    RobotState,
    SimTruth,
    Twist2,
)

iox2 = _iox.iox2

__all__ = [
    "QOS",
    "PROTOCOL_KEY",
    "PROTOCOL_VERSION",
    "CANCEL_ID",
    "ServiceNames",
    "Perception",
    "monotonic_ns",
    "BasepushError",
]

#: The attribute every basepush service carries (``ipc::PROTOCOL_KEY``).
PROTOCOL_KEY = "basepush.protocol"
#: Its value (``ipc::PROTOCOL_VERSION``).
PROTOCOL_VERSION = "1"
#: The goal id that cancels the current goal (``PushGoal::CANCEL_ID``).
CANCEL_ID = 2**64 - 1

#: Quality of service of each stream (``Qos`` in ``ipc_types::ipc``): subscriber
#: buffer, history and how many publishers the service admits; every service admits
#: ``max_subscribers`` subscribers and ``max_nodes`` nodes. The robot and object
#: state services admit one publisher: a perception process that feeds one of them
#: must be its only source (``basepush-sim --no-object-state`` leaves it free).
QOS = {
    "samples": {"buffer": 64, "history": 1, "max_publishers": 1},
    "goals": {"buffer": 64, "history": 1, "max_publishers": 4},
    "commands": {"buffer": 16, "history": 0, "max_publishers": 1},
    "ticks": {"buffer": 8, "history": 1, "max_publishers": 1},
    "max_subscribers": 16,
    "max_nodes": 32,
}


class BasepushError(RuntimeError):
    """An iceoryx2 port could not be set up or used (the iceoryx2 error is chained)."""


def monotonic_ns() -> int:
    """Now on ``CLOCK_MONOTONIC``, ns: the clock basepushd judges stamps on (realtime)."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class ServiceNames:
    """The service names under one prefix (``ipc_types/src/services.rs``)."""

    def __init__(self, prefix: str = "basepush"):
        if not prefix or prefix.endswith("/") or any(c.isspace() for c in prefix):
            raise ValueError(f"prefix {prefix!r}: non-empty, no white space, no trailing '/'")
        self.prefix = prefix

    def _name(self, leaf: str) -> str:
        return f"{self.prefix}/{leaf}"

    def robot_state(self) -> str:
        return self._name("robot_state")

    def robot_odometry(self) -> str:
        return self._name("robot_odometry")

    def object_state(self) -> str:
        return self._name("object_state")

    def push_goal(self) -> str:
        return self._name("push_goal")

    def controller_status(self) -> str:
        return self._name("controller_status")

    def sim_truth(self) -> str:
        return self._name("sim/truth")

    def sim_tick(self) -> str:
        return self._name("sim/tick")


def _check_finite_or_raise(strict: bool, **values: float) -> None:
    if not strict:
        return
    for k, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{k} = {v} is not finite")


def _protocol_verifier():
    return iox2.AttributeVerifier.new().require(
        iox2.AttributeKey.new(PROTOCOL_KEY), iox2.AttributeValue.new(PROTOCOL_VERSION)
    )


class Perception:
    """One iceoryx2 node with the ports a perception process needs.

    Publishers are created on first use, so a process that only feeds the box never
    takes a robot_state publisher slot. Sequence numbers are kept per stream and
    increase by one per sample. ``strict=True`` (the default) refuses non-finite
    numbers here; ``strict=False`` sends whatever it is given (tests use that to check
    that the daemon rejects bad samples itself).
    """

    def __init__(self, prefix: str = "basepush", node_name: Optional[str] = None, strict: bool = True):
        self.names = ServiceNames(prefix)
        self.strict = strict
        name = node_name or f"basepush-py-{os.getpid()}"
        try:
            self._node = (
                iox2.NodeBuilder.new()
                .config(_iox.config())
                .name(iox2.NodeName.new(name))
                .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                .create(iox2.ServiceType.Ipc)
            )
        except Exception as e:  # iceoryx2 raises its own exception types
            raise BasepushError(f"cannot create iceoryx2 node {name!r}: {e!r}") from e
        self._services = {}
        self._publishers = {}
        self._subscribers = {}
        self._seq = {}

    # -- plumbing ---------------------------------------------------------------

    def _service(self, name: str, payload, kind: str):
        if name in self._services:
            return self._services[name]
        q = QOS[kind]
        try:
            svc = (
                self._node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(payload)
                .max_publishers(q["max_publishers"])
                .max_subscribers(QOS["max_subscribers"])
                .max_nodes(QOS["max_nodes"])
                .subscriber_max_buffer_size(q["buffer"])
                .history_size(q["history"])
                .enable_safe_overflow(True)
                .open_or_create_with_attributes(_protocol_verifier())
            )
        except Exception as e:
            raise BasepushError(
                f"cannot open or create service {name!r} (another process may have created "
                f"it with another payload, settings or protocol version): {e!r}"
            ) from e
        # iceoryx2 opens a service with larger limits silently: refuse it, as the Rust
        # processes do (IpcError::Incompatible).
        c = svc.static_config
        for setting, expected, found in (
            ("max_publishers", q["max_publishers"], c.max_publishers),
            ("max_subscribers", QOS["max_subscribers"], c.max_subscribers),
            ("max_nodes", QOS["max_nodes"], c.max_nodes),
            ("history_size", q["history"], c.history_size),
            ("subscriber_max_buffer_size", q["buffer"], c.subscriber_max_buffer_size),
        ):
            if expected != found:
                raise BasepushError(
                    f"service {name!r} exists with {setting} = {found}, but basepush uses "
                    f"{expected} (another process created it with other settings)"
                )
        self._services[name] = svc
        return svc

    def _publisher(self, name: str, payload, kind: str = "samples"):
        """The publisher on ``name``, created on first use. The robot and object
        services admit one publisher: a second process feeding the same stream is
        refused here (iceoryx2's ``ExceedsMaxSupportedPublishers``)."""
        if name not in self._publishers:
            svc = self._service(name, payload, kind)
            try:
                self._publishers[name] = svc.publisher_builder().create()
            except Exception as e:
                raise BasepushError(f"cannot create a publisher on {name!r}: {e!r}") from e
            self._seq[name] = 0
        return self._publishers[name]

    def _subscriber(self, name: str, payload, kind: str = "samples"):
        if name not in self._subscribers:
            svc = self._service(name, payload, kind)
            try:
                self._subscribers[name] = svc.subscriber_builder().create()
            except Exception as e:
                raise BasepushError(f"cannot create a subscriber on {name!r}: {e!r}") from e
        return self._subscribers[name]

    def _send(self, name: str, payload_type, value, kind: str = "samples") -> None:
        pub = self._publisher(name, payload_type, kind)
        try:
            pub.loan_uninit().write_payload(value).send()
        except Exception as e:
            raise BasepushError(f"cannot publish on {name!r}: {e!r}") from e

    def refresh(self) -> None:
        """Connects every publisher to the subscribers that appeared since its last
        sample (``update_connections``), which then receive its newest sample (the
        services' history). A stream published at its rate needs no call; a goal sent
        once before the daemon started reaches it only after a refresh."""
        for name, pub in self._publishers.items():
            try:
                pub.update_connections()
            except Exception as e:
                raise BasepushError(f"cannot update the connections of {name!r}: {e!r}") from e

    def _next_seq(self, name: str) -> int:
        self._seq[name] = self._seq.get(name, 0) + 1
        return self._seq[name]

    def _latest(self, name: str, payload, kind: str = "samples"):
        sub = self._subscriber(name, payload, kind)
        latest = None
        try:
            while True:
                sample = sub.receive()
                if sample is None:
                    break
                latest = payload.from_buffer_copy(sample.payload().contents)
        except Exception as e:
            raise BasepushError(f"cannot receive from {name!r}: {e!r}") from e
        return latest

    # -- inputs of the daemon ----------------------------------------------------

    def publish_object(
        self,
        x: float,
        y: float,
        theta: float,
        vx: float = 0.0,
        vy: float = 0.0,
        omega: float = 0.0,
        stamp_ns: Optional[int] = None,
        valid: bool = True,
        source: int = ObjectSource.VISION,
        seq: Optional[int] = None,
    ) -> ObjectState:
        """Publishes the box's centroid pose and twist (world frame, m, rad, m/s, rad/s).

        ``stamp_ns``: time of measurement on the daemon's clock (``monotonic_ns()`` of
        the camera frame, or the truth's stamp in lockstep); default now. ``valid=False``
        says the tracker lost the box. Returns the sample sent.
        """
        _check_finite_or_raise(self.strict, x=x, y=y, theta=theta, vx=vx, vy=vy, omega=omega)
        name = self.names.object_state()
        self._publisher(name, ObjectState)
        s = ObjectState(
            stamp_ns=monotonic_ns() if stamp_ns is None else stamp_ns,
            seq=self._next_seq(name) if seq is None else seq,
            pose=Pose2(x, y, theta),
            twist=Twist2(vx, vy, omega),
            valid=1 if valid else 0,
            source=source,
        )
        self._send(name, ObjectState, s)
        return s

    def publish_robot(
        self,
        x: float,
        y: float,
        theta: float,
        v: float = 0.0,
        omega: float = 0.0,
        stamp_ns: Optional[int] = None,
        source: int = RobotSource.MOTION_CAPTURE,
        seq: Optional[int] = None,
    ) -> RobotState:
        """Publishes the robot base's pose (world frame) and body velocities (v forward,
        m/s; omega, rad/s) on ``robot_state``, as motion capture would."""
        _check_finite_or_raise(self.strict, x=x, y=y, theta=theta, v=v, omega=omega)
        name = self.names.robot_state()
        self._publisher(name, RobotState)
        s = RobotState(
            stamp_ns=monotonic_ns() if stamp_ns is None else stamp_ns,
            seq=self._next_seq(name) if seq is None else seq,
            pose=Pose2(x, y, theta),
            v=v,
            omega=omega,
            source=source,
        )
        self._send(name, RobotState, s)
        return s

    def send_goal(
        self,
        x: float,
        y: float,
        theta: float,
        goal_id: int = 1,
        pos_tolerance: float = 0.05,
        yaw_tolerance: float = math.radians(5.0),
        stamp_ns: Optional[int] = None,
    ) -> PushGoal:
        """Sends one goal: push the box's centroid to (x, y, theta), world frame.

        ``stamp_ns`` must be on the daemon's clock (default: ``monotonic_ns()``, right
        in realtime; in lockstep pass the newest status's ``stamp_ns``). The sample
        reaches a daemon that is up now; one that starts later gets it from the
        service's history only after :meth:`refresh`. :meth:`push` sends until the
        daemon has taken the goal, as ``basepush goal`` does. Returns the sample.
        """
        _check_finite_or_raise(True, x=x, y=y, theta=theta)
        _check_finite_or_raise(True, pos_tolerance=pos_tolerance, yaw_tolerance=yaw_tolerance)
        if not 0 < goal_id < CANCEL_ID:
            raise ValueError(f"goal_id = {goal_id}: must be in [1, 2**64 - 2]")
        return self._send_goal(goal_id, Pose2(x, y, theta), pos_tolerance, yaw_tolerance, stamp_ns)

    def cancel_goal(self, stamp_ns: Optional[int] = None) -> PushGoal:
        """Sends a cancel: the daemon drops its goal and brings the base to rest."""
        return self._send_goal(CANCEL_ID, Pose2(0.0, 0.0, 0.0), 0.0, 0.0, stamp_ns)

    def _send_goal(self, goal_id, pose, pos_tolerance, yaw_tolerance, stamp_ns) -> PushGoal:
        name = self.names.push_goal()
        pub = self._publisher(name, PushGoal, "goals")
        # A daemon that subscribed since the last goal gets this one too.
        try:
            pub.update_connections()
        except Exception as e:
            raise BasepushError(f"cannot update the connections of {name!r}: {e!r}") from e
        g = PushGoal(
            stamp_ns=monotonic_ns() if stamp_ns is None else stamp_ns,
            seq=self._next_seq(name),
            id=goal_id,
            pose=pose,
            pos_tolerance=pos_tolerance,
            yaw_tolerance=yaw_tolerance,
        )
        self._send(name, PushGoal, g, "goals")
        return g

    def push(
        self,
        x: float,
        y: float,
        theta: float,
        goal_id: Optional[int] = None,
        pos_tolerance: float = 0.05,
        yaw_tolerance: float = math.radians(5.0),
        timeout_s: float = 5.0,
    ) -> ControllerStatus:
        """Sends the goal every 0.1 s, stamped on the daemon's clock (read from its
        status: right in realtime and lockstep alike), until a status names it; returns
        that status. Raises ``TimeoutError`` when no daemon took it within
        ``timeout_s``. ``goal_id`` defaults to a fresh one (``monotonic_ns()``)."""
        gid = monotonic_ns() if goal_id is None else goal_id
        sub = self._subscriber(self.names.controller_status(), ControllerStatus)
        deadline = time.monotonic() + timeout_s
        daemon_now = None
        last_sent = None
        while time.monotonic() < deadline:
            while True:
                sample = sub.receive()
                if sample is None:
                    break
                st = ControllerStatus.from_buffer_copy(sample.payload().contents)
                daemon_now = st.stamp_ns if daemon_now is None else max(daemon_now, st.stamp_ns)
                if st.goal_id == gid:
                    return st
            if daemon_now is not None and (last_sent is None or time.monotonic() - last_sent >= 0.1):
                self.send_goal(x, y, theta, gid, pos_tolerance, yaw_tolerance, stamp_ns=daemon_now)
                last_sent = time.monotonic()
            time.sleep(0.005)
        raise TimeoutError(
            f"no basepushd under prefix {self.names.prefix!r} took goal {gid} within {timeout_s} s"
        )

    # -- what the daemon and the simulator publish ---------------------------------

    def status(self) -> Optional[ControllerStatus]:
        """The newest ControllerStatus received since the last call, or None."""
        return self._latest(self.names.controller_status(), ControllerStatus)

    def truth(self) -> Optional[SimTruth]:
        """The newest SimTruth of ``basepush-sim`` since the last call, or None."""
        return self._latest(self.names.sim_truth(), SimTruth)

    def truths(self):
        """Every SimTruth received since the last call, oldest first."""
        sub = self._subscriber(self.names.sim_truth(), SimTruth)
        out = []
        while True:
            sample = sub.receive()
            if sample is None:
                return out
            out.append(SimTruth.from_buffer_copy(sample.payload().contents))

    def subscribe_truth(self) -> None:
        """Subscribes to the truth now (samples sent before are missed but the newest)."""
        self._subscriber(self.names.sim_truth(), SimTruth)

    def subscribe_status(self) -> None:
        """Subscribes to the controller status now."""
        self._subscriber(self.names.controller_status(), ControllerStatus)

    def tick(self) -> Optional[LockstepTick]:
        """The newest lockstep tick since the last call, or None."""
        return self._latest(self.names.sim_tick(), LockstepTick, "ticks")

    def close(self) -> None:
        """Drops every port, service and the node (also done when garbage-collected)."""
        self._publishers.clear()
        self._subscribers.clear()
        self._services.clear()
        self._node = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
