"""gear_sim.ros.loopstats: the latency histogram, the answer matcher and the loop statistics (pure Python, no ROS)."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from gear_sim.ros.loopstats import AnswerMatcher, ControllerLoopStats, LatencyHistogram, PlantLoopStats


def test_histogram_percentiles_match_numpy_within_bin_width():
    rng = random.Random(4)
    values = [rng.lognormvariate(math.log(300.0), 0.6) for _ in range(20000)]
    h = LatencyHistogram()
    for v in values:
        h.add(v)
    assert h.count == len(values)
    assert h.max == max(values) and h.min == min(values)
    assert h.mean == pytest.approx(sum(values) / len(values))
    for q in (50, 90, 99, 99.9):
        exact = float(np.percentile(values, q, method="inverted_cdf"))
        # the reported value is the upper edge of the bin holding the exact percentile: within 1.2 %
        assert exact <= h.percentile(q) <= exact * 1.0117, q
    assert h.percentile(100) == h.max


def test_histogram_edges_and_merge():
    h = LatencyHistogram(lowest_us=1.0, highest_us=1000.0)
    assert math.isnan(h.percentile(50))
    h.add(-5.0)   # counts as 0
    h.add(0.5)
    h.add(5e6)    # beyond the top: last bin, exact max kept
    assert h.count == 3 and h.min == 0.0 and h.max == 5e6
    assert h.percentile(50) <= 1.0
    assert h.percentile(100) == 5e6
    g = LatencyHistogram(lowest_us=1.0, highest_us=1000.0)
    g.add(10.0)
    h.merge(g)
    assert h.count == 4 and h.max == 5e6
    with pytest.raises(ValueError):
        h.merge(LatencyHistogram())
    with pytest.raises(ValueError):
        h.percentile(0)


def test_matcher_pairs_answers_in_order_and_measures_round_trip():
    m = AnswerMatcher(max_outstanding=4)
    m.sent(0, 1000)
    assert not m.answered(0)
    assert m.received(1300) == (0, 300)
    assert m.answered(0)
    m.sent(1, 2000)
    m.sent(2, 3000)        # sample 1's answer is late
    assert not m.answered(1) and not m.answered(2)
    assert m.received(3100) == (1, 1100)
    assert m.answered(1) and not m.answered(2)
    assert m.received(3200) == (2, 200)
    assert m.received(3300) is None and m.surplus == 1


def test_matcher_resync_and_overflow_declare_samples_lost():
    m = AnswerMatcher(max_outstanding=3)
    for k in range(5):
        m.sent(k, k)
    assert m.lost == 2 and m.outstanding == 3      # samples 0 and 1 dropped from the queue
    assert not m.answered(0)                        # a lost sample was never answered
    assert m.received(10) == (2, 8)
    assert m.resync() == 2 and m.lost == 4
    assert m.received(11) is None                   # a late answer after resync is surplus, not sample 5's
    m.sent(5, 20)
    assert m.received(25) == (5, 5)


def test_matcher_realigns_after_a_lost_message_but_not_in_a_backlog():
    """One lost displacement must not shift every later answer onto the previous sample."""
    period = 1_000_000
    m = AnswerMatcher(max_outstanding=12, late_ns=period, realign_after=16)
    m.sent(0, 0)                        # its answer is lost
    got = []
    for k in range(1, 40):
        t = k * period
        m.sent(k, t)
        got.append(m.received(t + 300_000))   # the answer to sample k, 0.3 ms later
    assert got[0] == (0, 1_300_000)            # first matched one behind (it could be a late answer) ...
    assert all(g[1] == 1_300_000 for g in got[:15])
    assert got[15] == (16, 300_000)            # ... until 16 in a row: realigned, sample 0 declared lost
    assert all(g == (k, 300_000) for k, g in enumerate(got[15:], start=16))
    assert m.lost == 1 and m.realigned == 1 and m.answered(39)

    # a real backlog: the controller stalls 8 periods, then answers everything in a burst
    b = AnswerMatcher(max_outstanding=12, late_ns=period, realign_after=16)
    for k in range(9):
        b.sent(k, k * period)
    burst = [b.received(9 * period + 10_000 * i) for i in range(9)]
    assert [x[0] for x in burst] == list(range(9)) and b.lost == 0 and b.realigned == 0


def test_plant_stats_rate_and_fields():
    st = PlantLoopStats(rate_hz=1000.0)
    for k in range(1001):
        st.tick(k * 1_000_000, 5_000 if k % 100 == 0 else 1_000)
        st.samples += 1
    st.deadline_misses = 3
    f = st.fields()
    assert list(f) == list(PlantLoopStats.LABELS)
    assert f["rate_hz_achieved"] == pytest.approx(1000.0)
    assert f["jitter_max_us"] == pytest.approx(5.0)
    assert 0.99 <= f["jitter_p50_us"] <= 1.02
    assert math.isnan(f["rtt_p50_us"])
    assert st.miss_fraction == pytest.approx(3 / 1001)
    text = st.report("real-time")
    assert "achieved rate 1000.0" in text and "deadline misses 3" in text


def test_controller_stats_fields():
    st = ControllerLoopStats()
    st.compute.add(40.0)
    st.measurements_rejected = 2
    f = st.fields()
    assert list(f) == list(ControllerLoopStats.LABELS)
    assert f["measurements_rejected"] == 2.0 and f["compute_max_us"] == 40.0
    assert "rejected 2" in st.report()
