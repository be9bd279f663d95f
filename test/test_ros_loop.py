"""The ROS 2 closed loop: the real plant and controller nodes as separate processes over DDS.

Each test has its own ROS_DOMAIN_ID and LOCALHOST discovery (conftest.ros_env).
Checked: lockstep equals the offline closed loop to the last bit; the loop
closes and keeps the teeth in mesh in the chaotic band in real time; run-time
parameter changes are validated and take effect; and each fault of the issue
(controller gone, plant gone, garbage measurements and controls, actuator
clamp) behaves as stated; SIGINT and SIGTERM give exit status 0 with final
statistics.
"""
from __future__ import annotations

import json
import math
import re
import signal
import time

import numpy as np
import pytest

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_sim.params import GearParams

from ros_peers import (HostLoad, NodeProcess, assert_served, controller_cmd, final_stats, plant_cmd, probe_cmd,
                            probe_result)

pytestmark = pytest.mark.ros


def _kill_all(*procs):
    for p in procs:
        if p is not None:
            p.kill()


def test_lockstep_equals_offline_closed_loop_and_teeth_stay_in_mesh(ros_env, python_exe, tmp_path):
    """Lockstep between two processes = gear_adrc.closed_loop.simulate, 6000 samples, with noise."""
    n, on = 6000, 10.0
    traj = tmp_path / "traj.npz"
    probe = ctl = plant = None
    try:
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {"gear/plant_state": "array", "gear/observer_state": "array", "gear/control": "float"},
            "actions": [{"do": "wait_publishers", "topics": ["gear/plant_state"]},
                        {"do": "wait_messages", "topic": "gear/plant_state", "n": n, "timeout": 60.0, "idle": 1.0},
                        {"do": "sleep", "s": 0.3}]}, tmp_path), ros_env, tmp_path)
        probe.wait_for("probe ready", 30)
        # the plant waits for a controller; start that once the probe hears the plant (as gear-sim session
        # does with its recorder), so that the probe is subscribed before the first sample; and, as the
        # session's plant does, for the probe's subscriptions to the controller's topics (a loaded machine
        # discovers the controller's publisher late: the probe then got none of its observer_state)
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "lockstep": True, "omega": 1.6, "max_samples": n, "noise_std": 0.002, "noise_seed": 11,
            "wait_for_recorder": True, "wait_for_state_subscriptions": 1, "trajectory_file": str(traj),
            # paced, so that the Python probe keeps up with both state topics (unpaced, a lockstep loop
            # outruns it and it keeps only what its KEEP_LAST 100 queues hold)
            "lockstep_max_rate_hz": 1000.0}),
            ros_env, tmp_path)
        probe.wait_for("probe matched", 30)
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"enable_time": on}), ros_env, tmp_path)
        assert plant.wait(90) == 0, plant.text()[-3000:]
        probe.wait(60)
        assert ctl.stop(signal.SIGINT) == 0
        p_text, c_text = plant.text(), ctl.text()
    finally:
        _kill_all(plant, ctl, probe)

    ref = simulate(GearParams(omega=1.6), ControllerConfig(enable_time=on), n, noise_std=0.002, noise_seed=11)
    got = np.load(traj)
    assert len(got["t"]) == n
    for c in ("t", "y", "x1", "x2", "x3", "v"):
        diff = np.max(np.abs(got[c] - getattr(ref, c)[:n]))
        assert diff <= 1e-9, (c, diff)
    # control does something: before it, the teeth separate (chaos, band 4); after the switch-on
    # transient (about 13 time units offline), they stay in mesh
    t, u = got["t"], got["x1"]
    assert u[t < on].min() < 1.0
    assert u[t > on + 20.0].min() > 1.0
    assert np.std(got["v"][t > on]) > 0.05

    stats = final_stats(p_text)
    assert stats["samples"] == n and stats["misses"] == 0 and stats["controls_received"] == n
    assert final_stats(c_text)["ctl_samples"] == n
    assert "final statistics" in c_text

    # what went over the topics: labelled arrays with the same numbers.  (A Python subscriber slower
    # than the lockstep loop loses samples beyond the KEEP_LAST 100 queue: docs/ros.md, QoS.)
    rec = probe_result(tmp_path)["records"]
    ps, obs = rec["gear/plant_state"], rec["gear/observer_state"]
    assert len(ps) >= 500 and len(obs) >= 500, (len(ps), len(obs))
    assert ps[0]["label"] == "t,x1,x2,x3,v" and obs[0]["label"] == "t,z1,z2,z3,v"
    rows = np.array([m["data"] for m in ps])
    k = np.rint(rows[:, 0] / 0.01).astype(int)
    np.testing.assert_array_equal(rows[:, 1], ref.x1[k])
    np.testing.assert_array_equal(rows[:, 4], ref.v[k])
    orows = np.array([m["data"] for m in obs])
    ko = np.rint(orows[:, 0] / 0.01).astype(int)
    np.testing.assert_array_equal(orows[:, 3], ref.z3[ko])
    np.testing.assert_array_equal(orows[:, 4], ref.v_cmd[ko])


