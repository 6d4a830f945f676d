#!/usr/bin/python3
"""Publishes a box moving at constant velocity as geometry_msgs/PoseStamped, for the
bridge's pose-relay test.

Every message is stamped with rospy.Time.now() (CLOCK_REALTIME) and carries the exact
pose of the track at that stamp: x = x0 + vx t, y = y0 + vy t, yaw = yaw0 + w t with
t the stamp minus the start. The first --wrong-frame messages are in frame "odom"
(to be rejected), the rest in --frame. Prints ``start <t0 ns>`` once, then
``pose <stamp ns> <frame>`` per message. Run it with /usr/bin/python3 (Debian's rospy).
"""
import argparse
import math
import sys
import time

import rospy
from geometry_msgs.msg import PoseStamped


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--topic", default="/box/pose")
    ap.add_argument("--frame", default="map")
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--count", type=int, default=150)
    ap.add_argument("--wrong-frame", type=int, default=5)
    ap.add_argument("--v", type=float, nargs=3, default=[0.3, 0.1, 0.2])
    ap.add_argument("--start", type=float, nargs=3, default=[1.0, -0.5, 0.4])
    args = ap.parse_args(rospy.myargv()[1:])
    rospy.init_node("pose_publisher", anonymous=True, disable_signals=True)
    pub = rospy.Publisher(args.topic, PoseStamped, queue_size=10)
    # Wait for the bridge's subscription before the track starts.
    deadline = time.monotonic() + 20.0
    while pub.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    t0 = rospy.Time.now()
    print(f"start {t0.to_nsec()}", flush=True)
    (x0, y0, th0), (vx, vy, w) = args.start, args.v
    for i in range(args.count):
        now = rospy.Time.now()
        t = (now - t0).to_sec()
        th = th0 + w * t
        m = PoseStamped()
        m.header.stamp = now
        m.header.frame_id = "odom" if i < args.wrong_frame else args.frame
        m.pose.position.x = x0 + vx * t
        m.pose.position.y = y0 + vy * t
        m.pose.orientation.z = math.sin(th / 2.0)
        m.pose.orientation.w = math.cos(th / 2.0)
        pub.publish(m)
        print(f"pose {now.to_nsec()} {m.header.frame_id}", flush=True)
        time.sleep(1.0 / args.rate)
    time.sleep(0.5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
