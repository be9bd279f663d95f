"""Managed (lifecycle) plant and controller, driven by the real ``ros2 lifecycle`` (issue 12, item 7).

Real plant and controller processes (from the checkout), the real upstream
``ros2 lifecycle get/set`` (the system's, or the venv's ros2cli wheels, with
the domain's daemon, started before the nodes and stopped after each test), and what the plant applied read from its own
``trajectory_file``:

* the controller's ``deactivate`` switches the compensation off (v = 0 exactly)
  and ``activate`` on again, live, in a real-time loop;
* an unconfigured controller (``autostart:=false``) answers every measurement
  of a lockstep plant with 0 (no fail-safe, no sample lost), inactive too, and
  compensates once activated;
* the plant's ``deactivate`` pauses the simulation (no time jump, no fail-safe,
  the controller's observer carries on) and ``activate`` resumes it;
* a lockstep plant paused and resumed mid-run gives the offline loop's
  trajectory bit for bit;
* a ``change_state`` request for a transition that does not exist is refused,
  and the node keeps running.
"""
from __future__ import annotations

import re
import signal
import sys
import time
from contextlib import contextmanager

import numpy as np
import pytest

from installed_package import ros2_command
from ros_peers import (NodeProcess, Ros2Daemon, assert_served, controller_cmd, final_stats, plant_cmd,
                             run_or_dump, run_ros2_until_seen)

pytestmark = pytest.mark.ros

H = 0.01


@pytest.fixture
def ros2() -> list[str]:
    return ros2_command()


@pytest.fixture
def env(ros_env, ros2, tmp_path) -> dict:
    env = dict(ros_env)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)  # the ROS 2 wheels' packages (lifecycle_msgs, ...)
    # every test here uses ros2 lifecycle: its daemon runs from before the nodes start, as at a terminal,
    # so that it has discovered them by the first call (one started at that call can take longer to
    # discover a lockstep plant's services than the plant runs)
    daemon = Ros2Daemon(ros2, env, tmp_path)
    daemon.start()
    yield env
    daemon.stop()


#: ros2lifecycle's calls that change nothing (they ask for the state or the available transitions)
_ASKING_CALLS = (" in call_get_states", " in _call_get_transitions")


def lifecycle(ros2, env, cwd, verb: str, node: str, *args: str) -> str:
    """``ros2 lifecycle VERB NODE ARGS``: what it answered on stdout (the middleware's log lines left out);
    retried while discovery has not seen the node yet.  The first call of a test starts the domain's ros2
    daemon (as at a terminal); the later ones get the node list from it (``--no-daemon`` makes every call
    discover the graph again: 3-6 s a call on a 2-core machine, against 2-3.5 s).

    ros2lifecycle waits for a service's answer without a timeout, and on a loaded machine an answer can
    be lost (e.g. in ``_call_get_transitions``, before asking for any transition: a server that answers
    before it has matched the client's reply reader, a known ROS 2 weakness: a second call gets its answer).  A run that hangs is retried only where its
    Python stacks show it waiting in a call that changes nothing; a hang in the transition itself fails."""
    cmd = [*ros2, "lifecycle", verb, "--spin-time", "1", node, *args]
    for attempt in range(3):
        try:
            r = run_ros2_until_seen(cmd, timeout=45, daemon=Ros2Daemon(ros2, env, cwd), env=env, cwd=cwd)
            break
        except AssertionError as exc:  # hung: run_or_dump put its stacks into the message
            if attempt == 2 or not any(call in str(exc) for call in _ASKING_CALLS):
                raise
    text = r.stdout + r.stderr
    assert "Node not found" not in text and r.returncode == 0, f"ros2 lifecycle {verb} {node} {' '.join(args)}: {text}"
    return r.stdout.strip()


#: a plain rclpy client of NODE/change_state sending a transition by id (as a raw client may)
CHANGE_STATE_BY_ID = """
import sys, rclpy
from lifecycle_msgs.srv import ChangeState
rclpy.init()
node = rclpy.create_node("gear_test_change_state")
cli = node.create_client(ChangeState, sys.argv[1] + "/change_state")
assert cli.wait_for_service(timeout_sec=30.0), "no change_state service"
req = ChangeState.Request()
req.transition.id = int(sys.argv[2])
fut = cli.call_async(req)
rclpy.spin_until_future_complete(node, fut, timeout_sec=30.0)
print("success:", fut.result().success if fut.done() else "no answer")
"""


