"""Han's nonlinear error function ``fal`` (SPEC §3)::

    fal(e, α, δ) = e / δ^(1-α)         (|e| <= δ)
                   |e|^α sign(e)       (|e| >  δ)

Odd in e and continuous at |e| = δ (both branches give δ^α sign(e) there);
linear with slope δ^(α-1) inside the zone.  α = 1 gives fal(e) = e.

Three forms: :func:`fal` (Python floats, what the controller calls per
sample), :func:`fal_array` (numpy, any shape) and :func:`fal_nb` (numba
``njit``, for compiled kernels).
"""
from __future__ import annotations

import numba as nb
import numpy as np


def fal(e: float, alpha: float, delta: float) -> float:
    """Han's fal of a scalar error e (float); alpha in (0, 1], delta > 0 (not checked here)."""
    if -delta <= e <= delta:
        return e * delta ** (alpha - 1.0)
    if e > 0.0:
        return e ** alpha
    return -((-e) ** alpha)


def fal_array(e: np.ndarray, alpha: float, delta: float) -> np.ndarray:
    """Element-wise fal of an array of errors (any shape), same shape back."""
    e = np.asarray(e, dtype=float)
    a = np.abs(e)
    return np.where(a <= delta, e * delta ** (alpha - 1.0), np.sign(e) * a ** alpha)


@nb.njit(cache=True, inline="always")
def fal_nb(e, alpha, delta):
    """Compiled scalar fal (numba), identical to :func:`fal`."""
    if -delta <= e <= delta:
        return e * delta ** (alpha - 1.0)
    if e > 0.0:
        return e ** alpha
    return -((-e) ** alpha)


def fal_slope(alpha: float, delta: float) -> float:
    """Slope of fal inside the linear zone, δ^(α-1) (the small-error gain)."""
    return delta ** (alpha - 1.0)


__all__ = ["fal", "fal_array", "fal_nb", "fal_slope"]
