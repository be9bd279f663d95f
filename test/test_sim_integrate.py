"""RK4: tableau identities, fourth-order convergence on a problem with a known
solution, the compiled kernels against the reference, the Jacobians against
finite differences."""
import math

import numpy as np
import pytest

from gear_sim.integrate import RK4_A, RK4_B, RK4_C, RK4_DENOMINATOR, RK4_WEIGHTS, integrate_held, rk4_step_source
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR, gear_field, gear_forcing, jacobian, rhs
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import GearPlant
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR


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


def test_held_input_enters_as_b0_v():
    # inside the backlash with no forcing terms that matter: u'' = fav + fe w^2 cos + v
    p = GearParams(xi=0.0, k1=0.0, fe=0.0, fav=0.0, omega=1.0)
    plant = GearPlant(p, h=0.5, substeps=5, x0=(0.0, 0.0))
    plant.step(0.8)
    x1, x2, t = plant.x1, plant.x2, plant.t
    assert x1 == pytest.approx(0.5 * 0.8 * 0.5 ** 2, rel=1e-12)  # free flight: x = v t^2 / 2
    assert x2 == pytest.approx(0.8 * 0.5, rel=1e-12)
    assert t == pytest.approx(0.5)


def test_compiled_plant_step_equals_reference_integrator():
    params = GearParams(omega=1.6)
    plant = GearPlant(params, h=0.01, substeps=10, x0=(1.2, 0.0))
    vs = np.sin(np.arange(300) * 0.05)
    for v in vs:
        plant.step(v)
    _, ys = integrate_held(lambda t, y, u: rhs(t, y, params, u), 0.0, [1.2, 0.0], 0.01, 300, 10, vs)
    assert np.max(np.abs(ys[-1] - plant.state)) < 1e-12
    assert plant.t == pytest.approx(3.0, abs=1e-15)


def _textbook_rk4_held(x1, x2, t, h, substeps, v, p):
    """The classical RK4 step written out by hand (the form the kernels had before they were generated)."""
    dt = h / substeps
    for k in range(substeps):
        ts = t + k * dt
        qa0, qa1 = gear_forcing(ts, p)
        qb0, qb1 = gear_forcing(ts + 0.5 * dt, p)
        qc0, qc1 = gear_forcing(ts + dt, p)
        a1, a2 = gear_field(x1, x2, qa0, qa1, v, p)
        b1, b2 = gear_field(x1 + 0.5 * dt * a1, x2 + 0.5 * dt * a2, qb0, qb1, v, p)
        c1, c2 = gear_field(x1 + 0.5 * dt * b1, x2 + 0.5 * dt * b2, qb0, qb1, v, p)
        d1, d2 = gear_field(x1 + dt * c1, x2 + dt * c2, qc0, qc1, v, p)
        x1 = x1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 = x2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    return x1, x2


def test_generated_kernel_step_is_the_textbook_step_bit_for_bit():
    p = GearParams(omega=1.3).as_array()
    K = kernels_for(GEAR_PAIR)
    a = K.rk4_held(p, 0.7, -0.1, 1.234, 0.01, 10, 0.2)
    b = _textbook_rk4_held(0.7, -0.1, 1.234, 0.01, 10, 0.2, tuple(p))
    assert a == b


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


def test_duffing_jacobian_matches_finite_differences():
    p = tuple(DUFFING.param_vector())
    x1, x2, eps = 0.8, -0.3, 1e-6
    j = DUFFING.jacobian(x1, x2, 0.5, 0.1, 0.0, p)
    f = lambda a, b: np.array(DUFFING.field(a, b, 0.5, 0.1, 0.0, p))
    fd = np.column_stack([(f(x1 + eps, x2) - f(x1 - eps, x2)) / (2 * eps), (f(x1, x2 + eps) - f(x1, x2 - eps)) / (2 * eps)])
    assert np.allclose(np.array(j).reshape(2, 2), fd, atol=1e-7)


def test_backlash_function():
    from gear_sim.model import backlash
    assert backlash(1.5) == 0.5 and backlash(-1.5) == -0.5 and backlash(0.3) == 0.0 and backlash(1.0) == 0.0


def test_integrator_argument_errors():
    with pytest.raises(ParameterError, match="h must be > 0"):
        integrate_held(lambda t, y, u: y, 0.0, [1.0], 0.0, 1)
    with pytest.raises(ParameterError, match="substeps must be an integer >= 1"):
        GearPlant(substeps=0)
    with pytest.raises(ParameterError, match="actuator_limit must be > 0"):
        GearPlant(actuator_limit=0.0)
