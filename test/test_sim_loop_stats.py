"""gear_sim.loop.stats: the latency histogram and the loop statistics (pure Python, no ROS)."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from gear_sim.loop.stats import ControllerLoopStats, LatencyHistogram, PlantLoopStats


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
    assert h.percentiles(50, 99, 100) == (h.percentile(50), h.percentile(99), h.max)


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
