#!/usr/bin/env bash
# Set up and run the whole test suite on a fresh machine:
#   the full suite against ROS 2 Kilted (rclpy 9.1.2), then the ROS
#   integration tests (marker 'ros') against ROS 2 Jazzy (rclpy 7.1.6).
# Extra arguments go to pytest (both runs).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PYTHONDONTWRITEBYTECODE=1
kilted="$(scripts/setup_env.sh kilted | tail -n 1)"
jazzy="$(scripts/setup_env.sh jazzy | tail -n 1)"
status=0
echo "=== ROS 2 Kilted: full suite ==="
"$kilted/bin/python" -m pytest -p no:cacheprovider test "$@" || status=$?
echo "=== ROS 2 Jazzy: ROS integration tests ==="
"$jazzy/bin/python" -m pytest -p no:cacheprovider -m ros test "$@" || { s=$?; [ $s -eq 5 ] || status=$s; }
exit $status