def change_state_by_id(env, cwd, node: str, transition_id: int) -> str:
    r = run_or_dump([sys.executable, "-c", CHANGE_STATE_BY_ID, node, str(transition_id)], env=env, cwd=cwd,
                    timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout.strip()


def switch_time(text: str, what: str, count: int = 1) -> float:
    """The controller time of its ``count``-th 'active: ...' / 'inactive: ...' log line (the next sample's t)."""
    pat = {"active": r"\]: active: compensation on from the next sample \(t = ([\d.e+-]+)\)",
           "inactive": r"\]: inactive: v = 0 from the next sample \(t = ([\d.e+-]+)\)"}[what]
    found = re.findall(pat, text)
    assert len(found) >= count, (what, text[-3000:])
    return float(found[count - 1])


@contextmanager
def controller_and_plant(env, python_exe, tmp_path, ctl_params: dict, ctl_ready: str, plant_params: dict):
    """A controller (waited for until it logs ``ctl_ready``), then a plant writing its trajectory to
    ``tmp_path/run.npz``: yields (controller, plant) and kills what is still running at the end."""
    started = []
    try:
        ctl = NodeProcess("controller", controller_cmd(python_exe, ctl_params), env, tmp_path)
        started.append(ctl)
        ctl.wait_for(ctl_ready, 30)
        plant_params = {**plant_params, "trajectory_file": str(tmp_path / "run.npz")}
        plant = NodeProcess("plant", plant_cmd(python_exe, plant_params), env, tmp_path)
        started.append(plant)
        yield ctl, plant
    finally:
        for p in reversed(started):
            p.kill()


@pytest.mark.realtime
def test_controller_deactivate_switches_the_compensation_off_and_activate_on_again_live(ros2, env, python_exe,
                                                                                    tmp_path):
    with controller_and_plant(env, python_exe, tmp_path, {"omega_o": 50.0}, r"active: compensation on",
                              {"omega": 1.6, "rate_hz": 200.0, "wait_for_controller": True}) as (ctl, plant):
        plant.wait_for(r"controller connected", 60)
        assert lifecycle(ros2, env, tmp_path, "get", "/controller") == "active [3]"
        assert lifecycle(ros2, env, tmp_path, "get", "/plant") == "active [3]"
        time.sleep(2.0)
        assert lifecycle(ros2, env, tmp_path, "set", "/controller", "deactivate") == "Transitioning successful"
        assert lifecycle(ros2, env, tmp_path, "get", "/controller") == "inactive [2]"
        time.sleep(2.0)
        # a raw client asking for a transition that does not exist from 'inactive' (deactivate, id 4): refused
        assert change_state_by_id(env, tmp_path, "/controller", 4) == "success: False"
        assert lifecycle(ros2, env, tmp_path, "set", "/controller", "activate") == "Transitioning successful"
        time.sleep(2.0)
        assert plant.stop() == 0 and ctl.proc.poll() is None
        assert ctl.stop(signal.SIGTERM) == 0
        ptext, ctext = plant.text(), ctl.text()
    off, on = switch_time(ctext, "inactive"), switch_time(ctext, "active", count=2)
    assert on - off > 1.5, (off, on)
    d = np.load(tmp_path / "run.npz")
    t, v = d["t"], d["v"]
    assert np.allclose(np.diff(t), H)  # one row per sample, no gap
    margin = 10 * H  # real time: a late answer is held for a few samples around a switch
    inactive = (t >= off + margin) & (t < on)
    before, after = t < off, t >= on + margin
    assert inactive.sum() > 200 and before.sum() > 200 and after.sum() > 200, (off, on, t[-1])
    assert np.all(v[inactive] == 0.0), v[inactive][v[inactive] != 0.0][:10]
    # compensation before and after (the fail-safe may zero a few samples on a loaded machine)
    assert np.mean(v[before] != 0.0) > 0.9 and np.mean(v[after] != 0.0) > 0.9
    assert np.abs(v[after]).max() > 0.05
    assert "refused lifecycle transition" in ctext or "Unable to start transition" in ctext, ctext[-3000:]
    s = final_stats(ptext)
    assert_served(s, why=ptext[-3000:])


def test_an_unconfigured_controller_answers_zero_and_keeps_a_lockstep_plant_going(ros2, env, python_exe, tmp_path):
    # both with the single-threaded executor here (the others use the default, the EventsExecutor)
    with controller_and_plant(env, python_exe, tmp_path, {"autostart": False, "executor": "single"},
                              r"autostart false: unconfigured",
                              {"omega": 1.6, "lockstep": True, "executor": "single",
                               "lockstep_max_rate_hz": 200.0}) as (ctl, plant):
        plant.wait_for(r"controller connected", 60)
        assert lifecycle(ros2, env, tmp_path, "get", "/controller") == "unconfigured [1]"
        time.sleep(1.5)
        assert lifecycle(ros2, env, tmp_path, "set", "/controller", "configure") == "Transitioning successful"
        assert lifecycle(ros2, env, tmp_path, "get", "/controller") == "inactive [2]"
        time.sleep(1.5)
        assert lifecycle(ros2, env, tmp_path, "set", "/controller", "activate") == "Transitioning successful"
        time.sleep(2.0)
        assert plant.stop() == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGTERM) == 0
        ptext, ctext = plant.text(), ctl.text()
    d = np.load(tmp_path / "run.npz")
    t, v = d["t"], d["v"]
    n = len(t)
    # lockstep: every sample answered in every state, none by the plant's fail-safe
    s = final_stats(ptext)
    assert s["samples"] == n and s["failsafe_samples"] == 0 and s["misses"] == 0, ptext[-2000:]
    assert s["controls_received"] >= n  # (the answer to the last measurement may arrive after the stop too)
    c = final_stats(ctext)
    assert c["controls_published"] == c["meas_received"] >= n
    on = switch_time(ctext, "active")  # the controller's time: the plant's (it follows the sample index)
    first = int(np.argmax(v != 0.0))
    assert v[first] != 0.0 and first > 300, first  # unconfigured and inactive: zero for more than 3 s
    assert np.all(v[:first] == 0.0) and np.mean(v[first:] != 0.0) > 0.99
    # activated at the controller's time `on`, which is the plant's: the first compensated sample is there
    assert on > 3.0 and abs(first * H - on) <= H + 1e-9, (first, on)
    assert "configured (inactive)" in ctext


