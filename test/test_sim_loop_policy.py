"""gear_sim.loop.policy: hold, decay and fail-safe of the control the plant applies (no DDS)."""
from __future__ import annotations

import logging
import math

import pytest

from gear_sim.loop.policy import ControlPolicy
from gear_sim.loop.stats import PlantLoopStats

MS = 1_000_000  # ns
SETTINGS = {"hold_samples": 3.0, "decay_samples": 2.0, "control_timeout": 0.1, "lockstep_timeout": 2.0,
            "rate_hz": 1000.0}


@pytest.fixture
def policy():
    return ControlPolicy(dict(SETTINGS), PlantLoopStats(rate_hz=1000.0), logging.getLogger("test.policy"))


def test_real_time_holds_then_decays_then_fails_safe(policy, caplog):
    st = policy.stats
    assert policy.realtime(False, 5 * MS, 0, MS, k=5, t=0.05) == 0.0  # no control yet: zero, not fail-safe yet
    assert policy.received(0.8, 10 * MS)
    assert policy.realtime(True, 10 * MS, 0, MS, k=10, t=0.1) == 0.8
    assert policy.realtime(False, 13 * MS, 0, MS, k=13, t=0.13) == 0.8  # 3 periods old: still held
    assert policy.control_age == pytest.approx(3.0)
    v = policy.realtime(False, 15 * MS, 0, MS, k=15, t=0.15)  # 5 periods: 2 beyond hold_samples
    assert v == pytest.approx(0.8 * math.exp(-2.0 / 2.0))
    assert st.decayed_samples == 1 and st.deadline_misses == 3
    with caplog.at_level(logging.INFO, "test.policy"):
        assert policy.realtime(False, 111 * MS, 0, MS, k=111, t=1.11) == 0.0  # 101 ms > control_timeout
        assert policy.realtime(False, 112 * MS, 0, MS, k=112, t=1.12) == 0.0
        assert policy.failsafe and st.failsafe_samples == 2 and st.failsafe_events == 1
        policy.received(-0.5, 113 * MS)
        assert policy.realtime(True, 113 * MS, 0, MS, k=113, t=1.13) == -0.5
    assert not policy.failsafe
    msgs = [r.getMessage() for r in caplog.records]
    assert sum("fail-safe" in m and "control_timeout = 0.1 s" in m for m in msgs) == 1  # reported once
    assert any("control is back at t = 1.13 after 2 fail-safe sample(s)" in m for m in msgs)


def test_the_silence_before_any_control_counts_from_the_start_and_a_pause_is_no_silence(policy):
    assert policy.realtime(False, 150 * MS, 40 * MS, MS, k=0, t=0.0) == 0.0 and policy.failsafe  # 110 ms since start
    policy.received(0.3, 200 * MS)
    policy.paused(500 * MS)  # the loop stood still: the control is as fresh as before
    assert policy.realtime(True, 701 * MS, 0, MS, k=1, t=0.01) == 0.3 and policy.control_age == pytest.approx(1.0)


def test_non_finite_controls_are_rejected_and_the_last_valid_one_held(policy, caplog):
    policy.received(0.25, MS)
    with caplog.at_level(logging.WARNING, "test.policy"):
        assert not policy.received(float("nan"), 2 * MS)
        assert not policy.received(float("inf"), 3 * MS)
    assert policy.stats.controls_rejected == 2 and policy.stats.controls_received == 3
    assert math.isnan(policy.v_received) is False and policy.v_received == float("inf")
    assert policy.realtime(True, 3 * MS, 0, MS, k=3, t=0.03) == 0.25
    assert len([r for r in caplog.records if "rejected a non-finite control" in r.getMessage()]) == 1


def test_lockstep_zero_for_an_unanswered_sample_and_one_period_waits_in_fail_safe(policy):
    st = policy.stats
    assert policy.lockstep_wait_s() == 2.0
    policy.received(0.7, MS)
    assert policy.lockstep(True, 0, 0.0) == 0.7
    assert policy.lockstep(False, 1, 0.01) == 0.0
    assert policy.failsafe and policy.lockstep_wait_s() == pytest.approx(1e-3)
    assert st.deadline_misses == 1 and st.failsafe_samples == 1 and st.failsafe_events == 1
    assert policy.lockstep(True, 2, 0.02) == 0.7 and not policy.failsafe
    assert policy.lockstep_wait_s() == 2.0
