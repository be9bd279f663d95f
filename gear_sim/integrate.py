"""Fixed-step classical Runge-Kutta (RK4) with an input held over each step.

The compiled kernels (``gear_sim.kernels``, ``gear_sim.model.gear_rk4_held``)
hard-code this tableau for speed; this module states it once, and offers a
plain NumPy integrator for any ``f(t, y, u)`` for reference and tests.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from gear_sim.params import ParameterError

#: Butcher tableau of the classical RK4 method
RK4_A = np.array([[0.0, 0.0, 0.0, 0.0],
                  [0.5, 0.0, 0.0, 0.0],
                  [0.0, 0.5, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0]])
RK4_B = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
RK4_C = np.array([0.0, 0.5, 0.5, 1.0])
RK4_ORDER = 4


def rk4_step(f: Callable[..., np.ndarray], t: float, y: np.ndarray, h: float, u: float = 0.0) -> np.ndarray:
    """One RK4 step of y' = f(t, y, u) with u held constant; y shape (n,)."""
    y = np.asarray(y, dtype=np.float64)
    k = np.empty((4, y.size))
    for i in range(4):
        yi = y + h * (RK4_A[i, :i] @ k[:i]) if i else y
        k[i] = f(t + RK4_C[i] * h, yi, u)
    return y + h * (RK4_B @ k)


def integrate_held(f: Callable[..., np.ndarray], t0: float, y0: np.ndarray, h: float, n_intervals: int,
                   substeps: int = 1, inputs: np.ndarray | Callable[[int, float, np.ndarray], float] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Integrate y' = f(t, y, u) over n_intervals of length h, u held over each.

    inputs : None (u = 0), an array of shape (n_intervals,), or a callable
        ``u = inputs(k, t_k, y_k)`` evaluated at the start of interval k (a sampled controller).
    Returns (t shape (n+1,), y shape (n+1, dim)).
    """
    if not h > 0:
        raise ParameterError(f"h must be > 0, got {h!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be an integer >= 1, got {substeps!r}")
    y = np.asarray(y0, dtype=np.float64).copy()
    ts = t0 + h * np.arange(n_intervals + 1)
    ys = np.empty((n_intervals + 1, y.size))
    ys[0] = y
    dt = h / substeps
    for k in range(n_intervals):
        if inputs is None:
            u = 0.0
        elif callable(inputs):
            u = float(inputs(k, ts[k], y))
        else:
            u = float(inputs[k])
        for s in range(substeps):
            y = rk4_step(f, ts[k] + s * dt, y, dt, u)
        ys[k + 1] = y
    return ts, ys
