#!/usr/bin/env bash
# Set up and run the whole test suite on a fresh machine, against ROS 2 Kilted
# (rclpy 9.1.2) and ROS 2 Jazzy (rclpy 7.1.6):
#   1. Kilted, the tests that start ROS 2 nodes or participants but the real-time loops, on
#      GEAR_TEST_WORKERS pytest-xdist workers (default 4: most of these tests wait on processes and
#      discovery), handed out one by one, the longest modules first (conftest.py: LONG_MODULES_FIRST),
#      but the modules that share an expensive fixture, which one worker runs together (marker xdist_group);
#   2. Kilted, the real-time loops (marker 'realtime'), one at a time: their assertions depend on
#      the loop getting the CPU when it asks.  Beside them, the offline tests (marker 'offline',
#      set by conftest.py: no ROS 2 participant; the numerics, the offline verbs, the files) on 2
#      workers in the idle scheduling class (scripts/idle.py: SCHED_IDLE), so that they use only the
#      CPU the loops leave and send nothing over DDS; their output follows the real-time part's;
#   3. Jazzy, the ROS integration tests (marker 'ros') but the real-time ones, on GEAR_TEST_JAZZY_WORKERS
#      workers (default: one more than GEAR_TEST_WORKERS), and but those marked 'kilted_only': the
#      project's own logic over nodes that Jazzy's other tests start (the README's session lines, run
#      as written on Kilted, which run.sh sets up; the session's supervision and state thinning; the
#      tests' own ros2 daemon handling);
#   4. Jazzy, the real-time tests of test_ros_loop.py and test_ros_tools.py, one at a time, alone.
# Extra arguments go to pytest (every run); a run that selects no test is not a failure.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# bytecode caches (__pycache__, git-ignored) on: the suite starts hundreds of Python processes from the
# checkout, and each compiled every module it imports again without them (0.4 s of CPU a process)
unset PYTHONDONTWRITEBYTECODE
workers="${GEAR_TEST_WORKERS:-4}"
# Jazzy's parallel part has one more: it leaves out the README's sessions, the CPU-heaviest tests of the
# Kilted part (130 s of the 410 s of CPU its tests use), and its tests use about 18 % of a core for
# each second they run against 22 % for Kilted's, so 5 of them load the machine as Kilted's 4 do
jazzy_workers="${GEAR_TEST_JAZZY_WORKERS:-$((workers + 1))}"
# both environments at once; Jazzy's setup log is shown after Kilted's
jazzy_log="$(mktemp)"
# (a process group of its own, so that the trap stops its installers too when Kilted's setup fails)
setsid scripts/setup_env.sh jazzy >"$jazzy_log.out" 2>"$jazzy_log" &
jazzy_setup=$!
offline_log="$(mktemp)"
offline_run=""
installs_log="$(mktemp)"
installs=""
trap 'kill -- -"$jazzy_setup" 2>/dev/null || true; [ -z "$offline_run" ] || kill -- -"$offline_run" 2>/dev/null || true
      [ -z "$installs" ] || kill -- -"$installs" 2>/dev/null || true
      rm -f "$jazzy_log" "$jazzy_log.out" "$offline_log" "$installs_log"' EXIT
kilted="$(scripts/setup_env.sh kilted | tail -n 1)"
echo "=== setup: Kilted's environment after $SECONDS s ==="
# the caches every test process reads (numba kernels: 40 s of CPU; bytecode; fonts), filled once while
# Jazzy's setup goes on, not by each of the parallel part's processes at once (both venvs share them)
"$kilted/bin/python" scripts/warm_caches.py
echo "=== setup: caches filled after $SECONDS s ==="
jazzy_status=0
wait "$jazzy_setup" || jazzy_status=$?
cat "$jazzy_log" >&2
jazzy="$(tail -n 1 "$jazzy_log.out")"
rm -f "$jazzy_log" "$jazzy_log.out"
if [ "$jazzy_status" -ne 0 ]; then echo "test.sh: setting up ROS 2 Jazzy failed (exit $jazzy_status)" >&2; exit "$jazzy_status"; fi
echo "=== setup: Jazzy's environment (set up beside) after $SECONDS s ==="
status=0
keep() {  # keep STATUS: the first failure's status; 5 (no test selected) is fine
  if [ "$1" -ne 0 ] && [ "$1" -ne 5 ] && [ $status -eq 0 ]; then status=$1; fi
}
run() {  # run TITLE PYTHON PYTEST-ARGS...: keeps the first failure's status, treats 5 (no test selected) as fine
  local title="$1" py="$2"
  shift 2
  echo "=== $title ==="
  local t0=$SECONDS s=0
  "$py" -m pytest -p no:cacheprovider "$@" || s=$?
  echo "=== $title: exit $s after $((SECONDS - t0)) s ==="
  keep $s
}
# the package installed as the README says, for each venv (test/installed_package.py: shared_installation,
# a pip build of 8-20 s of CPU), which the ros2 tools tests use: made now, Kilted's first, beside the
# parallel part, and not by the first of those tests, which waited for it on a worker of the parallel part
# or, for Jazzy, in the real-time part (a failure is printed, and shows again in those tests)
setsid bash -c 'for py in "$@"; do "$py" -c "import sys; sys.path.insert(0, \"test\")
from installed_package import shared_installation; shared_installation()" || echo "(for $py)"; done' \
  _ "$kilted/bin/python" "$jazzy/bin/python" >"$installs_log" 2>&1 &
installs=$!
run "ROS 2 Kilted: the tests with ROS 2 nodes or participants without the real-time loops ($workers workers)" \
  "$kilted/bin/python" -n "$workers" --dist loadgroup --no-loadscope-reorder -m "not realtime and not offline" test "$@"
# (a process group of its own, for the trap; started only now: in the idle class beside the CPU-bound
# part above it would get no CPU for minutes, and its tests' timeouts would run out)
offline_t0=$SECONDS
setsid "$kilted/bin/python" scripts/idle.py "$kilted/bin/python" -m pytest -p no:cacheprovider -n 2 \
  --dist loadgroup --no-loadscope-reorder -m offline test "$@" >"$offline_log" 2>&1 &
offline_run=$!
wait "$installs" || true  # (its failures are printed below and show again in the tests)
installs=""
if [ -s "$installs_log" ]; then echo "test.sh: installing the package for the ros2 tools tests said:" >&2
  cat "$installs_log" >&2; fi
run "ROS 2 Kilted: the real-time loops, one at a time (the offline tests beside them, idle class)" \
  "$kilted/bin/python" -m realtime test "$@"
offline_status=0
wait "$offline_run" || offline_status=$?
offline_run=""
echo "=== ROS 2 Kilted: the offline tests (2 workers, idle class, beside the real-time loops) ==="
cat "$offline_log"
echo "=== ROS 2 Kilted: the offline tests: exit $offline_status after $((SECONDS - offline_t0)) s ==="
keep $offline_status
run "ROS 2 Jazzy: the ROS integration tests without the real-time loops ($jazzy_workers workers)" \
  "$jazzy/bin/python" -n "$jazzy_workers" --dist loadgroup --no-loadscope-reorder \
  -m "ros and not realtime and not kilted_only" test "$@"
# alone, last: Jazzy's 1 kHz loop needs more CPU per sample than Kilted's (docs/benchmarks.md, the budget) and
# takes most of both cores; beside the offline part, even in the idle class, it was not served
run "ROS 2 Jazzy: the real-time tests of test_ros_loop.py and test_ros_tools.py, one at a time" \
  "$jazzy/bin/python" -m realtime test/test_ros_loop.py test/test_ros_tools.py "$@"
exit $status
