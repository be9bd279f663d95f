"""gear_adrc.tune: the tuner's set meets every target when re-run through simulate; deterministic; infeasible."""
from __future__ import annotations

import dataclasses
import math

import pytest

from gear_adrc.closed_loop import BAND_OMEGAS
from gear_adrc.tune import DEFAULT_PROBLEM, Targets, recheck, tune

PROBLEM = dataclasses.replace(DEFAULT_PROBLEM, duration=150.0, settle_time=80.0)
SMALL = dict(popsize=5, maxiter=4)


@pytest.fixture(scope="module")
def tuned():
    return tune(Targets(), PROBLEM, seed=1, **SMALL)


def test_the_tuned_set_meets_every_target_in_every_band_through_simulate(tuned):
    t = tuned.targets
    assert tuned.feasible and tuned.recheck_feasible
    again = recheck(PROBLEM, tuned.config, t, omegas=BAND_OMEGAS)
    assert [b.omega for b in again] == list(BAND_OMEGAS)
    for b in again:
        assert b.in_mesh and b.delay_in_mesh, b
        assert b.ptp_reduction >= t.reduction, b
        assert b.noise_amplification <= t.noise_bound, b
    # the batched numbers are the simulate numbers
    for a, b in zip(tuned.bands, again):
        assert a.ptp_reduction == pytest.approx(b.ptp_reduction, abs=1e-9)
        assert a.noise_amplification == pytest.approx(b.noise_amplification, rel=1e-6)
    assert tuned.evaluations == len(tuned.history["score"]) >= 5 * 3 * 4


def test_the_same_seed_gives_the_same_gains(tuned):
    again = tune(Targets(), PROBLEM, seed=1, **SMALL)
    assert again.config == tuned.config


def test_targets_no_gain_set_meets_are_reported_as_infeasible_with_the_best_set():
    r = tune(Targets(reduction=0.999, noise_bound=50.0),
             dataclasses.replace(DEFAULT_PROBLEM, duration=120.0, settle_time=60.0), seed=0, popsize=3, maxiter=2)
    assert not r.feasible
    assert math.isfinite(r.score) and r.score > 0
    assert any(b.ptp_reduction < 0.999 for b in r.bands)


def test_bad_targets_name_the_bound():
    from gear_sim.params import ParameterError
    with pytest.raises(ParameterError, match="probe_noise_std must be > 0"):
        Targets(probe_noise_std=-1e-3)
    with pytest.raises(ParameterError, match="delay margin must be an integer >= 0"):
        Targets(delay=-1)
