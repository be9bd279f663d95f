"""gear_sim.model: the gear pair's Jacobian against finite differences, the backlash function."""
import numpy as np
import pytest

from gear_sim.model import jacobian, rhs
from gear_sim.params import GearParams


@pytest.mark.parametrize("x", [(1.7, 0.3), (0.4, -0.5), (-1.6, 0.1), (2.5, -1.0)])
def test_gear_jacobian_matches_finite_differences(x):
    params = GearParams(omega=1.2)
    t = 0.37
    J = jacobian(t, np.array(x), params)
    eps = 1e-6
    fd = np.empty((2, 2))
    for j in range(2):
        dx = np.zeros(2)
        dx[j] = eps
        fd[:, j] = (rhs(t, np.array(x) + dx, params) - rhs(t, np.array(x) - dx, params)) / (2 * eps)
    assert np.allclose(J, fd, atol=1e-7)


def test_backlash_function():
    from gear_sim.model import backlash
    assert backlash(1.5) == 0.5 and backlash(-1.5) == -0.5 and backlash(0.3) == 0.0 and backlash(1.0) == 0.0
