"""A hung child's Python stacks end up in the failure message (test_ros_peers.py helpers).

The nodes and tools register ``faulthandler`` on SIGUSR1 (gear_sim.ros.runtime.enable_stack_dumps):
the signal writes every thread's stack to stderr and the process carries on.  A child that has no
handler yet gets SIGABRT instead, which PYTHONFAULTHANDLER (set by conftest's ``ros_env``) turns
into a dump.
"""
from __future__ import annotations

import signal
import sys

import pytest

from test_ros_peers import NodeProcess, collect_stacks, controller_cmd, run_or_dump, wait_or_dump

pytestmark = pytest.mark.ros


def test_sigusr1_dumps_a_running_node_s_stacks_and_the_node_keeps_running(ros_env, python_exe, tmp_path):
    ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
    try:
        ctl.wait_for("controller ready", 60)
        dump = collect_stacks(ctl.proc, ctl.text)
        assert "SIGUSR1" in dump, dump
        assert "Current thread" in dump and 'File "' in dump, dump
        assert "run_node" in dump, dump           # where the node spins
        assert ctl.proc.poll() is None             # still running ...
        ctl.wait_for("controller ready", 5)
        assert ctl.stop(signal.SIGINT) == 0, ctl.text()[-3000:]   # ... and stops cleanly as ever
        assert "controller: stopped (SIGINT)" in ctl.text()
    finally:
        ctl.kill()


def test_wait_or_dump_puts_the_stacks_of_a_hung_child_into_the_failure_and_kills_it(ros_env, tmp_path):
    # a child that never registered SIGUSR1: SIGABRT + PYTHONFAULTHANDLER
    code = "import time\ndef stuck_here():\n    time.sleep(60)\nprint('up', flush=True)\nstuck_here()\n"
    p = NodeProcess("sleeper", [sys.executable, "-c", code], ros_env, tmp_path)
    try:
        p.wait_for("up", 30)
        with pytest.raises(AssertionError) as err:
            wait_or_dump(p.proc, 0.5, "sleeper", p.text)
        msg = str(err.value)
        assert "still running after 0.5 s" in msg and "SIGABRT" in msg, msg
        assert "stuck_here" in msg and 'File "' in msg, msg
        assert p.proc.poll() is not None
    finally:
        p.kill()


def test_run_or_dump_shows_where_a_tool_waits(ros_env, tmp_path):
    # a replay waiting for a subscriber that never comes: its SIGUSR1 dump names the waiting loop
    from test_replay_ros import make_recording

    bag = make_recording(tmp_path / "r.mcap")
    with pytest.raises(AssertionError) as err:
        run_or_dump([sys.executable, "-m", "gear_sim.cli.replay", str(bag), "--wait-for-subscribers", "1",
                     "--wait-timeout", "300"], env=ros_env, timeout=8)
    msg = str(err.value)
    assert "still running after 8 s" in msg and "SIGUSR1" in msg, msg
    assert "replay.py" in msg and "in main" in msg, msg
