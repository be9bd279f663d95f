"""gear_sim.ros.diagnostics: OK / WARN / ERROR of the loop statistics, period by period (pure Python, no ROS)."""
from __future__ import annotations

import pytest

from gear_sim.ros.diagnostics import (ERROR, OK, WARN, LoopDiagnostics, Thresholds, format_value, hardware_id,
                                      status_name)
from gear_sim.loop.stats import ControllerLoopStats, PlantLoopStats


def test_names_tell_namespaced_loops_apart():
    assert status_name("/plant") == "plant: loop"
    assert status_name("/robot1/plant") == "robot1/plant: loop"
    assert hardware_id("/robot1/controller") == "/robot1" and hardware_id("/plant") == "/"


def test_format_value():
    assert [format_value(x) for x in (3.0, 0.5, float("nan"), 1234567.891, float("inf"))] == [
        "3", "0.5", "nan", "1.23457e+06", "inf"]


def test_plant_levels_follow_the_last_period_and_recover():
    st, d = PlantLoopStats(rate_hz=1000.0), LoopDiagnostics("plant", "/robot1/plant")
    st.samples = 1000
    s = d.update(st.fields())
    assert (s.level, s.name, s.hardware_id) == (OK, "robot1/plant: loop", "/robot1")
    assert s.message.startswith("closed loop: 1000 samples")
    values = dict(s.values)
    assert set(PlantLoopStats.LABELS) <= set(values) and values["samples"] == "1000"
    assert values["period_samples"] == "1000"

    st.samples, st.deadline_misses = 2000, 3  # 3 of 1000 in the period: > 0.1 %
    s = d.update(st.fields())
    assert s.level == WARN and "deadline misses in 0.3 %" in s.message
    st.samples, st.deadline_misses, st.failsafe_samples = 3000, 3, 200
    s = d.update(st.fields())
    assert s.level == ERROR and s.message.startswith("fail-safe: zero control for 200 samples")
    assert dict(s.values)["period_failsafe_samples"] == "200" and dict(s.values)["failsafe_samples"] == "200"
    st.samples = 4000  # nothing new: the counters are cumulative, the level judges the period
    assert d.update(st.fields()).level == OK
    st.samples, st.deadline_misses = 5000, 3 + 60  # 6 % > 5 %
    assert d.update(st.fields()).level == ERROR
    # no sample at all: WARN
    s = d.update(st.fields())
    assert s.level == WARN and s.message == "no sample in the last period"


@pytest.mark.parametrize("counter, text", [("decayed_samples", "stale control decayed"),
                                            ("controls_rejected", "non-finite controls rejected"),
                                            ("lost_answers", "controls lost"), ("overruns", "overruns")])
def test_plant_warnings(counter, text):
    st, d = PlantLoopStats(), LoopDiagnostics("plant", "/plant")
    st.samples = 100
    setattr(st, counter, 2)
    s = d.update(st.fields())
    assert s.level == WARN and text in s.message


def test_controller_levels():
    st, d = ControllerLoopStats(), LoopDiagnostics("controller", "/controller")
    s = d.update(st.fields())
    assert s.level == WARN and s.message == "no measurement in the last period" and s.name == "controller: loop"
    st.samples = st.measurements_received = 100
    assert d.update(st.fields()).level == OK
    st.watchdog_trips = 1
    s = d.update(st.fields())
    assert s.level == ERROR and s.message.startswith("watchdog")
    st.samples = st.measurements_received = 200
    st.measurements_rejected = 10
    s = d.update(st.fields())
    assert s.level == WARN and "10 of 100 measurements rejected" in s.message
    st.measurements_received, st.measurements_rejected = 300, 90  # 80 of 100: > 50 %
    assert d.update(st.fields()).level == ERROR
    st.samples, st.measurements_received, st.measurements_lost, st.observer_resets = 300, 400, 5, 1
    s = d.update(st.fields())
    assert s.level == WARN and "5 measurements lost" in s.message and "re-initialised 1 times" in s.message
    assert "period_measurements_lost" in dict(s.values)


def test_a_managed_node_that_is_not_active_says_so_and_its_silence_is_no_warning():
    st, d = PlantLoopStats(rate_hz=100.0), LoopDiagnostics("plant", "/plant")
    st.samples, st.sim_time = 500, 5.0
    assert d.update(st.fields()).level == OK
    s = d.update(st.fields(), "inactive")  # paused: no sample in the period, by design
    assert (s.level, s.message) == (OK, "inactive (lifecycle): the simulation is paused at t = 5")
    assert dict(s.values)["lifecycle_state"] == "inactive"
    st.controls_rejected = 1  # what happens while paused is still judged
    assert d.update(st.fields(), "inactive").level == WARN
    assert d.update(st.fields(), "active").level == WARN  # active without samples: the usual warning
    assert dict(d.update(st.fields()).values)["lifecycle_state"] == "active"

    st, d = ControllerLoopStats(), LoopDiagnostics("controller", "/controller")
    st.measurements_received = st.controls_published = 100  # unconfigured: answered with 0, no sample processed
    s = d.update(st.fields(), "unconfigured")
    assert s.level == OK and s.message.startswith("unconfigured (lifecycle): every measurement answered with v = 0")
    st.measurements_received = st.samples = 200
    s = d.update(st.fields(), "inactive")
    assert s.level == OK and s.message.startswith("inactive (lifecycle): v = 0 (compensation off)")
    s = d.update(st.fields(), "unconfigured")  # and no measurement at all: still a warning
    assert s.level == WARN and s.message == "no measurement in the last period"


def test_thresholds_are_checked():
    with pytest.raises(ValueError, match="miss_warn"):
        Thresholds(miss_warn=0.1, miss_error=0.01)
    with pytest.raises(ValueError, match="reject_error"):
        Thresholds(reject_error=2.0)
    with pytest.raises(ValueError, match="node"):
        LoopDiagnostics("recorder", "/x")
    # stricter thresholds: one miss in 1000 is an ERROR
    st, d = PlantLoopStats(), LoopDiagnostics("plant", "/plant", Thresholds(miss_warn=0.0, miss_error=0.0))
    st.samples, st.deadline_misses = 1000, 1
    assert d.update(st.fields()).level == ERROR
