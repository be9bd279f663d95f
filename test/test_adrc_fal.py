"""gear_adrc.fal: continuity at delta, oddness, the linear zone, and the three forms agreeing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_adrc.compiled import fal_nb
from gear_adrc.fal import fal, fal_array


@pytest.mark.parametrize("alpha, delta", [(0.5, 0.05), (0.5, 0.25), (0.25, 0.1), (0.75, 1.0), (1.0, 0.3)])
def test_fal_is_continuous_at_delta_and_odd(alpha, delta):
    for d in (delta, -delta):
        inside = fal(d, alpha, delta)
        outside = fal(d * (1 + 1e-12), alpha, delta)
        assert inside == pytest.approx(math.copysign(delta ** alpha, d), rel=1e-12)
        assert outside == pytest.approx(inside, rel=1e-10)
    for e in np.linspace(-3.0, 3.0, 601):
        assert fal(-e, alpha, delta) == -fal(e, alpha, delta)
    # inside the zone it is linear with slope delta^(alpha-1), outside |e|^alpha sign(e)
    assert fal(0.5 * delta, alpha, delta) == pytest.approx(0.5 * delta * delta ** (alpha - 1))
    assert fal(2.0 * delta, alpha, delta) == pytest.approx((2.0 * delta) ** alpha)
    assert fal(0.0, alpha, delta) == 0.0


def test_fal_with_alpha_one_is_the_identity_and_the_three_forms_agree():
    e = np.linspace(-2, 2, 401)
    assert np.allclose([fal(x, 1.0, 0.1) for x in e], e)
    ref = np.array([fal(x, 0.5, 0.05) for x in e])
    assert np.array_equal(fal_array(e, 0.5, 0.05), ref)
    assert np.array_equal(np.array([fal_nb(x, 0.5, 0.05) for x in e]), ref)


def test_fal_zoned_with_the_precomputed_slope_is_fal_bit_for_bit():
    from gear_adrc.compiled import fal_zoned_nb
    from gear_adrc.fal import fal_slope, fal_zoned
    rng = np.random.default_rng(1)
    for alpha, delta in [(0.5, 0.05), (0.5, 0.25), (0.3, 0.1), (1.0, 0.2)]:
        g = fal_slope(alpha, delta)
        for e in np.concatenate([rng.normal(0, delta, 300), rng.normal(0, 5 * delta, 300), [delta, -delta, 0.0]]):
            ref = fal(float(e), alpha, delta)
            assert fal_zoned(float(e), alpha, delta, g) == ref
            assert fal_zoned_nb(float(e), alpha, delta, g) == ref
