"""Fixed-step classical Runge-Kutta (RK4) with an input held over each step.

The tableau is declared here once.  :func:`rk4_step_source` writes one RK4
step of a planar system from it as Python source, which
:mod:`gear_sim.kernels` compiles (numba) into every kernel: the sweeps, the
tangent dynamics, the dense trajectory and the plant's held-input step
(:class:`gear_sim.plant.GearPlant`).  :func:`rk4_step` and
:func:`integrate_held` are a plain NumPy integrator for any ``f(t, y, u)``,
the reference the tests hold the kernels against.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from gear_sim.params import ParameterError, check_int

#: Butcher tableau of the classical RK4 method: stage matrix A, nodes C, weights B = WEIGHTS / DENOMINATOR
RK4_A = np.array([[0.0, 0.0, 0.0, 0.0],
                  [0.5, 0.0, 0.0, 0.0],
                  [0.0, 0.5, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0]])
RK4_C = np.array([0.0, 0.5, 0.5, 1.0])
RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0])
RK4_DENOMINATOR = 6.0
RK4_B = RK4_WEIGHTS / RK4_DENOMINATOR


def _coef(c: float) -> str:
    return "" if c == 1.0 else f"{float(c)!r} * "


def rk4_stage_states(state: Sequence[str], prefix: str) -> list[list[str]]:
    """Names of the stage states :func:`rk4_step_source` assigns (stage 0: ``state`` itself)."""
    return [list(state)] + [[f"{prefix}s{i}_{j}" for j in range(len(state))] for i in range(1, len(RK4_C))]


def rk4_step_source(state: Sequence[str], out: Sequence[str], dt: str, rate: Callable[[int, Sequence[str]], str],
                    prefix: str, indent: str = "") -> list[str]:
    """Source lines of one classical RK4 step of an n-dimensional system, written from the tableau.

    Parameters
    ----------
    state : names of the variables holding the state at the start of the step (n names).
    out : names to assign the new state to (may equal ``state``).
    dt : the step size expression.
    rate : ``rate(i, stage_state)`` -> an expression evaluating to the n rates at stage i
        (a tuple), given the names of the stage's state; the caller picks the stage time
        ``t + RK4_C[i] * dt`` (or its tabulated forcing).
    prefix : a prefix for the generated stage names: stage i's state is ``{prefix}s{i}_{j}``
        (stage 0's is ``state`` itself) and its rates ``{prefix}k{i}_{j}``.
    indent : prepended to each line.

    The arithmetic is that of the textbook form, e.g. for stage 2
    ``y + 0.5 * dt * k1`` and for the update ``y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)``,
    so every kernel computes bit for bit what the hand-written step did.
    """
    n = len(state)
    lines = []
    for i, s in enumerate(rk4_stage_states(state, prefix)):
        if i:
            for j in range(n):
                terms = "".join(f" + {_coef(RK4_A[i, m])}{dt} * {prefix}k{m}_{j}"
                                for m in range(i) if RK4_A[i, m] != 0.0)
                lines.append(f"{s[j]} = {state[j]}{terms}")
        ks = ", ".join(f"{prefix}k{i}_{j}" for j in range(n))
        lines.append(f"{ks}{',' if n == 1 else ''} = {rate(i, s)}")
    for j in range(n):
        acc = " + ".join(f"{_coef(w)}{prefix}k{i}_{j}" for i, w in enumerate(RK4_WEIGHTS))
        lines.append(f"{out[j]} = {state[j]} + {dt} / {RK4_DENOMINATOR!r} * ({acc})")
    return [indent + line for line in lines]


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
    check_int("substeps", substeps, 1)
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
