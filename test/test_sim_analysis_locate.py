"""gear_sim.analysis.locate: folds, period doublings and grazing by Newton, and their curves over a second
parameter."""
import numpy as np
import pytest

from gear_sim.analysis.locate import locate_fold, locate_point, point_curve
from gear_sim.analysis.orbits import continue_orbit, find_orbit
from gear_sim.analysis.shooting import ShootingError, shoot
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING


def test_fold_from_a_point_0_01_away_in_a_few_newton_iterations():
    start = find_orbit(GEAR_PAIR, dict(omega=0.7018669831), (1.45, 0.03))
    f = locate_fold(GEAR_PAIR, "omega", start)
    assert 0.7118 < f.value < 0.7120 and f.iterations <= 20
    assert np.min(np.abs(f.orbit.multipliers - 1.0)) < 1e-9
    # the located orbit is a fixed point of the period map at the fold's omega
    assert f.orbit.params[GEAR_PAIR.frequency_index] == f.value
    again = find_orbit(GEAR_PAIR, f.orbit.params, f.orbit.x + 1e-9)
    assert again.x == pytest.approx(f.orbit.x, abs=1e-7)
    # located to better than 1e-6 in omega: by the fold's own property, the upper orbit exists 1e-7
    # below it (next to the fold's point) and not 1e-7 above it
    below = shoot(GEAR_PAIR, dict(omega=f.value - 1e-7), f.orbit.x)
    assert np.max(np.abs(below.x - f.orbit.x)) < 1e-3
    try:
        above = shoot(GEAR_PAIR, dict(omega=f.value + 1e-7), f.orbit.x)
    except ShootingError:
        pass
    else:
        assert np.max(np.abs(above.x - f.orbit.x)) > 0.05


def test_grazing_point_touches_the_switching_value():
    start = find_orbit(GEAR_PAIR, dict(omega=0.68), (1.4, 0.02))
    assert start.regime == "in mesh"
    g = locate_point(GEAR_PAIR, "omega", start, "grazing", side="min")
    assert abs(g.value - 0.688) <= 0.001
    assert g.orbit.x1_min == pytest.approx(1.0, abs=1e-9)


def test_fold_curve_over_fe_meets_a_continuation_at_its_end():
    start = locate_fold(GEAR_PAIR, "omega", find_orbit(GEAR_PAIR, dict(omega=0.7018669831), (1.45, 0.03)))
    curve = point_curve(GEAR_PAIR, "omega", "fe", np.linspace(0.25, 0.3, 11), start)
    assert curve.stop == "" and len(curve.points) == 11
    assert np.all(np.diff(curve.values) < 0)  # more transmission error: the upper branch dies earlier
    end = curve.points[-1]
    # an independent one-parameter continuation at fe = 0.3 finds the same fold
    o = find_orbit(GEAR_PAIR, dict(omega=0.6, fe=0.3), (1.3, 0.0))
    assert o.regime == "in mesh"
    br = continue_orbit(GEAR_PAIR, "omega", o, (0.55, 0.8))
    folds = [b.value for b in br.bifurcations if b.kind == "fold"]
    assert min(abs(v - end.value) for v in folds) < 1e-8


def test_period_doubling_located_with_multiplier_minus_one():
    o = find_orbit(GEAR_PAIR, dict(omega=1.105), (0.2, 0.4), settle_periods=300)
    pd = locate_point(GEAR_PAIR, "omega", o, "period doubling")
    assert abs(pd.value - 1.1123) < 0.002
    assert np.min(np.abs(pd.orbit.multipliers + 1.0)) < 1e-9


def test_bad_arguments_and_failures_name_what_and_where():
    o = find_orbit(DUFFING, dict(gamma=0.1, omega=1.4), (1.0, 0.0))
    with pytest.raises(ParameterError, match="kind must be one of"):
        locate_point(DUFFING, "omega", o, "cusp")
    with pytest.raises(ParameterError, match="duffing has no switching values"):
        locate_point(DUFFING, "omega", o, "grazing")
    with pytest.raises(ParameterError, match="other must be a parameter"):
        point_curve(DUFFING, "omega", "omega", [1, 2], None)
    with pytest.raises(ShootingError, match=r"duffing fold in omega near omega = .*last residual .*last step"):
        locate_fold(DUFFING, "omega", o, max_iter=1)