def test_the_plant_starts_only_once_its_state_readers_are_matched(ros_env, python_exe, tmp_path):
    """wait_for_state_subscriptions: sample 0 waits until gear/plant_state has that many matched readers,
    so a reader that DDS discovers late still gets the state from the first sample."""
    n = 200
    ctl = plant = probe = None
    try:
        # the controller does not subscribe to gear/plant_state (its applied input comes on gear/plant/applied_input)
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "lockstep": True, "omega": 1.6, "max_samples": n, "lockstep_max_rate_hz": 200.0,
            "wait_for_state_subscriptions": 1}), ros_env, tmp_path)
        # the controller is there, the state has no reader: the plant waits and says for what
        text = plant.wait_for(r"1 publisher\(s\) of gear/control; matched subscriptions of gear/displacement 1 of 1, "
                              r"of gear/plant_state 0 of 1", 60)
        assert "controller connected" not in text and plant.proc.poll() is None
        assert "still waiting for the recorder (" in text  # by role: the state's reader, not the controller
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {"gear/plant_state": "array"},
            "actions": [{"do": "wait_messages", "topic": "gear/plant_state", "n": n, "timeout": 60.0,
                         "idle": 3.0}]}, tmp_path), ros_env, tmp_path)
        assert plant.wait(90) == 0, plant.text()[-3000:]
        assert probe.wait(90) == 0, probe.text()[-3000:]
        assert ctl.stop(signal.SIGINT) == 0
    finally:
        _kill_all(plant, ctl, probe)
    rows = probe_result(tmp_path)["records"]["gear/plant_state"]
    # every state from sample 0 on: the probe's reader was matched before the first sample
    assert [int(round(r["data"][0] / 0.01)) for r in rows] == list(range(n))


def test_a_plant_waiting_for_its_recorder_says_so_by_role(ros_env, python_exe, tmp_path):
    """The launch's wiring with the recorder gone: the plant names the recorder as what it waits for, not the
    controller, and at startup_timeout gives up (exit status 1) saying what was missing."""
    ctl = plant = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "lockstep": True, "wait_for_controller": True, "wait_for_subscriptions": 2, "wait_for_recorder": True,
            "startup_timeout": 12.0}), ros_env, tmp_path)
        assert plant.wait(60) == 1
        text = plant.text()
        assert ctl.stop(signal.SIGINT) == 0
    finally:
        _kill_all(plant, ctl)
    notes = re.findall(r"still waiting for (.*?) \(\d+ s\): (\d+) publisher\(s\) of gear/control", text)
    assert notes and notes[-1] == ("the recorder", "1"), text[-3000:]  # the controller is there
    assert "matched subscriptions of gear/displacement 1 of 2" in text
    assert "the loop did not connect within startup_timeout = 12 s: missing the recorder (1 publisher(s)" in text


#: attempts of the real-time loop test: the physics is asserted on a run that the machine served
REALTIME_ATTEMPTS = 5
#: ... but it stops after the first this many if the host served none of them (steal, a late tick): on
#: a host that steals CPU more attempts only cost time before the same skip
HOST_STARVED_IN_A_ROW = 3
#: a run not served counts as the host's doing when the hypervisor took this share of the CPUs ...
HOST_STEAL_FRACTION = 0.05
#: ... or when the plant's own tick, which does nothing but its sample, was this late at p99 (two
#: periods) while its work per tick stayed what a served run has (p50 145-230 us; at most this)
HOST_TICK_LATE_P99_US = 2000.0
PLANT_WORK_P50_US = 400.0
#: ... or when the plant did not keep its rate (a plant descheduled for 150 ms skips the ticks it missed)
HOST_RATE_FRACTION = 0.95


