"""A hung child's Python stacks end up in the failure message (ros_peers.py helpers, pytest-timeout).

The nodes and tools register ``faulthandler`` on SIGUSR1 (gear_sim.ros.runtime.enable_stack_dumps):
the signal writes every thread's stack to stderr and the process carries on.  A child that has no
handler yet gets SIGABRT instead, which PYTHONFAULTHANDLER (set by conftest's ``ros_env``) turns
into a dump.
"""
from __future__ import annotations

import os
import re
import signal
import sys
from pathlib import Path

import pytest

from ros_peers import NodeProcess, collect_stacks, controller_cmd, process_running, run_or_dump, wait_or_dump

HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.ros


def test_sigusr1_dumps_a_running_node_s_stacks_and_the_node_keeps_running(ros_env, python_exe, tmp_path):
    ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
    try:
        ctl.wait_for("controller ready", 60)
        dump = collect_stacks(ctl.proc, ctl.text)
        assert "SIGUSR1" in dump, dump
        # faulthandler heads a thread's stack "Current thread 0x..." when the signal finds it holding
        # the GIL, and "Thread 0x..." otherwise: either is the node's stack
        assert re.search(r"(Current thread|Thread) 0x[0-9a-f]+", dump) and 'File "' in dump, dump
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


def test_a_test_that_outlives_pytest_timeout_reports_its_children_s_stacks_and_kills_them(ros_env, tmp_path):
    """pytest-timeout (pytest.ini) ends a hung test; conftest first puts the stacks of every child it started
    into the failure report, then kills them."""
    (tmp_path / "test_hangs.py").write_text(
        "import os, sys, time\n"
        "from ros_peers import NodeProcess\n"
        "def test_hangs(tmp_path):\n"
        "    code = 'import time\\ndef child_waits_here():\\n    time.sleep(120)\\nprint(\"up\", flush=True)\\n"
        "child_waits_here()\\n'\n"
        "    p = NodeProcess('sleeper', [sys.executable, '-c', code], dict(os.environ), tmp_path)\n"
        "    p.wait_for('up', 30)\n"
        "    (tmp_path.parent / 'child.pid').write_text(str(p.pid))\n"
        "    time.sleep(120)\n")
    env = dict(ros_env, PYTHONPATH=os.pathsep.join([str(HERE), ros_env["PYTHONPATH"]]))
    r = run_or_dump([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-p", "conftest", "-o", "timeout=6",
                     "-o", "addopts=", "--rootdir", str(tmp_path), "--basetemp", str(tmp_path / "t"),
                     str(tmp_path / "test_hangs.py")], timeout=90, env=env, cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out[-4000:]
    assert "Timeout" in out and "children's stacks at the timeout" in out, out[-4000:]
    assert "sleeper" in out and "child_waits_here" in out and 'File "' in out, out[-4000:]
    pid = int(next((tmp_path / "t").glob("**/child.pid")).read_text())
    assert not process_running(pid)
