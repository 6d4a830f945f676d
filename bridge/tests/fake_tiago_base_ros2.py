#!/usr/bin/env python3
"""A stand-in for a ROS 2 Tiago base controller, for the bridge's ROS 2 tests.

Written against Eclipse Cyclone DDS for Python (``cyclonedds``), with no ROS 2
installation: the ROS 2 wire names are plain DDS (topic ``rt/<name>``, type names
``<pkg>::msg::dds_::<Type>_``), so the types are declared here as IDL structs.

Subscribes the Twist command topic, integrates the unicycle model with the last
command (held for at most 0.25 s, like PAL's base controller), and publishes
nav_msgs/msg/Odometry at 50 Hz stamped with CLOCK_REALTIME (ROS 2 system time).
Output, one line each (repr floats, so values compare exactly):
``twist <CLOCK_MONOTONIC ns> <linear.x> <angular.z>`` per Twist received,
``odom <seq> <stamp ns>`` per Odometry sent, ``ready`` once both endpoints exist.

Discovery: the caller passes CYCLONEDDS_URI (the tests keep it on 127.0.0.1, unicast
only); the domain id is ``--domain``.
"""
import argparse
import math
import sys
import threading
import time
from dataclasses import dataclass, field

from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

COMMAND_TIMEOUT = 0.25


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


def qos(reliable, depth):
    """The ROS 2 default profile (reliable, volatile, keep last `depth`) or best effort."""
    rel = (Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable
           else Policy.Reliability.BestEffort)
    return Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(depth))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--cmd-topic", default="/nav_vel")
    ap.add_argument("--odom-topic", default="/mobile_base_controller/odom")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--best-effort-odom", action="store_true",
                    help="publish Odometry best effort (a sensor-data profile)")
    args = ap.parse_args()

    lock = threading.Lock()
    state = {"v": 0.0, "w": 0.0, "t_cmd": -1e9}
    out_lock = threading.Lock()

    def emit(line):
        with out_lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    class OnTwist(Listener):
        def on_data_available(self, reader):
            t = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
            for msg in reader.take(N=64):
                if not isinstance(msg, Twist):
                    continue  # an InvalidSample: a writer went away
                with lock:
                    state["v"] = msg.linear.x
                    state["w"] = msg.angular.z
                    state["t_cmd"] = time.monotonic()
                emit("twist %d %r %r" % (t, msg.linear.x, msg.angular.z))

    dp = DomainParticipant(args.domain)
    cmd_topic = Topic(dp, "rt" + args.cmd_topic, Twist)
    odom_topic = Topic(dp, "rt" + args.odom_topic, Odometry)
    _reader = DataReader(dp, cmd_topic, qos=qos(True, 10), listener=OnTwist())
    writer = DataWriter(dp, odom_topic, qos=qos(not args.best_effort_odom, 10))
    emit("ready")

    x = y = th = 0.0
    dt = 1.0 / args.rate
    seq = 0
    next_t = time.monotonic()
    while True:
        with lock:
            fresh = time.monotonic() - state["t_cmd"] <= COMMAND_TIMEOUT
            v = state["v"] if fresh else 0.0
            w = state["w"] if fresh else 0.0
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        stamp = time.clock_gettime_ns(time.CLOCK_REALTIME)
        msg = Odometry()
        msg.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        msg.pose.pose.position.x = x
        msg.pose.pose.position.y = y
        msg.pose.pose.orientation.z = math.sin(th / 2.0)
        msg.pose.pose.orientation.w = math.cos(th / 2.0)
        msg.twist.twist.linear.x = v
        msg.twist.twist.angular.z = w
        writer.write(msg)
        seq += 1
        emit("odom %d %d" % (seq, stamp))
        next_t += dt
        pause = next_t - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        else:
            next_t = time.monotonic()


if __name__ == "__main__":
    main()
