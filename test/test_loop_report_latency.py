"""gear_loop.report.latency: the loop latency per sample from the source time stamps."""
from __future__ import annotations

import numpy as np

from gear_loop.report import loop_latency
from report_sessions import N, ONE_WORKER

pytestmark = ONE_WORKER  # report_sessions' fixtures: built once, by one worker


def test_latency_is_the_source_time_difference(loaded):
    session, samples = loaded
    lat = loop_latency(session, samples)
    assert len(lat.k) == N + 1
    np.testing.assert_allclose(lat.source_s, 3e-4, atol=1e-9)
    np.testing.assert_allclose(lat.receive_s, 3e-4, atol=1e-9)
    assert lat.diagnostics["samples"] == N
