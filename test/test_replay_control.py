"""Replaying the displacement of a recorded lockstep session into a fresh
controller node reproduces the recorded control exactly (issue 5)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from gear_sim.recording.reader import iter_decoded


def _controls(path):
    return [msg.data for _, msg in iter_decoded(str(path), ["/gear/control"])]


def _stop(proc, timeout=15.0):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


@pytest.mark.ros
def test_replayed_displacement_into_a_fresh_controller_reproduces_the_recorded_control(ros_env, tmp_path):
    out = tmp_path / "session"
    r = subprocess.run([sys.executable, "-m", "gear_loop.cli.session", "--lockstep", "--duration", "20",
                        "--control-on", "5", "--no-report", "--out", str(out),
                        "--domain-id", ros_env["ROS_DOMAIN_ID"]],
                       env=ros_env, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-3000:]
    recorded = _controls(out / "session.mcap")
    assert len(recorded) == 2001
    assert recorded[0] == 0.0 and any(v != 0.0 for v in recorded)   # control switched on part-way

    scn = yaml.safe_load((out / "scenario.yaml").read_text())
    # the very command line the session used; a replay at rate 0.2 stretches every pause of the
    # recording five-fold, so the plant-silence watchdog must not mistake one for a lost plant
    ctl_cmd = scn["commands"]["controller"] + ["-p", "measurement_timeout:=60.0"]
    logs = tmp_path / "logs"
    logs.mkdir()
    ctl = rec = None
    try:
        ctl = subprocess.Popen(ctl_cmd, env=ros_env, start_new_session=True,
                               stdout=open(logs / "controller.log", "w"), stderr=subprocess.STDOUT)
        rec = subprocess.Popen([sys.executable, "-m", "gear_sim.nodes.record", "-o", str(tmp_path / "replayed.mcap"),
                                "/gear/control"], env=ros_env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 60
        seen = ""
        while "recording /gear/control" not in seen:      # the recorder has subscribed
            line = rec.stdout.readline()
            assert line or rec.poll() is None, seen
            seen += line
            assert time.monotonic() < deadline, seen
        rp = subprocess.run([sys.executable, "-m", "gear_sim.nodes.replay", str(out / "session.mcap"),
                             "--topics", "/gear/displacement", "--rate", "0.2", "--wait-for-subscribers", "1"],
                            env=ros_env, capture_output=True, text=True, timeout=120)
        assert rp.returncode == 0, rp.stdout + rp.stderr
        time.sleep(1.5)
    finally:
        if ctl is not None:
            _stop(ctl)
        if rec is not None:
            _stop(rec)
            rec.stdout.read()
    replayed = _controls(tmp_path / "replayed.mcap")
    assert len(replayed) == len(recorded)
    assert replayed == recorded          # bit for bit: same measurements, same observer, same order
