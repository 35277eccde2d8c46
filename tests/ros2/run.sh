#!/usr/bin/env bash
# Runs a command inside a network namespace of its own, for tests that speak DDS (ROS 2):
# RTPS discovers peers by multicast, which must never leave for the machine's interfaces.
# The namespace holds a veth pair (both ends inside it, 192.0.2.1 and 192.0.2.2, TEST-NET-1)
# with multicast routed onto it, and loopback. Needs root (CI runs as root); anything else
# fails here and says why, it never passes silently.
#   tests/ros2/run.sh COMMAND [ARGS…]
set -euo pipefail
if [ "$#" -eq 0 ]; then
  echo "usage: tests/ros2/run.sh COMMAND [ARGS…]" >&2
  exit 2
fi
if [ "$(id -u)" != 0 ]; then
  echo "tests/ros2/run.sh: the DDS tests make a network namespace (unshare -n) and need root" >&2
  exit 1
fi
unshare -n bash -c '
  set -euo pipefail
  ip link set lo up
  ip link add v0 type veth peer name v1
  ip addr add 192.0.2.1/24 dev v0
  ip addr add 192.0.2.2/24 dev v1
  ip link set v0 up
  ip link set v1 up
  ip route add 224.0.0.0/4 dev v0
  # Cyclone DDS: the veth only.
  export CYCLONEDDS_URI="<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"v0\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>"
  exec "$@"
' bash "$@" || { status=$?; echo "tests/ros2/run.sh: the command failed (or the namespace could not be made) with status $status" >&2; exit "$status"; }
