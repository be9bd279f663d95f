"""gear_adrc.robustness: seeded draws, the same numbers whatever the backend and worker count."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gear_adrc.config import ControllerConfig
from gear_adrc.design import DesignPoint, Problem, SettingError
from gear_adrc.robustness import draw_points, monte_carlo
from gear_sim.execution import Backend
from gear_sim.params import GearParams

BASE = DesignPoint(GearParams(), ControllerConfig(), noise_std=1e-3)
PROBLEM = Problem(BASE, duration=80.0, settle_time=40.0)
KW = dict(mismatch=dict(xi=0.2, fav=0.2, k1=0.2, fe=0.1), delay_max=2, omegas=(0.8, 2.0), chunk=4)


def test_same_seed_same_numbers_for_any_worker_count():
    serial = monte_carlo(PROBLEM, 10, 5, **KW)
    pool = monte_carlo(dataclasses.replace(PROBLEM, backend=Backend("pool", workers=2)), 10, 5, **KW)
    for k in serial.metrics:
        assert np.array_equal(serial.metrics[k], pool.metrics[k], equal_nan=True), k
    for k in serial.draws:
        assert np.array_equal(serial.draws[k], pool.draws[k]), k
    assert serial.summary == pool.summary
    # the draws vary within the bounds, and another seed draws otherwise
    xi = serial.draws["xi"]
    assert np.all(np.abs(xi / 0.06 - 1) <= 0.2) and np.ptp(xi) > 0.02
    other = monte_carlo(PROBLEM, 10, 6, **KW)
    assert not np.array_equal(other.draws["xi"], xi)
    assert set(serial.draws["delay"]) <= {0, 1, 2} and len(set(serial.draws["delay"])) > 1


def test_summary_holds_the_probability_and_the_worst_case_with_its_draw():
    r = monte_carlo(PROBLEM, 8, 1, **KW)
    assert [s["omega"] for s in r.summary] == [0.8, 2.0]
    for s in r.summary:
        sel = np.isclose(r.draws["omega"], s["omega"])
        assert s["p_in_mesh"] == pytest.approx(np.mean(r.in_mesh[sel]))
        w = s["worst"]
        assert w["metrics"]["ptp_reduction"] == pytest.approx(np.min(r.metrics["ptp_reduction"][sel]))
        assert w["draw"]["xi"] == r.draws["xi"][sel][w["run"]]


def test_a_draw_depends_only_on_seed_band_and_run():
    a, da = draw_points(BASE, (0.8, 2.0), 5, 3, mismatch=dict(xi=0.3))
    b, db = draw_points(BASE, (0.8, 2.0), 9, 3, mismatch=dict(xi=0.3))
    assert np.array_equal(da["xi"][:5], db["xi"][:5])
    assert np.all(da["fav"] == 0.2)                  # no mismatch asked for fav
    with pytest.raises(SettingError, match="mismatch omega: unknown plant parameter"):
        draw_points(BASE, (0.8,), 2, 0, mismatch=dict(omega=0.1))
    with pytest.raises(SettingError, match="mismatch xi: the fraction must be >= 0 and < 1, got 1.5"):
        draw_points(BASE, (0.8,), 2, 0, mismatch=dict(xi=1.5))
