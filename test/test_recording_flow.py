"""Lockstep flow control: a real plant and controller (lockstep) wait for a real recorder's reported progress
(gear/recorder/progress) instead of running at a fixed capped pace, and stop waiting for a recorder that
stopped reporting.  The recorder here is a peer process that holds its progress on purpose."""
from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import pytest

from ros_peers import NodeProcess, controller_cmd, final_stats, plant_cmd

pytestmark = pytest.mark.ros

PEERS = str(Path(__file__).resolve().parent / "test_recording_peers.py")


def _run(ros_env, python_exe, tmp_path, *, n, lag, hold_seq, hold_s, timeout_s, lossless=True):
    out = tmp_path / "slow.json"
    rec = plant = ctl = None
    try:
        rec = NodeProcess("slow_recorder", [python_exe, PEERS, "slow-recorder", "--hold-seq", str(hold_seq),
                                            "--hold-s", str(hold_s), "--samples", str(n), "--out", str(out)],
                          ros_env, tmp_path)
        rec.wait_for("slow recorder ready", 30)
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "lockstep": True, "omega": 1.6, "max_samples": n, "wait_for_subscriptions": 2,
            "lockstep_recorder_lag": lag, "lockstep_recorder_timeout": timeout_s}), ros_env, tmp_path)
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        assert plant.wait(120) == 0, plant.text()[-3000:]
        if lossless:
            assert rec.wait(60) == 0, rec.text()[-3000:]  # it leaves once it has all n
        else:
            time.sleep(1.0)  # what is still queued
            assert rec.stop(signal.SIGTERM) == 0, rec.text()[-3000:]
        assert ctl.stop() == 0
        return json.loads(out.read_text()), plant.text()
    finally:
        for p in (plant, ctl, rec):
            if p is not None:
                p.kill()


def test_the_lockstep_plant_waits_for_the_recorder_instead_of_losing_its_messages(ros_env, python_exe, tmp_path):
    """While the recorder reports 100 taken, the plant runs exactly lag samples ahead and waits there;
    once it reports again, the loop runs to the end and the recorder gets every message."""
    n, lag, hold = 3000, 40, 100
    got, text = _run(ros_env, python_exe, tmp_path, n=n, lag=lag, hold_seq=hold, hold_s=2.0, timeout_s=30.0)
    assert got["held_max"] == hold + lag + 1, got  # published seq 141: 141 - 100 > 40, so it waits before 142
    assert got["count"] == n
    assert "no longer waiting" not in text
    assert final_stats(text)["samples"] == n


def test_a_recorder_that_stops_reporting_does_not_stall_the_loop_for_ever(ros_env, python_exe, tmp_path):
    n, lag, hold = 2000, 40, 100
    got, text = _run(ros_env, python_exe, tmp_path, n=n, lag=lag, hold_seq=hold, hold_s=30.0, timeout_s=1.0,
                     lossless=False)
    # it gave up waiting after 1 s and ran to the end (uncapped from then on: a Python subscriber that
    # cannot keep up may then lose some, which is why a recorder reports its progress at all)
    assert final_stats(text)["samples"] == n
    assert got["count"] > hold + lag and got["count"] > 0.5 * n, got
    assert "reported no progress on gear/recorder/progress for lockstep_recorder_timeout = 1 s" in text
    assert "no longer waiting for it" in text
