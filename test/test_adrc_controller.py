"""Controller: sampling semantics, enable time, limits, laws, reset and set_config."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_adrc.config import ControllerConfig
from gear_adrc.controller import Controller, MeasurementError
from gear_adrc.observers import HanESO, make_observer


def test_step_updates_with_previous_v_then_returns_minus_z3():
    ctl = Controller(ControllerConfig())
    ref = HanESO()
    v_prev = 0.0
    for k, y in enumerate([1.2, 1.21, 1.19, 1.25, 1.3, 1.22]):
        v = ctl.step(y)
        ref.update(y, v_prev)          # the observer sees v_{k-1}
        assert ctl.z == ref.z
        assert v == -ref.z3            # v_k computed after the update
        assert ctl.k == k + 1 and ctl.v == v
        v_prev = v
    assert ctl.t == pytest.approx(6 * 0.01)


def test_before_enable_time_output_is_zero_and_observer_assumes_zero():
    ctl = Controller(ControllerConfig(enable_time=0.05))
    ref = HanESO()
    outs = []
    for k in range(10):
        y = 1.2 + 0.01 * math.sin(k)
        outs.append(ctl.step(y))
        ref.update(y, 0.0 if k <= 5 else outs[k - 1])
        assert ctl.z == pytest.approx(ref.z, abs=0)
    # t_k = k h: samples 0..4 are before 0.05, sample 5 (t = 0.05) is the first controlled one
    assert outs[:5] == [0.0] * 5
    assert all(v != 0.0 for v in outs[5:])


def test_disabled_controller_outputs_zero_but_observes():
    ctl = Controller(ControllerConfig(enabled=False))
    for k in range(50):
        assert ctl.step(1.2 + 0.1 * math.sin(0.3 * k)) == 0.0
    assert ctl.z[2] != 0.0


def test_disengaged_controller_outputs_zero_and_engaging_equals_an_enable_time():
    """engaged False for samples 0..K-1, then True: bit for bit the controller with enable_time = K*h."""
    ys = [1.2 + 0.3 * math.sin(0.37 * k) for k in range(400)]
    ref = Controller(ControllerConfig(enable_time=1.5))  # h = 0.01: sample 150 is the first controlled one
    switched = Controller(ControllerConfig())
    switched.engaged = False
    got = []
    for k, y in enumerate(ys):
        if k == 150:
            switched.engaged = True
        got.append(switched.step(y))
    want = [ref.step(y) for y in ys]
    assert got == want and switched.z == ref.z
    assert got[:150] == [0.0] * 150 and all(v != 0.0 for v in got[150:])
    # and disengaging again: zero from the next step, the configuration untouched
    switched.engaged = False
    assert switched.step(1.3) == 0.0 and switched.config == ControllerConfig()


def test_output_and_rate_limits():
    ctl = Controller(ControllerConfig(output_limit=0.05))
    vs = [ctl.step(1.2 + 0.3 * math.sin(0.5 * k)) for k in range(300)]
    assert max(abs(v) for v in vs) == pytest.approx(0.05)
    assert ctl.limited_count > 0
    ctl = Controller(ControllerConfig(rate_limit=2.0))   # at most 0.02 per sample
    vs = [ctl.step(1.2 + 0.3 * math.sin(0.5 * k)) for k in range(300)]
    steps = [abs(b - a) for a, b in zip([0.0] + vs, vs)]
    assert max(steps) <= 0.02 + 1e-15
    assert max(steps) == pytest.approx(0.02)


def test_plain_law_is_pd_to_the_setpoint_minus_z3():
    cfg = ControllerConfig(observer="plain", kp=16.0, kd=8.0, setpoint=1.3)
    ctl = Controller(cfg)
    for y in (1.0, 1.1, 1.25):
        v = ctl.step(y)
        z1, z2, z3 = ctl.z
        assert v == pytest.approx(16.0 * (1.3 - z1) - 8.0 * z2 - z3)


def test_non_finite_measurement_is_rejected_and_state_kept():
    ctl = Controller()
    ctl.step(1.2)
    before = (ctl.z, ctl.k, ctl.v)
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(MeasurementError, match="finite"):
            ctl.step(bad)
    assert (ctl.z, ctl.k, ctl.v) == before
    with pytest.raises((MeasurementError, TypeError, ValueError)):
        ctl.step("garbage")


def test_reset_and_set_config_keep_the_contract():
    ctl = Controller()
    for k in range(20):
        ctl.step(1.2 + 0.01 * k)
    ctl.reset(1.5)
    assert ctl.z == (1.5, 0.0, 0.0) and ctl.k == 0 and ctl.v == 0.0
    for k in range(20):
        ctl.step(1.5)
    z = ctl.z
    ctl.set_config(ctl.config.replace(beta3=3e4, observer="linear"))
    assert ctl.z == z                         # estimates kept
    assert ctl.config.observer == "linear"
    v = ctl.step(1.5)
    assert v == -ctl.z[2]
    ctl.set_config(ctl.config.replace(enabled=False))
    assert ctl.step(1.5) == 0.0
    # changing h keeps the time running on
    t = ctl.t
    ctl.set_config(ctl.config.replace(h=0.005, enabled=True))
    ctl.step(1.5)
    assert ctl.t == pytest.approx(t + 0.005)


def test_v_applied_override_feeds_the_observer():
    a, b = Controller(), Controller()
    for y in (1.2, 1.25, 1.3):
        a.step(y, v_applied=0.0)
        b.step(y)
    assert a.z != b.z


def test_predict_lets_the_sample_time_pass_running_the_model_without_correction():
    ctl = Controller(ControllerConfig())
    for y in (1.2, 1.21, 1.19):
        v = ctl.step(y)
    z, k, t = ctl.z, ctl.k, ctl.t
    twin = make_observer(ctl.config)
    twin.set_state(z)
    twin.update(z[0], v)            # the model step: the measurement equals the estimate, e = 0
    assert ctl.predict() == v       # the last control is held
    assert ctl.z == twin.z          # the estimates ran the model over the interval
    assert ctl.z[2] == z[2]         # no correction of the disturbance estimate without a measurement
    assert ctl.k == k + 1 and ctl.t == pytest.approx(t + ctl.config.h)
    ctl.step(1.2)                   # the next sample is at its own time
    assert ctl.t_last == pytest.approx(t + ctl.config.h)


@pytest.mark.parametrize("observer", ["han", "linear", "plain"])
def test_a_late_input_correction_replays_to_the_estimates_of_the_right_input(observer):
    ys = 1.2 + 0.05 * np.sin(0.3 * np.arange(40))
    cfg = ControllerConfig(observer=observer)
    held = {9: 0.3, 20: -0.2}  # the plant held another input over [t_9, t_10) and [t_20, t_21)
    late, sent = Controller(cfg), []
    for k, y in enumerate(ys):
        sent.append(late.step(y))
        if k - 3 in held:  # the news arrives three samples after the interval was integrated
            assert late.correct_input(k - 3, held[k - 3]) is True
    truth = Controller(cfg)
    for k, y in enumerate(ys):
        truth.step(y, v_applied=None if k == 0 else held.get(k - 1, sent[k - 1]))
    assert late.z == truth.z  # bit for bit: the replay is the same arithmetic
    assert late.input_corrections == 2
    assert late.correct_input(9, 0.3) is False  # the same news again changes nothing


def test_an_input_known_before_its_interval_is_used_by_the_next_update():
    a, b = Controller(), Controller()
    a.step(1.2)
    b.step(1.2)
    assert a.correct_input(0, 0.7) is True        # not integrated yet: kept for sample 1
    a.step(1.21)
    b.step(1.21, v_applied=0.7)
    assert a.z == b.z


@pytest.mark.parametrize("lost", [False, True])
def test_news_that_overtakes_its_measurement_is_applied_once_the_sample_is_processed(lost):
    """A controller behind the plant (why its answer was late) gets the plant's news of sample k
    before the measurement y_k: it is kept and applied when sample k's control is known, so the
    estimates are those of the input the plant applied (lost: sample k's measurement never comes and
    the observer predicts through it)."""
    ys = 1.2 + 0.05 * np.sin(0.3 * np.arange(30))
    held = {12: -0.25}
    early, truth, sent = Controller(), Controller(), []
    for k, y in enumerate(ys):
        if k == 12:
            assert early.correct_input(12, held[12]) is False  # not processed yet: kept
            assert early.input_corrections == 0
        sent.append(early.predict() if (lost and k == 12) else early.step(y))
    assert early.input_corrections == 1
    for k, y in enumerate(ys):
        v_app = None if k == 0 else held.get(k - 1, sent[k - 1])
        if lost and k == 12:
            truth.predict(v_applied=v_app)
        else:
            truth.step(y, v_applied=v_app)
    assert early.z == truth.z  # bit for bit
    ignored = Controller()
    ignored.step(1.2)
    assert ignored.correct_input(5, 0.4) is False
    ignored.reset(None)  # a re-initialisation forgets it
    for y in ys[:8]:
        ignored.step(y)
    assert ignored.input_corrections == 0


def test_a_reset_after_a_long_gap_keeps_the_news_of_the_samples_after_it():
    """A controller stalled past max_prediction_samples finds, when it resumes, the plant's news of the
    samples queued after the gap (taken before their measurements, as the node does) and is then
    re-initialised at the first of them: those news must survive the reset, renumbered, so that the
    estimates are those of a controller re-initialised there that integrates what the plant applied
    (dropped, every later estimate would be off)."""
    ys = 1.2 + 0.05 * np.sin(0.3 * np.arange(40))
    first = 20                             # the re-initialised controller's sample 0 is old sample 20
    held = {21: -0.25, 23: 0.1}            # the plant held other inputs over [t_21, t_22) and [t_23, t_24)
    kept = Controller()
    for y in ys[:10]:
        kept.step(y)
    for j, v in held.items():              # news of samples not processed yet: kept for later
        assert kept.correct_input(j - 10 + kept.k, v) is False
    kept.reset(None, t0=first * 0.01, keep_news_from=kept.k + (first - 10))
    truth, sent = Controller(), []
    truth.reset(None, t0=first * 0.01)
    for k, y in enumerate(ys[first:]):
        sent.append(kept.step(y))
        truth.step(y, v_applied=None if k == 0 else held.get(first + k - 1, sent[k - 1]))
    assert kept.input_corrections == len(held)
    assert kept.z == truth.z               # bit for bit
    assert kept.t == truth.t
    dropped = Controller()                 # without keep_news_from every news is forgotten (the old way)
    for y in ys[:10]:
        dropped.step(y)
    dropped.correct_input(11, -0.25)
    dropped.reset(None, t0=first * 0.01)
    for y in ys[first:]:
        dropped.step(y)
    assert dropped.z != truth.z


def test_a_reset_keeps_the_counters():
    """The node's final statistics are the whole run's: a re-initialisation (after lost measurements)
    must not zero them (a soak reported 6444 corrections of 46342 news, those after its one reset)."""
    ctl = Controller(ControllerConfig(output_limit=0.01))
    for y in (1.2, 1.3, 1.1, 1.25):
        ctl.step(y)
    assert ctl.correct_input(1, 0.5) is True
    ctl.correct_input(-5, 0.5)  # not in the history: too late
    counts = (ctl.limited_count, ctl.input_corrections, ctl.late_corrections)
    assert counts[0] > 0 and counts[1:] == (1, 1)
    ctl.reset(None, t0=1.0)
    assert (ctl.limited_count, ctl.input_corrections, ctl.late_corrections) == counts
    assert ctl.k == 0 and ctl.v == 0.0 and ctl.t == 1.0


def test_commanded_input_ignores_corrections():
    a = Controller(ControllerConfig(observer_input="commanded"))
    b = Controller(ControllerConfig(observer_input="commanded"))
    for y in (1.2, 1.21, 1.19):
        a.step(y)
        b.step(y, v_applied=5.0)
    assert a.correct_input(0, 9.0) is False
    assert a.z == b.z


def test_corrections_older_than_the_history_are_counted_not_replayed():
    from gear_adrc.controller import HISTORY
    ctl = Controller()
    for _ in range(HISTORY + 5):
        ctl.step(1.2)
    z = ctl.z
    assert ctl.correct_input(0, 1.0) is False
    assert ctl.late_corrections == 1 and ctl.z == z
