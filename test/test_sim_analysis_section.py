"""gear_sim.analysis.section: the stroboscopic section of a sampled trajectory (cubic Hermite)."""
from __future__ import annotations

import math

import numpy as np

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_sim.analysis.section import sampled_poincare_section
from gear_sim.params import GearParams


def test_poincare_section_hermite_is_accurate():
    h = 0.01
    t = np.arange(0, 100, h)
    omega = 1.3
    u, du = np.sin(0.7 * t) + 0.1 * np.cos(2.1 * t), 0.7 * np.cos(0.7 * t) - 0.21 * np.sin(2.1 * t)
    s = sampled_poincare_section(t, u, du, omega, start=10.0, h=h)
    T = 2 * math.pi / omega
    assert s.n[0] == math.ceil(10.0 / T) and s.t[-1] <= t[-1]
    exact = np.sin(0.7 * s.t) + 0.1 * np.cos(2.1 * s.t)
    assert np.max(np.abs(s.u - exact)) < 1e-9
    # a gap in the samples gives no point inside it
    keep = (t < 40) | (t > 41)
    s2 = sampled_poincare_section(t[keep], u[keep], du[keep], omega, h=h)
    assert not np.any((s2.t > 40) & (s2.t < 41))


def test_period_one_orbit_has_one_section_point(tmp_path):
    """Band 1 (ω = 0.5) is period-1: after the transient u(nT) is one point."""
    res = simulate(GearParams(omega=0.5), ControllerConfig(), 60000, control_on_time=math.inf)
    s = sampled_poincare_section(res.t, res.x1, res.x2, 0.5, start=400.0, h=res.h)
    assert len(s.u) >= 10 and np.ptp(s.u) < 1e-4 and np.ptp(res.x1[res.t >= 400]) > 0.1