@pytest.mark.realtime
def test_plant_deactivate_pauses_the_simulation_and_activate_resumes_it(ros2, env, python_exe, tmp_path):
    with controller_and_plant(env, python_exe, tmp_path, {"measurement_timeout": 0.3}, r"active: compensation on",
                              {"omega": 1.6, "rate_hz": 200.0, "autostart": False,
                               "wait_for_controller": True}) as (ctl, plant):
        plant.wait_for(r"autostart false: unconfigured", 30)
        assert lifecycle(ros2, env, tmp_path, "get", "/plant") == "unconfigured [1]"
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "configure") == "Transitioning successful"
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "activate") == "Transitioning successful"
        plant.wait_for(r"controller connected", 60)
        time.sleep(1.5)
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "deactivate") == "Transitioning successful"
        plant.wait_for(r"paused at t = ", 10)
        paused_at = time.monotonic()
        ctl.wait_for(r"no measurement for", 10)  # the controller's watchdog sees the pause
        time.sleep(1.5)
        assert lifecycle(ros2, env, tmp_path, "get", "/plant") == "inactive [2]"
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "activate") == "Transitioning successful"
        pause = time.monotonic() - paused_at
        plant.wait_for(r"resumed at t = ", 10)
        ctl.wait_for(r"measurements are back, the plant's samples continuing where they stopped", 10)
        time.sleep(1.5)
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "shutdown") == "Transitioning successful"
        assert plant.wait(30) == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGTERM) == 0
        ptext, ctext = plant.text(), ctl.text()
    assert "stopped (lifecycle shutdown)" in ptext
    paused = float(re.search(r"paused at t = ([\d.e+-]+)", ptext).group(1))
    resumed = re.search(r"resumed at t = ([\d.e+-]+) after a pause of ([\d.e+-]+) s", ptext)
    assert float(resumed.group(1)) == paused and 1.5 < float(resumed.group(2)) <= pause + 1.0, resumed.group(0)
    d = np.load(tmp_path / "run.npz")
    t, v = d["t"], d["v"]
    assert np.allclose(np.diff(t), H)  # the simulation time stood still: no jump over the pause
    s = final_stats(ptext)
    # the pause is not the controller's silence: no fail-safe at the resume (a loaded machine may have one elsewhere)
    failsafe_t = [float(x) for x in re.findall(r"applying zero control \(fail-safe\) from t = ([\d.e+-]+)", ptext)]
    assert not [x for x in failsafe_t if paused <= x < paused + 1.0], ptext[-2000:]
    # 200 samples per wall second while running: the achieved rate leaves the pause out (closer to 200 than to
    # the rate with the pause counted; a loaded machine loses some to overruns)
    with_pause = s["samples"] / (s["samples"] / 200.0 + float(resumed.group(2)))
    assert 0.5 * (200.0 + with_pause) < s["rate"] < 220.0, (with_pause, ptext[-2000:])
    c = final_stats(ctext)
    # the observer carried on over the pause: the controller's watchdog saw it (a trip), and the first return
    # of measurements after it continued the observer.  A loaded machine may stall the controller elsewhere
    # (a few tenths of a second without measurements, e.g. at a ros2 CLI's start): each such trip re-initialises
    # the observer, and says so, but the pause's does not
    paused_stamp = float(re.search(r"\[(\d+\.\d+)\] \[plant\]: paused at t = ", ptext).group(1))
    backs = [(float(stamp), what) for stamp, what in
             re.findall(r"\[(\d+\.\d+)\] \[controller\]: measurements are back([^\n]*)", ctext)]
    after_pause = [what for stamp, what in backs if stamp > paused_stamp]
    assert after_pause and after_pause[0].endswith("the observer carries on"), (backs, ctext[-2000:])
    # every re-initialisation the controller announced: measurements back after a silence, more lost in a row
    # than it predicts through (a stall where the first measurement back continues and the next comes later),
    # a restarted plant, a failed step ("the observer will be re-initialised" announces none)
    reinit = re.findall(r"\[controller\]: [^\n]*observer re-initialised", ctext)
    assert c["watchdog_trips"] >= 1 and c["resets"] == len(reinit), ctext[-2000:]
    k = int(round(paused / H))
    assert np.all(v[k - 5:k + 5] != 0.0), (v[k - 5:k + 5], ptext[-2000:])  # compensating right through the pause


