"""gear_sim.analysis.shooting: periodic orbits by Newton on P^n(x) = x, monodromy, located kinks."""
import math

import numpy as np
import pytest

from gear_sim.analysis.shooting import ShootingError, ShootingSettings, flow, kink_error, shoot
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR


def forward(system, p, x0, periods, N=400):
    """x(nT) after ``periods`` periods of the sweep kernel (the independent fixed-step integration)."""
    pts, ext = kernels_for(system).poincare(np.asarray(p, float)[None, :], np.asarray(x0, float)[None, :],
                                            N, periods - 1, 1)
    return pts[0, 0], ext[0]


def test_linear_oscillator_orbit_and_multipliers_in_closed_form():
    zeta, k, a, w = 0.05, 1.0, 1.0, 0.7
    o = shoot(LINEAR_OSCILLATOR, dict(zeta=zeta, k=k, a=a, omega=w), (0.0, 0.0))
    H = a / (k - w * w + 2j * zeta * w)           # x(t) = Re(H e^{iωt})
    assert o.x == pytest.approx([H.real, (1j * w * H).real], abs=1e-7)  # RK4 error at h = T/400
    T = 2 * math.pi / w
    mu = np.exp((-zeta + 1j * math.sqrt(k - zeta * zeta)) * T)
    assert sorted(o.multipliers, key=lambda z: z.imag) == pytest.approx([mu.conjugate(), mu], abs=1e-7)
    assert o.stable and o.period == 1 and o.iterations <= 2
    assert o.x1_max == pytest.approx(abs(H), abs=1e-7) and o.x1_min == pytest.approx(-abs(H), abs=1e-7)
    assert o.x1_rms == pytest.approx(abs(H) / math.sqrt(2), rel=1e-6)


def test_gear_pair_in_mesh_orbit_matches_a_long_forward_integration():
    p = GEAR_PAIR.param_vector(omega=0.66)
    o = shoot(GEAR_PAIR, p, (1.3, 0.0))
    assert o.regime == "in mesh" and o.x1_min > 1.0 and o.crossings == 0
    end, ext = forward(GEAR_PAIR, p, (1.2, 0.0), 600)
    assert o.x == pytest.approx(end, abs=1e-9)
    assert o.x1_min == pytest.approx(ext[0], abs=1e-4) and o.x1_max == pytest.approx(ext[1], abs=1e-4)
    # in mesh the system is linear (Mathieu type): det M = exp(-2ξT) and both exponents are -ξ
    T = GEAR_PAIR.period(p)
    assert np.abs(o.multipliers) == pytest.approx([math.exp(-0.06 * T)] * 2, rel=1e-8)
    assert o.stable


def test_monodromy_matches_finite_differences_of_the_flow():
    p = GEAR_PAIR.param_vector(omega=0.66)
    x = np.array([0.2, 0.4])
    f = flow(GEAR_PAIR, p, x)
    assert f.crossings >= 2
    eps = 1e-6
    fd = np.column_stack([(flow(GEAR_PAIR, p, x + eps * e).x - flow(GEAR_PAIR, p, x - eps * e).x) / (2 * eps)
                          for e in np.eye(2)])
    assert f.monodromy == pytest.approx(fd, abs=1e-6)
    assert np.linalg.det(f.monodromy) == pytest.approx(math.exp(-0.12 * GEAR_PAIR.period(p)), rel=1e-7)


def test_located_kinks_converge_at_fourth_order_where_fixed_steps_do_not():
    params = dict(omega=0.66)
    ref = shoot(GEAR_PAIR, params, (0.2, 0.4), settings=ShootingSettings(steps_per_period=3200))
    assert ref.regime == "single-sided impact" and ref.crossings == 2
    coarse = shoot(GEAR_PAIR, params, (0.2, 0.4), settings=ShootingSettings(steps_per_period=200))
    assert coarse.x == pytest.approx(ref.x, abs=1e-7)
    assert coarse.multipliers == pytest.approx(ref.multipliers, abs=1e-6)
    err = kink_error(GEAR_PAIR, params, (0.2, 0.4), settings=ShootingSettings(steps_per_period=200))
    assert err.fixed.located is False and err.located.located is True
    # the fixed step's monodromy carries an O(h) error from stepping over the kinks
    assert err.multiplier_error > 1e-3 and err.multiplier_error > 100 * np.max(np.abs(coarse.multipliers
                                                                                       - ref.multipliers))


def test_stable_orbit_is_reached_by_forward_integration_from_nearby():
    p = GEAR_PAIR.param_vector(omega=0.66)
    o = shoot(GEAR_PAIR, p, (0.2, 0.4))
    assert o.stable
    near = o.x + np.array([1e-3, -1e-3])
    assert flow(GEAR_PAIR, p, near, 300).x == pytest.approx(o.x, abs=1e-9)
    # the sweep kernel's fixed steps over the kinks land within the kink error of the located orbit
    end, _ = forward(GEAR_PAIR, p, near, 400)
    err = kink_error(GEAR_PAIR, p, o.x)
    assert np.max(np.abs(end - o.x)) == pytest.approx(err.point_error, rel=1e-3)


def test_duffing_period_1_orbit_is_a_fixed_point_of_the_sweep_kernel():
    p = DUFFING.param_vector(gamma=0.1, omega=1.4)
    o = shoot(DUFFING, p, (1.0, 0.0))
    end, _ = forward(DUFFING, p, o.x, 1)
    assert end == pytest.approx(o.x, abs=1e-9)
    assert np.prod(o.multipliers).real == pytest.approx(math.exp(-0.3 * DUFFING.period(p)), rel=1e-8)


def test_newton_failure_names_where_and_the_last_residual_and_step():
    with pytest.raises(ShootingError, match=r"omega=0\.66.*residual .*step") as info:
        shoot(GEAR_PAIR, dict(omega=0.66), (3.0, 2.0), settings=ShootingSettings(max_iter=1))
    assert info.value.residual > 0 and info.value.iterations == 1


def test_bad_arguments_name_the_argument():
    with pytest.raises(ParameterError, match="period"):
        shoot(GEAR_PAIR, None, period=0)
    with pytest.raises(ParameterError, match="x0"):
        shoot(GEAR_PAIR, None, (np.nan, 0.0))
    with pytest.raises(ParameterError, match="steps_per_period"):
        ShootingSettings(steps_per_period=2)


def test_a_saddle_started_on_is_not_called_an_attractor():
    """The unforced double well's saddle (0, 0) is a fixed point of the period map that the basin grid
    starts on exactly; its multipliers say unstable, so it is no attractor and its cell is unresolved."""
    from gear_sim.analysis.attractors import UNRESOLVED, Box
    from gear_sim.analysis.basins import basins_of_attraction
    from gear_sim.analysis.shooting import cycle_is_unstable
    from gear_sim.execution import Backend

    p = DUFFING.param_vector(gamma=0.0)
    assert cycle_is_unstable(DUFFING, p, np.zeros((1, 2)), 400, 1e-6)
    assert not cycle_is_unstable(DUFFING, p, np.array([[1.0, 0.0]]), 400, 1e-6)  # a well's bottom: stable
    b = basins_of_attraction(DUFFING, dict(gamma=0.0), box=Box((-2, -2), (2, 2)), shape=(61, 61),
                             backend=Backend("serial"))
    assert len(b.attractors) == 2
    assert sorted(round(float(a.points[0, 0])) for a in b.attractors) == [-1, 1]
    assert b.labels[30, 30] == UNRESOLVED   # the cell at (0, 0)
    assert np.count_nonzero(b.labels == UNRESOLVED) == 1
