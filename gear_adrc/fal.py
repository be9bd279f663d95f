"""Han's nonlinear error function ``fal`` (docs/model.md), defined once::

    fal(e, α, δ) = e / δ^(1-α)         (|e| <= δ)
                   |e|^α sign(e)       (|e| >  δ)

Odd in e and continuous at |e| = δ (both branches give δ^α sign(e) there);
linear with slope δ^(α-1) inside the zone.  α = 1 gives fal(e) = e.

One definition, :func:`fal`, in pure Python floats (what the observers call once
per sample, where a call into compiled code would cost more than the arithmetic),
:func:`fal_zoned` the same with the zone's slope computed once; compiled with numba
they are :data:`gear_adrc.compiled.fal_nb` and ``fal_zoned_nb`` (inlined into the
batched kernel), and :data:`fal_array` is :func:`fal` as a numpy ufunc (any shape,
compiled at its first call).  This module does not import numba.
"""
from __future__ import annotations

from gear_sim.ufunc import LazyUfunc


def fal(e: float, alpha: float, delta: float) -> float:
    """Han's fal of a scalar error e (float); alpha in (0, 1], delta > 0 (not checked here)."""
    if -delta <= e <= delta:
        return e * delta ** (alpha - 1.0)
    if e > 0.0:
        return e ** alpha
    return -((-e) ** alpha)


def fal_zoned(e: float, alpha: float, delta: float, slope: float) -> float:
    """:func:`fal` with the linear zone's slope ``slope = delta ** (alpha - 1.0)`` computed once by the
    caller (:func:`fal_slope`): bit for bit the value of ``fal(e, alpha, delta)``, without a power
    inside the zone (the observer updates call it for every sample)."""
    if -delta <= e <= delta:
        return e * slope
    if e > 0.0:
        return e ** alpha
    return -((-e) ** alpha)


def fal_in_zone(e: float, alpha: float, delta: float, slope: float) -> float:
    """:func:`fal_zoned` where the caller knows ``-delta <= e <= delta``: its linear-zone branch, ``e * slope``
    (no power, no branch), so a compiled loop over lanes that are all in the zone vectorises
    (:mod:`gear_adrc.batch_kernel`)."""
    return e * slope


def fal_slope(alpha: float, delta: float) -> float:
    """The slope δ^(α-1) of :func:`fal` inside its linear zone."""
    return delta ** (alpha - 1.0)


#: :func:`fal` as a numpy ufunc: fal_array(e, alpha, delta) element-wise, any shape
fal_array = LazyUfunc(["float64(float64, float64, float64)"], fal)

__all__ = ["fal", "fal_array", "fal_in_zone", "fal_slope", "fal_zoned"]
