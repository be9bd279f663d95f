"""Replaying the displacement of a recorded lockstep session into a fresh
controller node reproduces the recorded control exactly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from gear_sim.storage.reader import iter_decoded


def _controls(path):
    """The recorded controls in the order the controller published them (its sequence numbers: a recorder
    can get some late, after newer ones, and log them so)."""
    got = [(m.sequence, msg.data) for m, msg in iter_decoded(str(path), ["/gear/control"])]
    assert all(seq > 0 for seq, _ in got)
    return [v for _, v in sorted(got)]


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
    # recording five-fold, so the plant-silence watchdog must not mistake one for a lost plant; and
    # the replay sends the recording's bursts (20 and more measurements within a few ms), which a
    # KEEP_LAST 10 queue loses whenever the controller is descheduled meanwhile: keep them all
    ctl_cmd = scn["commands"]["controller"] + ["-p", "measurement_timeout:=60.0",
                                               "-p", "measurement_queue_depth:=0"]
    logs = tmp_path / "logs"
    logs.mkdir()
    ctl = rec = None
    try:
        ctl = subprocess.Popen(ctl_cmd, env=ros_env, start_new_session=True,
                               stdout=open(logs / "controller.log", "w"), stderr=subprocess.STDOUT)
        rec = subprocess.Popen([sys.executable, "-m", "gear_sim.cli.record", "-o", str(tmp_path / "replayed.mcap"),
                                "/gear/control"], env=ros_env, start_new_session=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 60
        seen = ""
        while "recording /gear/control" not in seen:      # the recorder has subscribed
            line = rec.stdout.readline()
            assert line or rec.poll() is None, seen
            seen += line
            assert time.monotonic() < deadline, seen
        # in the order the plant sent them: the recorder may have got some late (samples the reliable protocol
        # repaired arrive after newer ones), and in log order the controller would take those out of order
        rp = subprocess.run([sys.executable, "-m", "gear_sim.cli.replay", str(out / "session.mcap"),
                             "--topics", "/gear/displacement", "--rate", "0.2", "--wait-for-subscribers", "1",
                             "--message-order", "sent"],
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
    # what to look at if they differ: the replayed controller's counts (a measurement lost on the way, a
    # correction it was told of) and the session plant's (a lockstep timeout, an applied input it reported)
    from ros_peers import final_stats
    why = {"replayed controller": final_stats((logs / "controller.log").read_text()),
           "session plant": final_stats((out / "logs" / "plant.log").read_text()),
           "session controller": final_stats((out / "logs" / "controller.log").read_text()),
           "first difference": next((i for i, (a, b) in enumerate(zip(replayed, recorded)) if a != b), None)}
    assert len(replayed) == len(recorded), str(why)
    assert replayed == recorded, str(why)     # bit for bit: same measurements, same observer, same order


# --------------------------------------------------------------------------- readers stopped for a while
N_BURST = 1500            # measurements replayed, 1 ms apart: 1.5 s
STALL_S = 0.15            # each reader is stopped (SIGSTOP) this long while they arrive


def _burst_recording(path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from gear_sim.qos import QosRecord, to_yaml
    from gear_sim.storage.writer import McapSessionWriter

    w = McapSessionWriter(path)
    d = w.add_channel("/gear/displacement", "std_msgs/msg/Float64", offered_qos_profiles=to_yaml([QosRecord()]))
    t0 = 1_700_000_000_000_000_000
    for k in range(N_BURST):
        t = t0 + k * 1_000_000
        w.write(d, serialize_message(Float64(data=1.2 + 1e-4 * k)), t, t)
    w.close()
    return path


def _stall(pid: int, seconds: float) -> None:
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.parametrize("depth", [0, 10])
def test_a_reader_stopped_for_150_ms_loses_no_replayed_measurement_or_control(ros_env, python_exe, tmp_path, depth):
    """replay -> controller -> recorder while first the controller, then the recorder is stopped for
    150 ms (SIGSTOP: what a descheduled process looks like, only longer and on purpose).

    With ``measurement_queue_depth:=0`` (KEEP_ALL, what a replay into a controller needs) every
    measurement is answered and every control recorded.  With the real-time loop's KEEP_LAST 10 the
    controller's queue overflows while it is stopped (the middleware's receive thread keeps filling
    it), and the oldest measurements are gone: the mechanism behind the missing controls.  The
    recorder (queue depth 1000) loses nothing either way.
    """
    from ros_peers import NodeProcess, controller_cmd, final_stats, wait_or_dump

    bag = _burst_recording(tmp_path / "burst.mcap")
    out = tmp_path / "controls.mcap"
    ctl = rec = rp = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"measurement_queue_depth": depth,
                                                                    "measurement_timeout": 60.0}),
                          ros_env, tmp_path)
        rec = NodeProcess("recorder", [python_exe, "-m", "gear_sim.cli.record", "-o", str(out), "/gear/control"],
                          ros_env, tmp_path)
        ctl.wait_for("controller ready", 60)
        rec.wait_for("recording /gear/control", 60)
        rp = subprocess.Popen([python_exe, "-m", "gear_sim.cli.replay", str(bag), "--wait-for-subscribers", "1",
                               "--delay", "1.0"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, start_new_session=True)
        replay_log = ""
        while "gear-replay: playing" not in replay_log:  # the first message goes out now
            line = rp.stdout.readline()
            assert line, replay_log
            replay_log += line
        time.sleep(0.3)
        _stall(ctl.pid, STALL_S)
        time.sleep(0.3)
        _stall(rec.pid, STALL_S)
        replay_log += rp.stdout.read()
        assert wait_or_dump(rp, 60, "replay", lambda: replay_log) == 0, replay_log
        assert f"published {N_BURST} messages" in replay_log, replay_log
        time.sleep(1.0)
        assert ctl.stop(signal.SIGINT) == 0, ctl.text()[-3000:]
        assert rec.stop(signal.SIGINT) == 0, rec.text()[-3000:]
    finally:
        for p in (ctl, rec):
            if p is not None:
                p.kill()
        if rp is not None and rp.poll() is None:
            os.killpg(rp.pid, signal.SIGKILL)
            rp.wait(5)
    received = final_stats(ctl.text())["meas_received"]
    recorded = _controls(out)
    assert len(recorded) == final_stats(ctl.text())["controls_published"], "the recorder lost controls"
    if depth == 0:
        assert received == N_BURST
        assert len(recorded) == N_BURST
    else:
        assert received < N_BURST, "KEEP_LAST 10 survived a 150 ms stop at 1000 measurements/s?"