def _realtime_run(ros_env: dict, python_exe: str, workdir) -> tuple[str, str]:
    """One real-time run at 1000 Hz, control on at t = 10, for 4 s of wall time.

    Asserts what holds however the machine scheduled the loop: real time kept, the statistics and the
    trajectory agree, clean SIGTERM/SIGINT exits. Then returns ``(what happened, verdict)``, verdict
    ``"served"``, ``"host"`` (not served, and the machine says why: steal, or the plant's own tick late
    while its work was normal) or ``"loop"`` (not served on a machine that ran the plant on time). Served: no
    fail-safe episode, no control older than ``hold_samples`` (30, so none decayed) and at most 40 % of
    the controls late, at least 75 % of the samples answered, and over 500 samples after t = 32; then
    the teeth are asserted in mesh. The offline loop, the plant's hold policy
    and the paper's gains, stays above 0.97 at 20-80 % of the controls late one sample at a time and
    above 0.94 at 43-67 % late in runs of three (four seeds each, t > 32), so a run with more than that,
    or with the controller silent for a control_timeout, says nothing of the controller's physics.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    traj = workdir / "rt.npz"
    ctl = plant = None
    load = HostLoad()
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"enable_time": 10.0}), ros_env, workdir)
        plant = NodeProcess("plant", plant_cmd(python_exe, {
            "rate_hz": 1000.0, "omega": 1.6, "wait_for_controller": True, "trajectory_file": str(traj)}),
            ros_env, workdir)
        plant.wait_for(r"controller connected", 30)
        t0 = time.monotonic()
        time.sleep(4.0)
        assert plant.stop(signal.SIGTERM) == 0
        wall = time.monotonic() - t0
        host = load.report()
        assert ctl.stop(signal.SIGINT) == 0
        p_text, c_text = plant.text(), ctl.text()
    finally:
        _kill_all(plant, ctl)
    got = np.load(traj)
    t, u, v = got["t"], got["x1"], got["v"]
    answered = got["answered"][t >= 10.0] > 0.5
    gap = _longest_run(~answered)
    miss_frac = 1.0 - float(answered.mean())
    s = final_stats(p_text)
    late = t > 32.0
    why = (f"longest run of late controls {gap} samples, {100 * miss_frac:.1f} % late, fail-safe episodes "
           f"{s['failsafe_events']:g}, u min after t = 32: {u[late].min():.3f}\n{host}\n"
           f"plant: {p_text[-1500:]}\ncontroller: {c_text[-800:]}")
    # real time: about 1000 samples per wall second (4 s -> t ~ 40)
    assert 0.7 * wall * 1000 < len(t) < 1.2 * wall * 1000 + 1000, why
    assert 500 < s["rate"] < 1010, why
    assert u[t < 10.0].min() < 1.0, why      # uncontrolled chaos separates the teeth
    assert np.all(v[t < 10.0 - 1e-9] == 0.0) and np.abs(v[t > 12.0]).max() > 0.05, why
    assert s["misses"] >= int(miss_frac * answered.size), why
    # the plant's policy, sample by sample: a valid control at most hold_samples = 30 periods old is held,
    # an older one decays (counted), and after control_timeout = 0.1 s (100 periods) the fail-safe applies
    # zero (counted; also before the first control, whose age is nan)
    age = got["control_age"]
    assert int(np.count_nonzero((age > 30.0) & (age <= 100.0))) == s["decayed_samples"], why
    assert int(np.count_nonzero(age > 100.0)) <= s["failsafe_samples"], why
    assert p_text.count("applying zero control (fail-safe)") == s["failsafe_events"], why
    assert "plant: stopped (SIGTERM)" in p_text and "tick jitter" in p_text, why
    assert "controller: stopped (SIGINT)" in c_text, why
    assert_served(s, min_fraction=0.0, why=p_text[-1500:])  # every displacement accounted for
    if (s["failsafe_events"] > 0 or s["decayed_samples"] > 0 or miss_frac > 0.4
            or s["controls_received"] < 0.75 * s["samples"] or late.sum() <= 500):
        assert "tick_p99" in s and "work_p50" in s, why
        machine_at_fault = load.steal_fraction >= HOST_STEAL_FRACTION or s["rate"] < HOST_RATE_FRACTION * 1000.0 or (
            s["tick_p99"] >= HOST_TICK_LATE_P99_US and s["work_p50"] <= PLANT_WORK_P50_US)
        return why, "host" if machine_at_fault else "loop"
    assert np.isfinite(age[t >= 10.0]).all(), why
    # controlled: in mesh.  The paper's loop holds the teeth only 0.011 above contact (u min 1.011 offline,
    # every control on time), so a machine that makes many controls late (17-22 % late at 1 kHz,
    # runs of 25-45) can part them a little: the offline loop with 20-40 % of the controls one to
    # twenty samples stale reaches u min 0.95-0.98 (uncontrolled, this band goes to 0.33).  So: strictly
    # in mesh when at most 5 % came late (a quiet machine: about 1 %), and otherwise no impact (u > 0.9).
    if gap <= 30 and miss_frac <= 0.05:
        assert u[late].min() > 1.0, why
    else:
        assert u[late].min() > 0.9, why
    return why, "served"


@pytest.mark.realtime
def test_realtime_loop_closes_in_the_chaotic_band(ros_env, python_exe, tmp_path):
    """Real time at 1000 Hz, control on at t = 10: in mesh after it; SIGTERM/SIGINT exit 0 with statistics.

    A run not served (the controller silent for a control_timeout, controls decayed, over 40 % late or
    under 75 % answered: a busy host's neighbours can make most controls late) is
    reported and run again, up to REALTIME_ATTEMPTS times, 3 s apart (or only HOST_STARVED_IN_A_ROW, if the
    host served none of them). None served: a failure if in any
    of them the machine ran the plant on time (the loop's own lateness); a skip, with every attempt's
    figures, if in every one the machine itself did not run the plant in real time (CPU steal, the
    plant's own tick p99 milliseconds late, or the plant short of its rate), where the
    mesh says nothing of the loop.
    """
    starved, verdicts = [], []
    for attempt in range(REALTIME_ATTEMPTS):
        why, verdict = _realtime_run(ros_env, python_exe, tmp_path / f"attempt{attempt}")
        if verdict == "served":
            if starved:
                print(f"served at attempt {attempt + 1}; not served before:\n" + "\n".join(starved))
            return
        starved.append(f"attempt {attempt + 1} ({verdict}): {why}")
        verdicts.append(verdict)
        if verdicts == ["host"] * HOST_STARVED_IN_A_ROW:
            break  # the skip, sooner (a run the loop itself failed keeps all the attempts)
        time.sleep(3.0)
    text = "\n\n".join(starved)
    if "loop" in verdicts:
        pytest.fail(f"none of {len(verdicts)} real-time runs was served, and in some the machine ran the "
                    f"plant on time:\n{text}")
    pytest.skip(f"the machine did not run the plant in real time in any of {len(verdicts)} runs (steal >= "
                f"{100 * HOST_STEAL_FRACTION:g} %, the plant's tick p99 >= {HOST_TICK_LATE_P99_US:g} us late or its "
                f"rate under {100 * HOST_RATE_FRACTION:g} %); "
                f"the bookkeeping held in each:\n{text}")


def test_runtime_parameter_changes_are_validated_and_take_effect(ros_env, python_exe, tmp_path):
    ctl = plant = probe = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 200.0, "omega": 1.6,
                                                           "wait_for_controller": True}), ros_env, tmp_path)
        plant.wait_for(r"controller connected", 30)
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {"gear/observer_state": "array", "gear/plant_state": "array"},
            "actions": [
                {"do": "wait_messages", "topic": "gear/observer_state", "n": 50},
                # and the plant's states (a loaded machine may match this reader seconds late)
                {"do": "wait_messages", "topic": "gear/plant_state", "n": 50},
                {"do": "set", "node": "plant", "values": {"omega": -1.0}},
                {"do": "set", "node": "plant", "values": {"h": 0.02}},
                {"do": "set", "node": "controller", "values": {"beta1": 500.0}},
                {"do": "set", "node": "controller", "values": {"observer": "kalman"}},
                {"do": "set", "node": "controller", "values": {"enabled": False}},
                {"do": "sleep", "s": 0.5},
                {"do": "set", "node": "plant", "values": {"omega": 0.8}},
                {"do": "sleep", "s": 0.5},
            ]}, tmp_path), ros_env, tmp_path)
        assert probe.wait(60) == 0, probe.text()
        assert plant.stop(signal.SIGINT) == 0
        assert ctl.stop(signal.SIGTERM) == 0
        p_text, c_text = plant.text(), ctl.text()
    finally:
        _kill_all(probe, plant, ctl)
    res = probe_result(tmp_path)
    sets = [a for a in res["actions"] if a["do"] == "set"]
    outcome = [(a["node"], list(a["values"])[0], a["results"][0]["successful"], a["results"][0]["reason"])
               for a in sets]
    assert outcome[0][:3] == ("plant", "omega", False) and "omega" in outcome[0][3]
    assert outcome[1][:3] == ("plant", "h", False) and "read-only" in outcome[1][3]
    assert outcome[2][:3] == ("controller", "beta1", False) and "beta1*h must be <= 2" in outcome[2][3]
    assert outcome[3][:3] == ("controller", "observer", False) and "kalman" in outcome[3][3]
    assert outcome[4][2] and outcome[5][2], outcome
    # enabled = false takes effect at the next sample: the controller names it, and from that
    # sample on v = 0 exactly, while every earlier sample of the controlled run had v != 0 somewhere.
    # (The sample is the controller's word, not the probe's count of messages when the reply
    # arrived: under load the reply and the observer states reach the probe in any order.)
    obs = res["records"]["gear/observer_state"]
    n_off = sets[4]["n_before"]["gear/observer_state"]
    v = [m["data"][4] for m in obs]
    t = [m["data"][0] for m in obs]
    assert any(x != 0.0 for x in v[:n_off])
    t_off = float(re.findall(r"configuration in force from the sample at t = (\S+)", c_text)[-1])
    first_zero = next(i for i in range(len(v)) if t[i] >= t_off - 1e-9)
    assert first_zero >= n_off - 20  # not before the probe asked for it
    assert len(v) - first_zero > 50
    assert v[first_zero - 1] != 0.0 and all(x == 0.0 for x in v[first_zero:])
    # the plant applies what arrives: from some sample after the request on, 0 for good (the plant's
    # time base is its own: the controller's t lags it by the measurements it never received)
    ps = [m["data"][4] for m in res["records"]["gear/plant_state"]]
    n_ps = sets[4]["n_before"]["gear/plant_state"]
    assert any(x != 0.0 for x in ps[:n_ps]), (len(ps), n_ps, res["actions"][:2])
    last_nonzero = max(i for i, x in enumerate(ps) if x != 0.0)
    assert last_nonzero >= n_ps - 20 and len(ps) - last_nonzero > 50
    assert "in force from sample" in p_text and "omega = 0.8" in p_text
    assert "accepted, in force from the next sample: enabled = False" in c_text


@pytest.mark.realtime
def test_controller_gone_plant_fails_safe_then_resumes(ros_env, python_exe, tmp_path):
    ctl = ctl2 = plant = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 500.0, "omega": 1.6,
                                                           "control_timeout": 0.1, "wait_for_controller": True}),
                            ros_env, tmp_path)
        plant.wait_for(r"controller connected", 30)
        time.sleep(1.0)
        ctl.send(signal.SIGKILL)  # a crash, no goodbye
        ctl.proc.wait(5)
        plant.wait_for(r"fail-safe", 5)
        time.sleep(1.0)
        assert plant.proc.poll() is None  # keeps running
        ctl2 = NodeProcess("controller2", controller_cmd(python_exe, {}), ros_env, tmp_path)
        plant.wait_for(r"control is back", 30)
        time.sleep(0.5)
        assert plant.stop(signal.SIGINT) == 0
        assert ctl2.stop(signal.SIGINT) == 0
        text = plant.text()
    finally:
        _kill_all(plant, ctl, ctl2)
    # one warning per episode, not per sample, and every episode ended by the control's return; the
    # controller's crash makes the long one (over 1 s at 500 Hz, with the second controller's start).
    # A host that holds the loop back for more than control_timeout adds short ones, by design (a host
    # stealing CPU time can add an episode of a few tens of samples)
    s = final_stats(text)
    episodes = [int(n) for n in re.findall(r"control is back at t = \S+ after (\d+) fail-safe sample", text)]
    assert text.count("applying zero control (fail-safe)") == s["failsafe_events"] == len(episodes) >= 1, episodes
    assert max(episodes) > 300 and s["failsafe_samples"] >= max(episodes), (episodes, s["failsafe_samples"])
    c2 = final_stats(ctl2.text())
    assert c2["ctl_samples"] > 100


#: samples of the second plant in test_plant_gone_controller_watchdog_then_reinitialises
P2_SAMPLES = 1000


@pytest.mark.realtime
def test_plant_gone_controller_watchdog_then_reinitialises(ros_env, python_exe, tmp_path):
    ctl = p1 = p2 = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"measurement_timeout": 0.3}),
                          ros_env, tmp_path)
        p1 = NodeProcess("plant1", plant_cmd(python_exe, {"rate_hz": 500.0, "max_samples": 400,
                                                          "wait_for_controller": True}), ros_env, tmp_path)
        assert p1.wait(30) == 0, p1.text()
        ctl.wait_for(r"no measurement for", 5)
        # a plant started within a second or two of the last one leaving is often matched both ways but
        # gets no control for about 1.1 s more (Fast DDS, with the default transports and with UDP alone:
        # it takes the participant ID of the plant that left; docs/ros.md); with wait_for_controller it
        # waits for the answer to y_0 before its clock starts, so it is served from sample 0
        time.sleep(0.3)
        # 2 s of samples: a stall of the machine for a tenth of a second leaves most of them served
        p2 = NodeProcess("plant2", plant_cmd(python_exe, {"rate_hz": 500.0, "max_samples": P2_SAMPLES,
                                                          "wait_for_controller": True}), ros_env, tmp_path)
        assert p2.wait(30) == 0, p2.text()
        p2_text = p2.text()
        # a trip when each plant left; one more if plant 2's first answer took longer than the timeout
        # (0.3 s), which the controller sees as a pause of the same plant (its samples go on: no reset)
        m = re.search(r"the first answer took ([\d.]+) s", p2_text)
        waited = float(m.group(1)) if m else 0.0
        trips = (2,) if waited < 0.25 else (3,) if waited > 0.45 else (2, 3)
        ctl.wait_for(r"measurements are back: observer re-initialised", 5)
        ctl.wait_for(r"no measurement for", 5, count=min(trips))
        if len(trips) > 1:
            time.sleep(0.5)  # the trip after plant 2 left, whichever count it has
        assert ctl.stop(signal.SIGTERM) == 0
        text = ctl.text()
    finally:
        _kill_all(ctl, p1, p2)
    s = final_stats(text)
    assert s["resets"] == 1 and s["watchdog_trips"] in trips, (s, waited, text[-3000:])
    if s["watchdog_trips"] == 3:
        assert "the plant's samples continuing where they stopped" in text, text[-3000:]
    # one control per measurement; (nearly) every sample of both plants arrived
    n = 400 + P2_SAMPLES
    assert s["controls_published"] == s["meas_received"] and 0.95 * n <= s["meas_received"] <= n
    p2s = final_stats(p2_text)
    assert p2s["samples"] == P2_SAMPLES
    assert_served(p2s, why=p2_text[-3000:] + "\n" + text[-3000:])


def test_a_waiting_plant_starts_its_clock_with_the_first_answer(ros_env, python_exe, tmp_path):
    """wait_for_controller: matched both ways, the plant still waits for the answer to y_0 before its clock
    starts (a slow controller here: the probe answers 1 s late, then never again); y_0 is served, the
    simulation did not move meanwhile, and the wait is no loop latency."""
    plant = probe = None
    try:
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {"gear/displacement": "float"},
            "publish_topics": ["gear/control"],
            "actions": [{"do": "wait_publishers", "topics": ["gear/displacement"]},
                        {"do": "wait_subscribers", "topic": "gear/control"},
                        {"do": "wait_messages", "topic": "gear/displacement", "n": 1, "timeout": 30},
                        {"do": "sleep", "s": 1.0},
                        {"do": "wait_messages", "topic": "gear/displacement", "n": 1, "timeout": 1},
                        {"do": "publish", "topic": "gear/control", "values": [0.25], "gap": 0.0},
                        {"do": "wait_messages", "topic": "gear/displacement", "n": 40, "timeout": 20}]},
            tmp_path), ros_env, tmp_path)
        probe.wait_for("probe ready", 30)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 200.0, "max_samples": 40,
                                                            "wait_for_controller": True}), ros_env, tmp_path)
        assert probe.wait(60) == 0, probe.text()
        assert plant.wait(30) == 0, plant.text()
        text = plant.text()
    finally:
        _kill_all(plant, probe)
    counts = [a["n"] for a in probe_result(tmp_path)["actions"] if a["do"] == "wait_messages"]
    assert counts == [1, 1, 40], counts  # y_0 alone for the second the answer took, then the clock ran
    m = re.search(r"the first answer took ([\d.]+) s", text)
    assert m and float(m.group(1)) >= 0.9, text[-3000:]
    s = final_stats(text)
    assert s["samples"] == 40 and s["controls_received"] == 1
    assert s["misses"] == 39, text[-3000:]  # sample 0 was served; the probe answered nothing after it
    assert "(0 matched)" in text, text[-3000:]  # the wait is not a round trip of the loop


def measuring_probe(*actions: dict) -> dict:
    """A probe standing in for the plant before a controller: it records the control and the observer
    state, publishes measurements, and runs ``actions`` once both sides are matched."""
    return {"record": {"gear/control": "float", "gear/observer_state": "array"},
            "publish_topics": ["gear/displacement"],
            "actions": [{"do": "wait_publishers", "topics": ["gear/control", "gear/observer_state"]},
                        {"do": "wait_subscribers", "topic": "gear/displacement"}, *actions]}


def test_garbage_measurements_are_rejected_and_the_last_control_held(ros_env, python_exe, tmp_path):
    ctl = probe = None
    values = [1.2, 1.21, float("nan"), 1.22, float("inf"), 5e6, -float("inf"), 1.23, 1.24]
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), ros_env, tmp_path)
        probe = NodeProcess("probe", probe_cmd(python_exe, measuring_probe(
            {"do": "publish", "topic": "gear/displacement", "values": values, "gap": 0.05},
            {"do": "wait_messages", "topic": "gear/control", "n": len(values), "timeout": 10}),
            tmp_path), ros_env, tmp_path)
        assert probe.wait(60) == 0, probe.text()
        time.sleep(0.2)
        assert ctl.proc.poll() is None  # fed garbage, still running
        assert ctl.stop(signal.SIGINT) == 0
        text = ctl.text()
    finally:
        _kill_all(probe, ctl)
    v = probe_result(tmp_path)["records"]["gear/control"]
    assert len(v) == len(values)  # one answer per measurement, garbage included
    assert all(math.isfinite(x) for x in v)
    # the answers to bad measurements repeat the last valid control
    assert v[2] == v[1] and v[4] == v[3] and v[5] == v[3] and v[6] == v[3]
    # the observer saw exactly the valid ones: same as an offline controller fed them
    from gear_adrc.controller import Controller
    ref = Controller(ControllerConfig())
    expect = []
    for y in values:
        if math.isfinite(y) and abs(y) <= 1000.0:
            expect.append(ref.step(y))
        else:
            ref.predict()  # the sample passes: the observer runs its model, the last control is held
            expect.append(expect[-1])
    assert v == expect
    s = final_stats(text)
    assert s["meas_rejected"] == 4 and s["ctl_samples"] == 5
    assert "rejected measurement nan" in text


@pytest.mark.parametrize("executor", ["events", "single"])
def test_lost_measurements_do_not_shift_the_observer_time(ros_env, python_exe, tmp_path, executor):
    """Measurements lost while the controller is descheduled (SIGSTOP, KEEP_LAST 2): the observer's
    time follows the publisher's sample numbers, predicting through the gap, and the loss is counted.

    Run with the default EventsExecutor and with the 'single' one: both hand the controller each
    measurement's info (the publisher's sequence number)."""
    ctl = probe = None
    h = 0.01
    first = [1.2, 1.21, 1.22]
    burst = [1.2 + 0.001 * i for i in range(20)]
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"measurement_queue_depth": 2,
                                                                    "measurement_timeout": 60.0,
                                                                    "executor": executor}),
                          ros_env, tmp_path)
        probe = NodeProcess("probe", probe_cmd(python_exe, measuring_probe(
            {"do": "publish", "topic": "gear/displacement", "values": first, "gap": 0.1},
            {"do": "wait_messages", "topic": "gear/observer_state", "n": 3, "timeout": 10},
            {"do": "say", "text": "first answered"},
            {"do": "sleep", "s": 1.0},
            {"do": "publish", "topic": "gear/displacement", "values": burst, "gap": 0.002},
            {"do": "wait_messages", "topic": "gear/observer_state", "n": 5, "timeout": 15, "idle": 8.0}),
            tmp_path), ros_env, tmp_path)
        probe.wait_for("first answered", 60)
        ctl.proc.send_signal(signal.SIGSTOP)  # descheduled while the burst is published
        time.sleep(2.5)
        ctl.proc.send_signal(signal.SIGCONT)
        assert probe.wait(60) == 0, probe.text()
        assert ctl.stop(signal.SIGINT) == 0
        text = ctl.text()
    finally:
        if ctl is not None and ctl.proc.poll() is None:
            ctl.proc.send_signal(signal.SIGCONT)
        _kill_all(probe, ctl)
    obs = probe_result(tmp_path)["records"]["gear/observer_state"]
    s = final_stats(text)
    n_pub = len(first) + len(burst)
    received = int(s["meas_received"])
    assert 3 + 2 <= received < n_pub  # the queue kept only the newest of the burst
    assert s["meas_lost"] == n_pub - received > 0
    # the last answer is to the last sample published: its time is the publisher's sample index * h
    assert obs[-1]["data"][0] == pytest.approx((n_pub - 1) * h, abs=1e-12)
    assert len(obs) == received
    assert "measurement(s) lost before plant sample" in text


def test_garbage_controls_rejected_and_clamping_counted(ros_env, python_exe, tmp_path):
    """Non-finite controls are rejected by the plant; finite ones beyond actuator_limit clamped, counted."""
    traj = tmp_path / "p.npz"
    plant = probe = None
    bad = [0.5, float("nan"), float("inf"), 0.2, -3.0]
    try:
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 100.0, "actuator_limit": 1.0,
                                                           "control_timeout": 5.0, "hold_samples": 1e6,
                                                           "trajectory_file": str(traj)}), ros_env, tmp_path)
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "publish_topics": ["gear/control"],
            "record": {"gear/displacement": "float"},
            "actions": [{"do": "wait_subscribers", "topic": "gear/control"},
                        # the loop is running (the plant checks for another /clock first)
                        {"do": "wait_messages", "topic": "gear/displacement", "n": 5, "timeout": 30},
                        {"do": "publish", "topic": "gear/control", "values": bad, "gap": 0.2}]},
            tmp_path), ros_env, tmp_path)
        assert probe.wait(60) == 0, probe.text()
        time.sleep(0.3)
        assert plant.proc.poll() is None
        assert plant.stop(signal.SIGINT) == 0
        text = plant.text()
    finally:
        _kill_all(probe, plant)
    s = final_stats(text)
    assert s["controls_received"] == 5 and s["controls_rejected"] == 2
    assert "rejected a non-finite control" in text
    v = np.load(traj)["v"]
    assert np.all(np.isfinite(v))
    applied = set(np.unique(v).tolist())
    assert {0.5, 0.2, -1.0} <= applied and applied <= {0.0, 0.5, 0.2, -1.0}  # -3 clamped to -1, nan/inf held
    assert s["clamped"] == np.count_nonzero(v == -1.0) > 0


@pytest.mark.realtime
def test_a_stale_control_is_held_then_decays_then_the_failsafe(ros_env, python_exe, tmp_path):
    """Missing controls (bench/bench_gaps.py): hold for hold_samples periods, then decay with
    decay_samples, then zero after control_timeout."""
    traj = tmp_path / "p.npz"
    plant = probe = None
    hold, decay = 20.0, 5.0
    try:
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 100.0, "control_timeout": 1.5,
                                                           "hold_samples": hold, "decay_samples": decay,
                                                           "trajectory_file": str(traj)}), ros_env, tmp_path)
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {"gear/displacement": "float"},
            "publish_topics": ["gear/control"],
            "actions": [{"do": "wait_subscribers", "topic": "gear/control"},
                        # the loop is running (the plant checks for another /clock first)
                        {"do": "wait_messages", "topic": "gear/displacement", "n": 5, "timeout": 30},
                        {"do": "publish", "topic": "gear/control", "values": [0.8], "gap": 2.5}]},
            tmp_path), ros_env, tmp_path)
        assert probe.wait(60) == 0, probe.text()
        assert plant.stop(signal.SIGINT) == 0
        text = plant.text()
    finally:
        _kill_all(probe, plant)
    v = np.load(traj)["v"]
    k0 = int(np.argmax(v == 0.8))  # the first sample with the control
    held = v[k0:k0 + int(hold) - 2]
    assert np.all(held == 0.8)  # held while fresh
    tail = v[k0 + int(hold) + 2:k0 + int(hold) + 30]
    assert np.all(np.diff(tail) < 0) and np.all(tail > 0) and tail[-1] < 0.8 * math.exp(-20 / decay) * 1.5
    assert np.all(v[k0 + 160:] == 0.0)  # after control_timeout = 1.5 s (150 samples): fail-safe, zero
    s = final_stats(text)
    assert s["decayed_samples"] > 20 and s["failsafe_events"] >= 1
    # sample by sample, from the age of the control at each tick (in periods; 150 = control_timeout)
    age = np.load(traj)["control_age"]
    assert np.isnan(age[:k0 - 1]).all() and np.isfinite(age[k0:]).all()
    fresh, stale, dead = age <= hold, (age > hold) & (age <= 150.0), age > 150.0
    assert np.all(v[k0:][fresh[k0:]] == 0.8) and np.all(v[dead] == 0.0)
    np.testing.assert_allclose(v[stale], 0.8 * np.exp(-(age[stale] - hold) / decay), rtol=1e-12)
    assert np.count_nonzero(stale) == s["decayed_samples"] and np.count_nonzero(dead) == s["failsafe_samples"]


def test_lockstep_actuator_clamp_and_interlock_match_offline(ros_env, python_exe, tmp_path):
    """The plant's clamp and interlock (control_enable_time) = the offline loop's, bit for bit and in count.

    Also: the loop runs in a namespace, with one topic remapped the usual ROS way."""
    n, gate = 1500, 2.0
    traj = tmp_path / "c.npz"
    ctl = plant = None
    remap = ["-r", "__ns:=/rig2", "-r", "gear/control:=/rig2/actuator/v"]
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}, *remap), ros_env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"lockstep": True, "omega": 1.6, "max_samples": n,
                                                           "actuator_limit": 0.3, "control_enable_time": gate,
                                                           "trajectory_file": str(traj)},
                                               *remap), ros_env, tmp_path)
        assert plant.wait(60) == 0, plant.text()
        assert ctl.stop() == 0
        text, c_text = plant.text(), ctl.text()
    finally:
        _kill_all(plant, ctl)
    # the observer integrated what the plant applied (told on gear/plant/applied_input for exactly the
    # samples it clamped or gated), as the offline loop's does
    ref = simulate(GearParams(omega=1.6), ControllerConfig(), n, actuator_limit=0.3, control_enable_time=gate)
    assert ref.config.observer_input == "applied"
    assert final_stats(c_text)["input_corrections"] == np.count_nonzero(ref.v[:n - 1] != ref.v_cmd[:n - 1]) > 0
    got = np.load(traj)
    for c in ("x1", "x2", "v"):
        np.testing.assert_array_equal(got[c], getattr(ref, c)[:n], err_msg=c)
    news = int(re.search(r"applied input other than the control received: (\d+) sample", text).group(1))
    assert news == np.count_nonzero(got["v"] != ref.v_cmd[:n]) > 0
    assert "sent on /rig2/gear/plant/applied_input" in text
    assert np.all(got["v"][got["t"] < gate - 1e-9] == 0.0) and np.any(ref.v_cmd[ref.t < gate] != 0.0)
    # the offline run clamps and gates the same samples (its last row is not integrated)
    offline_clamps = int(np.count_nonzero((np.abs(ref.v_cmd[:n]) > 0.3) & (ref.t[:n] >= gate - 1e-9)))
    assert final_stats(text)["clamped"] == ref.meta["actuator_clamped_samples"] == offline_clamps > 0
    gated = int(np.count_nonzero(ref.v_cmd[:n][ref.t[:n] < gate - 1e-9] != 0.0))
    assert f"interlock samples {gated}" in text and ref.meta["actuator_interlocked_samples"] == gated > 0
    assert "publishing /rig2/gear/displacement, subscribed to /rig2/actuator/v" in text


def _longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D boolean array."""
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def test_the_per_sample_budget_times_every_part_of_both_nodes_and_changes_nothing(ros_env, python_exe, tmp_path):
    """GEAR_LOOP_BUDGET=1: each node prints its per-sample budget with every part of its table
    (gear_sim.loop.budget), and the timed loop is still the offline loop's."""
    from gear_sim.loop.budget import CONTROLLER_PARTS, JSON_MARK, PLANT_PARTS, REST, THREADS

    n = 400
    traj = tmp_path / "b.npz"
    env = dict(ros_env, GEAR_LOOP_BUDGET="1")
    ctl = plant = None
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, {}), env, tmp_path)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"lockstep": True, "omega": 1.6, "max_samples": n,
                                                           "trajectory_file": str(traj)}), env, tmp_path)
        assert plant.wait(60) == 0, plant.text()[-3000:]
        assert ctl.stop() == 0
        texts = {"plant": plant.text(), "controller": ctl.text()}
    finally:
        _kill_all(plant, ctl)
    ref = simulate(GearParams(omega=1.6), ControllerConfig(), n)
    got = np.load(traj)
    for c in ("x1", "x2", "v"):
        np.testing.assert_array_equal(got[c], getattr(ref, c)[:n], err_msg=c)
    for node, table in (("plant", PLANT_PARTS), ("controller", CONTROLLER_PARTS)):
        lines = [line.split(JSON_MARK, 1)[1] for line in texts[node].splitlines() if f"{node}{JSON_MARK}" in line]
        assert len(lines) == 1, texts[node][-2000:]
        budget = json.loads(lines[0])
        assert budget["samples"] == n
        assert {part for _, part in table} <= set(budget), set(budget)
        assert budget[REST] >= 0.0 and budget[THREADS] >= 0.0
        assert 0.0 < sum(v for k, v in budget.items() if k not in ("total", "samples")) <= budget["total"] * 1.05
