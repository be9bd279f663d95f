"""Standard diagnostics: the real plant and controller publish diagnostic_msgs/DiagnosticArray on /diagnostics.

A probe (a separate rclpy process) subscribes /diagnostics as any ROS tool does and watches the levels change:
a namespaced plant without a controller goes to fail-safe (ERROR), the loop closes (both OK), the plant
stops and the controller's watchdog trips (ERROR).  The status names carry the node's namespace, the key-value
pairs are the loop statistics.
"""
from __future__ import annotations

import signal

import pytest

from gear_sim import contract as C
from gear_sim.ros.diagnostics import ERROR, OK
from gear_sim.loop.stats import ControllerLoopStats, PlantLoopStats

from ros_peers import NodeProcess, controller_cmd, plant_cmd, probe_cmd, probe_result

pytestmark = pytest.mark.ros

NS = "/robot1"
PLANT, CONTROLLER = "robot1/plant: loop", "robot1/controller: loop"


@pytest.mark.realtime
def test_levels_change_with_the_loop_and_name_the_namespaced_nodes(ros_env, python_exe, tmp_path):
    topic = C.DIAGNOSTICS.name
    wait = lambda name, level, timeout=40.0: {"do": "wait_status", "topic": topic, "name": name, "level": level,
                                              "timeout": timeout}
    ns_args = ("-r", f"__ns:={NS}")
    probe = plant = ctl = None
    try:
        probe = NodeProcess("probe", probe_cmd(python_exe, {
            "record": {topic: "diagnostics"},
            "actions": [wait(PLANT, ERROR), wait(PLANT, OK), wait(CONTROLLER, OK),
                        wait(CONTROLLER, ERROR), {"do": "sleep", "s": 0.3}]}, tmp_path), ros_env, tmp_path)
        probe.wait_for("probe ready", 30)
        plant = NodeProcess("plant", plant_cmd(python_exe, {"rate_hz": 200.0, "diagnostics_period": 0.2,
                                                            "control_timeout": 0.1}, *ns_args), ros_env, tmp_path)
        probe.wait_for(rf"probe status {PLANT} {ERROR} seen", 60)
        ctl = NodeProcess("controller", controller_cmd(python_exe, {"diagnostics_period": 0.2,
                                                                    "measurement_timeout": 0.3}, *ns_args),
                          ros_env, tmp_path)
        probe.wait_for(rf"probe status {PLANT} {OK} seen", 60)
        probe.wait_for(rf"probe status {CONTROLLER} {OK} seen", 60)
        assert plant.stop(signal.SIGINT) == 0, plant.text()[-3000:]
        probe.wait_for(rf"probe status {CONTROLLER} {ERROR} seen", 60)
        assert probe.wait(30) == 0, probe.text()[-3000:]
        assert ctl.stop(signal.SIGINT) == 0, ctl.text()[-3000:]
    finally:
        for p in (plant, ctl, probe):
            if p is not None:
                p.kill()
    statuses = probe_result(tmp_path)["records"][topic]
    names = {s["name"] for s in statuses}
    assert names == {PLANT, CONTROLLER}, names
    assert {s["hardware_id"] for s in statuses} == {NS}
    plant_st = [s for s in statuses if s["name"] == PLANT]
    ctl_st = [s for s in statuses if s["name"] == CONTROLLER]
    # the key-value pairs: every loop statistic, numbers as text
    assert all(set(PlantLoopStats.LABELS) <= set(s["values"]) for s in plant_st)
    assert all(set(ControllerLoopStats.LABELS) <= set(s["values"]) for s in ctl_st)
    # fail-safe first (no controller), with its counter in the values; later OK with controls received
    # (the same period may also count deadline misses: a loaded start-up; ERROR reasons are all named)
    first_error = next(s for s in plant_st if s["level"] == ERROR and "fail-safe" in s["message"])
    assert int(first_error["values"]["period_failsafe_samples"]) > 0
    i_ok = next(i for i, s in enumerate(plant_st) if s["level"] == OK)
    assert plant_st.index(first_error) < i_ok
    assert int(plant_st[i_ok]["values"]["controls_received"]) > 0
    assert plant_st[i_ok]["message"].startswith("closed loop")
    # the controller: OK while measurements come, ERROR (watchdog) once the plant is gone
    last_error = [s for s in ctl_st if s["level"] == ERROR][-1]
    assert "watchdog" in last_error["message"] and int(last_error["values"]["watchdog_trips"]) >= 1
    assert float(next(s for s in ctl_st if s["level"] == OK)["values"]["samples"]) > 0
