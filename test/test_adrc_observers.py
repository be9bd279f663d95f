"""gear_adrc.observers: the extended state observers on disturbances whose value is known."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_adrc.config import ControllerConfig
from gear_adrc import compiled, law
from gear_adrc.observers import UPDATES, HanESO, LinearESO, PlainESO, make_observer


def _simulate_observer(obs, disturbance, n, h=0.01, xi=0.06, fav=0.2, x0=(1.2, 0.0), fine=20,
                       control=None):
    """Independent plant u'' = -2 xi u' - f(u) + fav + d(t) + v (RK4, `fine` steps per sample).

    Returns arrays t, x1, x2, d, z1, z2, z3 (shape (n - 1,)), with the estimates
    made from y_k aligned with the truth at t_{k+1}: the explicit-Euler update
    predicts one sample ahead.
    """
    def f(u):
        return max(u - 1.0, 0.0) + min(u + 1.0, 0.0)

    def rhs(t, a, b, v):
        return b, -2 * xi * b - f(a) + fav + disturbance(t) + v

    x1, x2 = x0
    v = 0.0
    out = np.empty((n, 7))
    dt = h / fine
    for k in range(n):
        t = k * h
        obs.update(x1, v)
        out[k] = (t, x1, x2, disturbance(t), obs.z1, obs.z2, obs.z3)
        v = 0.0 if control is None else control(obs)
        for j in range(fine):
            s = t + j * dt
            k1 = rhs(s, x1, x2, v)
            k2 = rhs(s + dt / 2, x1 + dt / 2 * k1[0], x2 + dt / 2 * k1[1], v)
            k3 = rhs(s + dt / 2, x1 + dt / 2 * k2[0], x2 + dt / 2 * k2[1], v)
            k4 = rhs(s + dt, x1 + dt * k3[0], x2 + dt * k3[1], v)
            x1 += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            x2 += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    t, x1, x2, d = out[1:, 0], out[1:, 1], out[1:, 2], out[1:, 3]
    z1, z2, z3 = out[:-1, 4], out[:-1, 5], out[:-1, 6]
    return t, x1, x2, d, z1, z2, z3


@pytest.mark.parametrize("obs", [HanESO(), LinearESO()], ids=["han", "linear"])
def test_eso_converges_to_a_constant_disturbance(obs):
    d0 = 0.37
    # the plant rests at u = 1 + fav + d0; the observer starts with z3 = 0 and must find d0
    # (a moving plant adds an O(h) bias, the explicit-Euler truncation error, see below)
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(obs, lambda t: d0, 3000, x0=(1.2 + d0, 0.0))
    late = t > 10.0
    assert np.max(np.abs(z3[late] - d0)) < 1e-6
    assert np.max(np.abs(z1[late] - x1[late])) < 1e-6
    assert np.max(np.abs(z2[late] - x2[late])) < 1e-5
    # it did start wrong: z3 = 0 at first
    assert abs(z3[0] - d0) > 0.3


def test_eso_on_a_moving_plant_has_only_the_euler_bias():
    # released away from rest, the plant rings at its natural frequency; the explicit-Euler
    # observer then carries a bias of order h d(x2')/dt in z3, small against d0
    d0 = 0.37
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(HanESO(), lambda t: d0, 3000)
    late = t > 10.0
    jerk = np.max(np.abs(np.gradient(np.gradient(x2, t), t)[late]))
    err = np.max(np.abs(z3[late] - d0))
    assert err < 1e-2 * d0
    assert err < 2 * 0.01 * jerk


def test_updated_estimates_predict_the_next_sample():
    # after update(y_k) the estimates refer to t_{k+1}; against x(t_k) they are a sample late
    obs = HanESO()
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(obs, lambda t: 0.5 * math.cos(t), 2000)
    late = t > 10.0
    ahead = np.max(np.abs(z1[late] - x1[late]))
    same = np.max(np.abs(z1[1:][late[1:]] - x1[:-1][late[1:]]))
    assert ahead < 0.05 * same


def test_eso_tracks_a_sinusoidal_disturbance_with_the_predicted_lag():
    amp, om = 0.8, 1.0
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(HanESO(), lambda t: amp * math.cos(om * t), 4000)
    late = t > 15.0
    err3 = np.max(np.abs(z3[late] - d[late]))
    # small-error linearisation: |E3/D| ~ omega * beta2_eff / beta3_eff
    # (beta2_eff = 1200 / 0.05**0.5, beta3_eff = 5e4 / 0.25**0.5)
    predicted = om * (1200 / 0.05 ** 0.5) / (5e4 / 0.25 ** 0.5) * amp
    assert err3 < 1.3 * predicted
    assert err3 > 0.5 * predicted  # a finite-bandwidth observer does lag
    assert np.max(np.abs(z1[late] - x1[late])) < 1e-3
    assert np.max(np.abs(z2[late] - x2[late])) < 0.03 * np.max(np.abs(x2[late]))


def test_plain_eso_estimates_the_whole_right_hand_side():
    amp = 0.5
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(PlainESO(), lambda t: amp * math.cos(0.5 * t), 4000)
    f = np.maximum(x1 - 1, 0) + np.minimum(x1 + 1, 0)
    total = -0.12 * x2 - f + 0.2 + d
    late = t > 15.0
    assert np.max(np.abs(z3[late] - total[late])) < 0.1
    assert np.max(np.abs(z1[late] - x1[late])) < 2e-3


def test_compensated_plant_settles_at_one_plus_fav():
    # with v = -z3 the constant disturbance is cancelled: u -> 1 + fav (in mesh)
    t, x1, x2, d, z1, z2, z3 = _simulate_observer(HanESO(), lambda t: -0.6, 12000, x0=(0.0, 0.0),
                                                  control=lambda o: -o.z3)
    assert abs(x1[-1] - 1.2) < 1e-3
    # without control the same disturbance pushes the teeth apart (u < 1)
    t, x1u, *_ = _simulate_observer(HanESO(), lambda t: -0.6, 12000, x0=(0.0, 0.0))
    assert x1u[-1] < 1.0


def test_first_update_starts_from_the_measurement_and_reset_clears():
    obs = HanESO()
    assert not obs.initialised
    obs.update(1.3, 0.0)
    assert obs.initialised and obs.z1 == pytest.approx(1.3 + 0.01 * 0.0)
    obs.update(1.31, 0.0)
    obs.reset(0.9)
    assert obs.z == (0.9, 0.0, 0.0)
    obs.reset()
    assert not obs.initialised


@pytest.mark.parametrize("kind", ["han", "linear", "plain"])
def test_the_compiled_update_and_law_are_the_python_ones_bit_for_bit(kind):
    # the batched kernel inlines gear_adrc.compiled's forms of the very functions the observers call
    cfg = ControllerConfig(observer=kind, alpha1=0.6, delta2=0.2)
    obs = make_observer(cfg)
    assert obs.update_fn is UPDATES[kind]
    obs.reset(1.0)
    fast = compiled.plain_update if kind == "plain" else compiled.han_update
    lg = law.law_gains(cfg.replace(kp=2.0, kd=0.5, rate_limit=30.0, output_limit=1.5))
    limited = False
    rng = np.random.default_rng(3)
    z = (1.0, 0.0, 0.0)
    branches = set()
    for _ in range(2000):
        y = 1.0 + 0.3 * rng.standard_normal()
        v = rng.standard_normal()
        branches.add((abs(z[0] - y) <= cfg.delta1, z[0] > 1.0))
        obs.update(y, v)
        z = fast(*z, y, v, obs.g)
        assert z == obs.z
        for plain in (False, True):
            raw, lim = law.control_law(*z, v, plain, lg)
            assert compiled.control_law(*z, v, plain, lg) == (raw, lim)
            limited |= raw != lim
    assert len(branches) == 4  # both fal zones, in and out of the backlash
    assert limited             # and the limits acted


def test_the_linear_observer_is_the_linear_formula_bit_for_bit():
    # LinearESO runs Han's update with alpha = 1; fal(e, 1, delta) must be e exactly in both branches
    cfg = ControllerConfig(observer="linear", omega_o=40.0, delta1=0.01, delta2=0.02)
    obs = LinearESO(cfg)
    obs.reset(1.0)
    w, h, xi2, fav, b0 = 40.0, cfg.h, 2.0 * cfg.xi, cfg.fav, cfg.b0
    b1, b2, b3 = 3.0 * w, 3.0 * w * w, w * w * w
    rng = np.random.default_rng(5)
    z1, z2, z3 = 1.0, 0.0, 0.0
    outside = 0
    for _ in range(3000):
        y = 1.0 + 0.2 * rng.standard_normal()
        v = rng.standard_normal()
        e = z1 - y
        outside += abs(e) > 0.02
        fz = max(z1 - 1.0, 0.0) + min(z1 + 1.0, 0.0)
        z1, z2, z3 = (z1 + h * (z2 - b1 * e), z2 + h * (z3 - b2 * e - xi2 * z2 - fz + fav + b0 * v),
                      z3 - h * b3 * e)
        obs.update(y, v)
        assert obs.z == (z1, z2, z3)
    assert 100 < outside < 2900   # both fal branches ran
