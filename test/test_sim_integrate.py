"""gear_sim.integrate: the RK4 tableau and its order conditions, fourth-order convergence on a
problem with a known solution, the reference integrator, the generated step source, argument errors."""
import math

import numpy as np
import pytest

from gear_sim.integrate import RK4_A, RK4_B, RK4_C, RK4_DENOMINATOR, RK4_WEIGHTS, integrate_held, rk4_step_source
from gear_sim.kernels import kernels_for
from gear_sim.params import ParameterError
from gear_sim.plant import GearPlant
from gear_sim.systems import LINEAR_OSCILLATOR


def test_tableau_identities_and_order_conditions():
    A, b, c = RK4_A, RK4_B, RK4_C
    assert np.allclose(A.sum(axis=1), c)          # row-sum condition
    assert b.sum() == pytest.approx(1.0)          # order 1
    assert b @ c == pytest.approx(1 / 2)          # order 2
    assert b @ c ** 2 == pytest.approx(1 / 3)     # order 3
    assert b @ (A @ c) == pytest.approx(1 / 6)
    assert b @ c ** 3 == pytest.approx(1 / 4)     # order 4
    assert b @ (c * (A @ c)) == pytest.approx(1 / 8)
    assert b @ (A @ c ** 2) == pytest.approx(1 / 12)
    assert b @ (A @ (A @ c)) == pytest.approx(1 / 24)
    assert np.allclose(np.triu(A), 0.0)           # explicit


def linear_exact(t, zeta, k, a, w, x0, v0):
    """Exact solution of x'' + 2ζx' + kx = a cos ωt (underdamped)."""
    den = (k - w * w) ** 2 + (2 * zeta * w) ** 2
    A = a * (k - w * w) / den
    B = a * 2 * zeta * w / den
    xp0, vp0 = A, B * w
    wd = math.sqrt(k - zeta * zeta)
    c1 = x0 - xp0
    c2 = (v0 - vp0 + zeta * c1) / wd
    return math.exp(-zeta * t) * (c1 * math.cos(wd * t) + c2 * math.sin(wd * t)) + A * math.cos(w * t) + B * math.sin(w * t)


@pytest.mark.parametrize("impl", ["compiled", "numpy"])
def test_fourth_order_convergence_on_forced_linear_oscillator(impl):
    zeta, k, a, w = 0.05, 1.0, 1.0, 0.7
    p = LINEAR_OSCILLATOR.param_vector(dict(zeta=zeta, k=k, a=a, omega=w))
    T_end, x0 = 10.0, (0.3, -0.2)
    exact = linear_exact(T_end, zeta, k, a, w, *x0)
    K = kernels_for(LINEAR_OSCILLATOR)
    errors = []
    steps = [50, 100, 200, 400]
    for n in steps:
        if impl == "compiled":
            x1, _ = K.rk4_held(p, x0[0], x0[1], 0.0, T_end, n, 0.0)
        else:
            f = lambda t, y, u: np.array([y[1], -2 * zeta * y[1] - k * y[0] + a * math.cos(w * t) + u])
            _, ys = integrate_held(f, 0.0, x0, T_end, 1, substeps=n)
            x1 = ys[-1, 0]
        errors.append(abs(x1 - exact))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]
    assert all(3.8 < o < 4.3 for o in orders), orders


def test_generated_step_source_follows_the_tableau():
    lines = rk4_step_source(("y",), ("y_new",), "dt", lambda i, s: f"f({s[0]})", "")
    assert lines == ["k0_0, = f(y)", "s1_0 = y + 0.5 * dt * k0_0", "k1_0, = f(s1_0)",
                     "s2_0 = y + 0.5 * dt * k1_0", "k2_0, = f(s2_0)", "s3_0 = y + dt * k2_0", "k3_0, = f(s3_0)",
                     "y_new = y + dt / 6.0 * (k0_0 + 2.0 * k1_0 + 2.0 * k2_0 + k3_0)"]
    assert np.allclose(RK4_WEIGHTS / RK4_DENOMINATOR, RK4_B)
    # executing the generated step on y' = y gives the degree-4 Taylor polynomial of exp(dt)
    ns = {"f": lambda y: (y,), "y": 1.0, "dt": 0.1}
    exec("\n".join(lines), ns)
    assert ns["y_new"] == pytest.approx(1 + 0.1 + 0.1 ** 2 / 2 + 0.1 ** 3 / 6 + 0.1 ** 4 / 24, rel=1e-15)


def test_integrator_argument_errors():
    with pytest.raises(ParameterError, match="h must be > 0"):
        integrate_held(lambda t, y, u: y, 0.0, [1.0], 0.0, 1)
    with pytest.raises(ParameterError, match="substeps must be an integer >= 1"):
        GearPlant(substeps=0)
    with pytest.raises(ParameterError, match="actuator_limit must be > 0"):
        GearPlant(actuator_limit=0.0)
