"""gear_sim.systems: the other forced systems (Duffing) against finite differences."""
import numpy as np

from gear_sim.systems import DUFFING


def test_duffing_jacobian_matches_finite_differences():
    p = tuple(DUFFING.param_vector())
    x1, x2, eps = 0.8, -0.3, 1e-6
    j = DUFFING.jacobian(x1, x2, 0.5, 0.1, 0.0, p)
    f = lambda a, b: np.array(DUFFING.field(a, b, 0.5, 0.1, 0.0, p))
    fd = np.column_stack([(f(x1 + eps, x2) - f(x1 - eps, x2)) / (2 * eps), (f(x1, x2 + eps) - f(x1, x2 - eps)) / (2 * eps)])
    assert np.allclose(np.array(j).reshape(2, 2), fd, atol=1e-7)
