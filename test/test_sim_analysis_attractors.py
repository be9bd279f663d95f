"""gear_sim.analysis.attractors: the recurrence-based attractor search on the stroboscopic map."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_sim.analysis.attractors import (CHUNK, DIVERGED, Box, SearchSettings, basin_fractions, find_attractors)
from gear_sim.analysis.classify import CHAOTIC, PERIODIC
from gear_sim.execution import Backend
from gear_sim.kernels import STATUS_DIVERGED, STATUS_PERIODIC
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR

SERIAL = Backend("serial")


def test_a_forced_linear_oscillator_has_exactly_one_attractor_the_analytic_steady_state():
    box = Box((-10.0, -10.0), (10.0, 10.0))
    r = find_attractors(LINEAR_OSCILLATOR, None, box.sample(300, 3), box=box, backend=SERIAL)
    assert len(r.attractors) == 1
    a = r.attractors[0]
    assert (a.motion.kind, a.period) == (PERIODIC, 1)
    assert np.all(r.labels == 0) and np.all(r.status == STATUS_PERIODIC)
    zeta, k, amp, w = LINEAR_OSCILLATOR.defaults
    X = amp / complex(k - w * w, 2 * zeta * w)          # x(t) = Re(X e^{iwt})
    assert np.allclose(a.points[0], [X.real, -w * X.imag], atol=1e-5)
    assert a.motion.max_exponent == pytest.approx(-zeta, abs=1e-3)


def test_the_double_well_duffing_at_weak_forcing_has_two_mirror_image_period_1_attractors():
    box = Box((-2.0, -2.0), (2.0, 2.0))
    ics = box.sample(400, 5)
    at0 = find_attractors(DUFFING, dict(gamma=0.05), ics, box=box, backend=SERIAL)
    half = find_attractors(DUFFING, dict(gamma=0.05), ics, box=box, settings=SearchSettings(phase=0.5),
                           backend=SERIAL)
    assert [a.label for a in at0.attractors] == ["period-1", "period-1"]
    assert len(half.attractors) == 2
    # x(t) -> -x(t + T/2) maps solutions to solutions: each attractor's section point at phase 0 is
    # minus the other's at phase 1/2, and the two wells are on either side of x = 0
    for a in at0.attractors:
        d = min(np.abs(b.points[0] + a.points[0]).max() for b in half.attractors)
        assert d < 1e-5
    assert sorted(np.sign([a.points[0, 0] for a in at0.attractors])) == [-1, 1]


def test_a_chaotic_set_is_found_by_recurrences_with_a_positive_exponent():
    box = Box((-3.0, -3.0), (3.0, 3.0))
    r = find_attractors(GEAR_PAIR, dict(omega=1.6), box.sample(64, 2), box=box, backend=SERIAL)
    assert len(r.attractors) == 1
    a = r.attractors[0]
    assert a.motion.kind == CHAOTIC and a.motion.max_exponent > 0.01 and a.motion.regime == "single-sided impact"
    assert a.cells is not None and a.cells.size > 20
    assert np.all(r.labels == 0)


def test_divergence_is_labelled():
    box = Box((-1.0, -1.0), (1.0, 1.0))
    # beta = 0: x'' + 0.3 x' - x = 0.1 cos wt, an unstable linear system
    r = find_attractors(DUFFING, dict(beta=0.0, gamma=0.1), box.sample(20, 1), box=box,
                        settings=SearchSettings(radius=1e3), backend=SERIAL)
    assert r.attractors == [] and np.all(r.labels == DIVERGED) and np.all(r.status == STATUS_DIVERGED)
    assert basin_fractions(r.labels, 0).diverged == 1.0


def test_labels_are_bit_identical_on_every_backend_and_worker_count():
    box = Box((-3.0, -3.0), (3.0, 3.0))
    ics = box.sample(2 * CHUNK + 77, 11)
    ref = find_attractors(GEAR_PAIR, dict(omega=0.65), ics, box=box, backend=SERIAL)
    got = find_attractors(GEAR_PAIR, dict(omega=0.65), ics, box=box, backend=Backend("pool", workers=2))
    np.testing.assert_array_equal(got.labels, ref.labels)
    np.testing.assert_array_equal(got.periods_used, ref.periods_used)
    for a, b in zip(got.attractors, ref.attractors):
        np.testing.assert_array_equal(a.points, b.points)
    assert {a.motion.regime for a in ref.attractors} == {"in mesh", "single-sided impact"}


def test_a_known_attractor_captures_trajectories_early_with_the_same_labels():
    box = Box((-3.0, -3.0), (3.0, 3.0))
    ics = box.sample(300, 4)
    free = find_attractors(GEAR_PAIR, dict(omega=0.65), ics, box=box, backend=SERIAL)
    seeded = find_attractors(GEAR_PAIR, dict(omega=0.65), ics, box=box, known=free.attractors, backend=SERIAL)
    assert np.mean(seeded.labels == free.labels) >= 0.99
    assert seeded.periods_used.sum() < 0.8 * free.periods_used.sum()


def test_fractions_carry_binomial_standard_errors():
    f = basin_fractions(np.array([0] * 30 + [1] * 70), 2)
    assert np.allclose(f.fraction, [0.3, 0.7])
    assert np.allclose(f.stderr, math.sqrt(0.3 * 0.7 / 100))


@pytest.mark.parametrize("make, words", [
    (lambda: Box((0.0, 0.0), (0.0, 1.0)), "box is empty: the x1 upper bound"),
    (lambda: Box((0.0, 0.0), (1.0, float("inf"))), "x2 bounds must be finite"),
    (lambda: Box((0.0, 0.0), (1.0, 1.0)).grid((1, 5)), "at least 2 x 2 cells"),
    (lambda: SearchSettings(tol=0.0), "tol must be a finite number > 0"),
    (lambda: SearchSettings(phase=1.0), r"phase must be in \[0, 1\)"),
    (lambda: find_attractors(DUFFING, dict(stiffness=1.0), np.zeros((2, 2))), "unknown parameter"),
    (lambda: find_attractors(DUFFING, None, np.full((2, 2), np.nan)), "ics must be finite"),
])
def test_bad_input_is_refused_naming_it(make, words):
    with pytest.raises(ParameterError, match=words):
        make()
