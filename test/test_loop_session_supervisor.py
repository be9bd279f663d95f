"""gear_loop.session.supervisor: stopping real processes with escalation.

No ROS nodes here (test_loop_session.py runs real sessions): the processes are
plain Python children that ignore signals the way a hung node would.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from gear_loop.session import supervisor as S


#: how long a child that handles SIGINT gets to exit before the supervisor escalates, where the test says
#: it must not: a bound, not a figure under test (stop_child returns as soon as the child has exited).
#: generous, because a child in the idle scheduling class on a loaded host can take seconds to exit
#: with its grandchild
SIGINT_GRACE_S = 30.0


def _child(tmp_path: Path, code: str, name: str = "hung") -> S.Child:
    """Start ``code`` and return once it printed 'ready', after its handlers are in place (a venv's Python
    starts twice, and on a loaded machine that takes a varying time)."""
    c = S.Child(name, [sys.executable, "-c", code], tmp_path / f"{name}.log")
    c.start(dict(os.environ), tmp_path)
    deadline = time.monotonic() + 60
    while "ready" not in c.log_path.read_text():
        assert c.poll() is None, f"{name} exited {c.poll()}: {c.log_path.read_text()}"
        assert time.monotonic() < deadline, f"{name} not ready after 60 s: {c.log_path.read_text()}"
        time.sleep(0.05)
    return c


def test_sigint_is_enough_for_a_well_behaved_child(tmp_path):
    c = _child(tmp_path, "import time\ntry:\n    print('ready', flush=True)\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    print('bye')\n")
    said = []
    rc = S.stop_child(c, int_timeout=SIGINT_GRACE_S, say=said.append)
    c.close_log()
    assert rc == 0 and c.stopped_by == "SIGINT" and said == []
    assert "bye" in c.log_path.read_text()


def test_a_child_ignoring_sigint_gets_sigterm_with_a_message(tmp_path):
    c = _child(tmp_path, "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('ready', flush=True)\ntime.sleep(60)\n")
    said = []
    t0 = time.monotonic()
    rc = S.stop_child(c, int_timeout=1.0, say=said.append)
    c.close_log()
    assert rc == -signal.SIGTERM and c.stopped_by == "SIGTERM"
    assert len(said) == 1 and "did not stop within 1 s after SIGINT; sending SIGTERM" in said[0]
    assert time.monotonic() - t0 < 20  # SIGTERM after the 1 s, not after the child's 60 s sleep


def test_a_child_ignoring_everything_is_killed(tmp_path):
    code = ("import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\nprint('ready', flush=True)\ntime.sleep(60)\n")
    c = _child(tmp_path, code)
    said = []
    rc = S.stop_child(c, int_timeout=0.5, term_timeout=0.5, say=said.append)
    c.close_log()
    assert rc == -signal.SIGKILL and c.stopped_by == "SIGKILL"
    assert "sending SIGKILL" in said[-1]


def test_the_whole_process_group_is_signalled(tmp_path):
    """A child that started a grandchild: both get the SIGINT (start_new_session=True, killpg)."""
    code = ("import subprocess, sys, time\n"
            "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
            "try:\n    print(g.pid, 'ready', flush=True)\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    g.wait(5)\n")
    c = _child(tmp_path, code)
    grandchild = int(c.log_path.read_text().split()[0])
    rc = S.stop_child(c, int_timeout=SIGINT_GRACE_S, say=lambda s: None)
    c.close_log()
    assert rc == 0
    with pytest.raises(ProcessLookupError):
        os.kill(grandchild, 0)
