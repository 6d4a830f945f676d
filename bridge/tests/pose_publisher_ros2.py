#!/usr/bin/env python3
"""The ROS 2 twin of pose_publisher.py, over Eclipse Cyclone DDS (no ROS 2 install):
publishes a box moving at constant velocity as geometry_msgs/msg/PoseStamped on
``rt/<topic>``, for the bridge's ROS 2 pose-relay test.

Every message is stamped with CLOCK_REALTIME (ROS 2 system time) and carries the
exact pose of the track at that stamp. The first --wrong-frame messages are in frame
"odom" (to be rejected), the rest in --frame. Prints ``start <t0 ns>`` once, then
``pose <stamp ns> <frame>`` per message. Discovery: the caller's CYCLONEDDS_URI.
"""
import argparse
import math
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

# The message types the base stand-in declares (same directory).
from fake_tiago_base_ros2 import Header, Pose, Time


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--topic", default="/box/pose")
    ap.add_argument("--frame", default="map")
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--count", type=int, default=150)
    ap.add_argument("--wrong-frame", type=int, default=5)
    ap.add_argument("--v", type=float, nargs=3, default=[0.3, 0.1, 0.2])
    ap.add_argument("--start", type=float, nargs=3, default=[1.0, -0.5, 0.4])
    args = ap.parse_args()
    dp = DomainParticipant(args.domain)
    topic = Topic(dp, "rt" + args.topic, PoseStamped)
    # Reliable, as a detector node with rclcpp's default profile publishes; the
    # bridge's best-effort reader matches it.
    writer = DataWriter(dp, topic, qos=Qos(Policy.Reliability.Reliable(0),
                                           Policy.Durability.Volatile,
                                           Policy.History.KeepLast(10)))
    # Wait for the bridge's subscription before the track starts.
    deadline = time.monotonic() + 20.0
    while not writer.get_matched_subscriptions() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    t0 = time.clock_gettime_ns(time.CLOCK_REALTIME)
    print(f"start {t0}", flush=True)
    (x0, y0, th0), (vx, vy, w) = args.start, args.v
    for i in range(args.count):
        now = time.clock_gettime_ns(time.CLOCK_REALTIME)
        t = (now - t0) * 1e-9
        th = th0 + w * t
        m = PoseStamped()
        m.header.stamp = Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
        m.header.frame_id = "odom" if i < args.wrong_frame else args.frame
        m.pose.position.x = x0 + vx * t
        m.pose.position.y = y0 + vy * t
        m.pose.orientation.z = math.sin(th / 2.0)
        m.pose.orientation.w = math.cos(th / 2.0)
        writer.write(m)
        print(f"pose {now} {m.header.frame_id}", flush=True)
        time.sleep(1.0 / args.rate)
    time.sleep(0.5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
