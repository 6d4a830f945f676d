#!/usr/bin/env bash
# Installs Debian's ROS 1 packages (bookworm: ros_comm 1.15, Noetic era) that the Tiago
# bridge's end-to-end tests need, only when missing (idempotent): roscore (it comes with
# python3-roslaunch), rospy and the Python message modules for the tests' rospy base,
# and the .msg definitions. The bridge itself builds without them (bridge/msg/ vendors
# the few .msg files it uses). A lock serialises concurrent callers.
set -euo pipefail
pkgs=(python3-rosmaster python3-rospy python3-rostopic python3-roslaunch
      ros-geometry-msgs ros-std-msgs ros-nav-msgs
      python3-geometry-msgs python3-nav-msgs python3-std-msgs)
need=()
for pkg in "${pkgs[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
exec 9>/tmp/basepush-install-ros.lock
flock 9
# Another caller may have installed them while we waited for the lock.
need=()
for pkg in "${pkgs[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
[ ${#need[@]} -eq 0 ] && exit 0
echo "install-ros: installing ${need[*]}" >&2
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >&2