def test_a_paused_lockstep_loop_equals_the_offline_loop_bit_for_bit(ros2, env, python_exe, tmp_path):
    """Deactivate / activate of a lockstep plant mid-run changes nothing: the trajectory is simulate()'s."""
    from gear_adrc.closed_loop import simulate
    from gear_adrc.config import ControllerConfig
    from gear_sim.params import GearParams

    n, on = 6000, 5.0
    with controller_and_plant(env, python_exe, tmp_path, {"enable_time": on, "measurement_timeout": 0.3},
                              r"active: compensation on",
                              {"omega": 1.6, "lockstep": True, "max_samples": n,
                               "lockstep_max_rate_hz": 300.0}) as (ctl, plant):
        plant.wait_for(r"controller connected", 60)
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "deactivate") == "Transitioning successful"
        plant.wait_for(r"paused at t = ", 10)
        ctl.wait_for(r"no measurement for", 10)
        assert lifecycle(ros2, env, tmp_path, "set", "/plant", "activate") == "Transitioning successful"
        assert plant.wait(90) == 0, plant.text()[-3000:]
        assert ctl.stop(signal.SIGTERM) == 0
        ptext, ctext = plant.text(), ctl.text()
    paused = float(re.search(r"paused at t = ([\d.e+-]+)", ptext).group(1))
    assert 0.0 < paused < n * H - 1.0, paused  # paused mid-run
    assert "the observer carries on" in ctext
    ref = simulate(GearParams(omega=1.6), ControllerConfig(enable_time=on), n)
    got = np.load(tmp_path / "run.npz")
    assert len(got["t"]) == n
    for c in ("t", "y", "x1", "x2", "x3", "v"):
        diff = np.max(np.abs(got[c] - getattr(ref, c)[:n]))
        assert diff <= 1e-9, (c, diff)
    s = final_stats(ptext)
    assert s["samples"] == n and s["misses"] == 0 and s["failsafe_samples"] == 0 and s["controls_received"] == n
