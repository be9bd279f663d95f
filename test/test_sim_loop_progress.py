"""gear_sim.loop.progress: the recorder's progress message and the plant's wait on it."""
from __future__ import annotations

import pytest

from gear_sim.loop.progress import Progress, RecorderLag


def test_progress_round_trip_and_bad_messages():
    p = Progress.from_array("/gear/displacement,/clock", [12.0, 11.0])
    assert p.topics == ("/gear/displacement", "/clock") and p.taken == (12, 11)
    assert Progress.from_array(p.label, p.taken) == p
    assert p.of("/clock") == 11 and p.of("/other") is None
    assert Progress.from_array("", []) == Progress((), ())
    with pytest.raises(ValueError, match="2 topics in the label but 1 values"):
        Progress.from_array("/a,/b", [1.0])
    with pytest.raises(ValueError, match=r"/b: nan is not a sequence number"):
        Progress.from_array("/a,/b", [1.0, float("nan")])
    with pytest.raises(ValueError, match=r"/a: -1.0 is not a sequence number"):
        Progress.from_array("/a", [-1.0])
    with pytest.raises(ValueError, match=r"/a: 1.5 is not"):
        Progress.from_array("/a", [1.5])


def test_the_plant_waits_only_when_a_known_topic_is_more_than_max_lag_ahead():
    lag = RecorderLag(max_lag=10, timeout_s=2.0)
    pub = {"/y": 100, "/u": 100}
    assert not lag.must_wait(pub, 0.0)  # no recorder reported: never wait
    lag.update(Progress(("/y", "/u", "/other"), (95, 90, 0)), 0.0)
    assert lag.ahead(pub) == 10 and not lag.must_wait(pub, 0.1)  # /other: not ours, ignored
    pub["/u"] = 101
    assert lag.ahead(pub) == 11 and lag.must_wait(pub, 0.2) and lag.waits == 1
    lag.update(Progress(("/y", "/u", "/other"), (99, 99, 0)), 0.3)
    assert not lag.must_wait(pub, 0.3)


def test_waiting_is_given_up_after_timeout_without_progress_but_not_after_an_idle_spell():
    lag = RecorderLag(max_lag=5, timeout_s=1.0)
    lag.update(Progress(("/y",), (10,)), 0.0)
    # the loop was idle for a long time (progress unchanged because nothing was published), then runs ahead
    assert lag.must_wait({"/y": 16}, 100.0)
    assert lag.must_wait({"/y": 16}, 100.9)  # the wait has lasted 0.9 s: still waiting
    lag.update(Progress(("/y",), (10,)), 100.95)  # the same report again is no progress
    assert not lag.must_wait({"/y": 16}, 101.1) and lag.gave_up
    assert not lag.must_wait({"/y": 1000}, 101.2)  # for good


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="max_lag must be an integer > 0"):
        RecorderLag(0, 1.0)
    with pytest.raises(ValueError, match="timeout_s must be > 0"):
        RecorderLag(5, 0.0)
