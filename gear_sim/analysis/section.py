"""The stroboscopic (Poincaré) section u(nT), T = 2π/ω, of a sampled trajectory.

:func:`gear_sim.analysis.orbit.poincare_section` integrates the system and
samples it at t = nT; :func:`sampled_poincare_section` starts from samples
already taken (a recorded session, an offline run) and interpolates them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass
class PoincareSection:
    """Stroboscopic samples u(nT), u'(nT), T = 2π/ω, by cubic Hermite interpolation on the sample grid."""

    n: np.ndarray
    t: np.ndarray
    u: np.ndarray
    du: np.ndarray
    omega: float


def sampled_poincare_section(t: np.ndarray, u: np.ndarray, du: np.ndarray, omega: float, *,
                             start: float = -math.inf, stop: float = math.inf,
                             h: Optional[float] = None) -> PoincareSection:
    """u and u' at t = nT, T = 2π/ω, for start <= nT <= stop.

    Parameters
    ----------
    t : sample times, increasing, shape (n,).
    u, du : u and u' at those times, shape (n,).  u' makes the interpolation cubic
        Hermite (error O(h^4)); NaN rows are skipped.
    omega : the mesh frequency (> 0).
    h : sample time; an interval longer than 1.5 h (a gap) gives no section point.

    Returns
    -------
    PoincareSection with arrays of shape (m,).
    """
    if not omega > 0:
        raise ValueError(f"omega must be > 0, got {omega!r}")
    period = 2.0 * math.pi / omega
    ok = np.isfinite(u) & np.isfinite(du)
    t, u, du = t[ok], u[ok], du[ok]
    empty = PoincareSection(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0), float(omega))
    if len(t) < 2:
        return empty
    lo, hi = max(start, t[0]), min(stop, t[-1])
    n = np.arange(math.ceil(lo / period - 1e-12), math.floor(hi / period + 1e-12) + 1, dtype=np.int64)
    tn = n * period
    i = np.clip(np.searchsorted(t, tn, side="right") - 1, 0, len(t) - 2)
    dt = t[i + 1] - t[i]
    if h is not None:
        keep = dt <= 1.5 * h
        n, tn, i, dt = n[keep], tn[keep], i[keep], dt[keep]
    s = (tn - t[i]) / dt
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    un = h00 * u[i] + h10 * dt * du[i] + h01 * u[i + 1] + h11 * dt * du[i + 1]
    # derivative of the Hermite cubic
    d00 = (6 * s**2 - 6 * s) / dt
    d10 = 3 * s**2 - 4 * s + 1
    d01 = (-6 * s**2 + 6 * s) / dt
    d11 = 3 * s**2 - 2 * s
    dun = d00 * u[i] + d10 * du[i] + d01 * u[i + 1] + d11 * du[i + 1]
    return PoincareSection(n, tn, un, dun, float(omega))
