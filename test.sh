#!/usr/bin/env bash
# Set up and run the whole test suite on a fresh machine, against ROS 2 Kilted
# (rclpy 9.1.2) and ROS 2 Jazzy (rclpy 7.1.6):
#   1. Kilted, everything but the real-time loops, on GEAR_TEST_WORKERS pytest-xdist
#      workers (default 4: most of these tests wait on processes and discovery), handed out
#      one by one, the longest modules first (conftest.py: LONG_MODULES_FIRST), but the modules
#      that share an expensive fixture, which one worker runs together (marker xdist_group);
#   2. Kilted, the real-time loops (marker 'realtime'), one at a time on a quiet machine:
#      their assertions depend on the loop getting the CPU when it asks;
#   3. Jazzy, the ROS integration tests (marker 'ros') but the real-time ones, in parallel;
#   4. Jazzy, the real-time tests of test_ros_loop.py and test_ros_tools.py, one at a time.
# Extra arguments go to pytest (every run); a run that selects no test is not a failure.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# bytecode caches (__pycache__, git-ignored) on: the suite starts hundreds of Python processes from the
# checkout, and each compiled every module it imports again without them (0.4 s of CPU a process)
unset PYTHONDONTWRITEBYTECODE
workers="${GEAR_TEST_WORKERS:-4}"
# both environments at once; Jazzy's setup log is shown after Kilted's
jazzy_log="$(mktemp)"
# (a process group of its own, so that the trap stops its installers too when Kilted's setup fails)
setsid scripts/setup_env.sh jazzy >"$jazzy_log.out" 2>"$jazzy_log" &
jazzy_setup=$!
trap 'kill -- -"$jazzy_setup" 2>/dev/null || true; rm -f "$jazzy_log" "$jazzy_log.out"' EXIT
kilted="$(scripts/setup_env.sh kilted | tail -n 1)"
# the caches every test process reads (numba kernels: 40 s of CPU; bytecode; fonts), filled once while
# Jazzy's setup goes on, not by each of the parallel part's processes at once (both venvs share them)
"$kilted/bin/python" scripts/warm_caches.py
jazzy_status=0
wait "$jazzy_setup" || jazzy_status=$?
cat "$jazzy_log" >&2
jazzy="$(tail -n 1 "$jazzy_log.out")"
rm -f "$jazzy_log" "$jazzy_log.out"
if [ "$jazzy_status" -ne 0 ]; then echo "test.sh: setting up ROS 2 Jazzy failed (exit $jazzy_status)" >&2; exit "$jazzy_status"; fi
status=0
run() {  # run TITLE PYTHON PYTEST-ARGS...: keeps the first failure's status, treats 5 (no test selected) as fine
  local title="$1" py="$2"
  shift 2
  echo "=== $title ==="
  local t0=$SECONDS s=0
  "$py" -m pytest -p no:cacheprovider "$@" || s=$?
  echo "=== $title: exit $s after $((SECONDS - t0)) s ==="
  if [ $s -ne 0 ] && [ $s -ne 5 ] && [ $status -eq 0 ]; then status=$s; fi
}
run "ROS 2 Kilted: the suite without the real-time loops ($workers workers)" \
  "$kilted/bin/python" -n "$workers" --dist loadgroup --no-loadscope-reorder -m "not realtime" test "$@"
run "ROS 2 Kilted: the real-time loops, one at a time" \
  "$kilted/bin/python" -m realtime test "$@"
run "ROS 2 Jazzy: the ROS integration tests without the real-time loops ($workers workers)" \
  "$jazzy/bin/python" -n "$workers" --dist loadgroup --no-loadscope-reorder -m "ros and not realtime" test "$@"
run "ROS 2 Jazzy: the real-time tests of test_ros_loop.py and test_ros_tools.py, one at a time" \
  "$jazzy/bin/python" -m realtime test/test_ros_loop.py test/test_ros_tools.py "$@"
exit $status
