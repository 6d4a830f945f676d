#!/usr/bin/python3
"""A stand-in for the Tiago base controller, for the bridge's end-to-end tests.

Subscribes the Twist command topic, integrates the unicycle model with the last
command (held for at most 0.25 s, like PAL's base controller), and publishes
nav_msgs/Odometry at 50 Hz. Every Twist received is printed to stdout as
``twist <CLOCK_MONOTONIC ns> <linear.x> <angular.z>`` (repr floats, so values
compare exactly), each odometry message sent as ``odom <seq> <stamp ns>``.
Run it with /usr/bin/python3 (Debian's rospy).
"""
import argparse
import math
import sys
import threading
import time

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

COMMAND_TIMEOUT = 0.25


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cmd-topic", default="/nav_vel")
    ap.add_argument("--odom-topic", default="/mobile_base_controller/odom")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--name", default="fake_tiago_base")
    args = ap.parse_args(rospy.myargv()[1:])

    rospy.init_node(args.name, anonymous=False, disable_signals=True)
    lock = threading.Lock()
    state = {"v": 0.0, "w": 0.0, "t_cmd": -1e9}
    out_lock = threading.Lock()

    def emit(line):
        with out_lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    def on_twist(msg):
        t = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        with lock:
            state["v"] = msg.linear.x
            state["w"] = msg.angular.z
            state["t_cmd"] = time.monotonic()
        emit("twist %d %r %r" % (t, msg.linear.x, msg.angular.z))

    rospy.Subscriber(args.cmd_topic, Twist, on_twist, queue_size=100, tcp_nodelay=True)
    pub = rospy.Publisher(args.odom_topic, Odometry, queue_size=10, tcp_nodelay=True)
    emit("ready")

    x = y = th = 0.0
    dt = 1.0 / args.rate
    seq = 0
    next_t = time.monotonic()
    while not rospy.is_shutdown():
        with lock:
            fresh = time.monotonic() - state["t_cmd"] <= COMMAND_TIMEOUT
            v = state["v"] if fresh else 0.0
            w = state["w"] if fresh else 0.0
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        msg = Odometry()
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        msg.pose.pose.position.x = x
        msg.pose.pose.position.y = y
        msg.pose.pose.orientation.z = math.sin(th / 2.0)
        msg.pose.pose.orientation.w = math.cos(th / 2.0)
        msg.twist.twist.linear.x = v
        msg.twist.twist.angular.z = w
        pub.publish(msg)
        seq += 1
        emit("odom %d %d" % (seq, msg.header.stamp.to_nsec()))
        next_t += dt
        pause = next_t - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        else:
            next_t = time.monotonic()


if __name__ == "__main__":
    main()
