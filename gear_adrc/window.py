"""The window statistics of a closed-loop run, streamed one sample at a time: the one definition of the metrics.

:func:`window_add` folds one sample (u, applied v, the true extended state, the three
estimation errors) into an accumulator, a flat tuple of floats (:data:`ACCUMULATOR`);
:func:`window_finish` turns it into the metrics (:data:`STATISTICS`).  These are plain Python
functions: :mod:`gear_adrc.compiled` compiles them with numba, the batched kernel
(:mod:`gear_adrc.batch_kernel`) calls them per sample and lane, and
:func:`gear_adrc.metrics.compute_metrics` runs them over a recorded trace
(:data:`gear_adrc.compiled.window_of_trace`), so both give the same numbers bit for bit.

Definitions (over the samples of the window, n of them): mean of u by Welford's update and
its variance about the mean (``u_rms_vib``), RMS, min and max of u; mesh fraction (u > 1) and
back-side fraction (u < -1); separations (u crossing 1 downwards between consecutive window
samples) and back-side impacts (u crossing -1 downwards); RMS and max |v|; max |x3| of the
extended state; max and RMS of each error over the samples where it is not NaN (the first
sample has no estimate before it).
"""
from __future__ import annotations

import math

#: the accumulator's fields, in tuple order
ACCUMULATOR = ("n", "u_mean", "u_m2", "u_sum2", "u_min", "u_max", "mesh", "back", "separations",
               "backside_impacts", "u_prev", "v_sum2", "v_max_abs", "x3_max_abs",
               "n_err_1", "n_err_2", "n_err_3", "err_max_1", "err_max_2", "err_max_3",
               "err_sum2_1", "err_sum2_2", "err_sum2_3")
#: the statistics :func:`window_finish` returns, in tuple order
STATISTICS = ("u_mean", "u_rms", "u_rms_vib", "u_min", "u_max", "mesh_fraction", "separations",
              "backside_impacts", "backside_fraction", "v_rms", "v_max_abs", "err_max_1", "err_max_2",
              "err_max_3", "err_rms_1", "err_rms_2", "err_rms_3", "x3_max_abs", "n_window")


def window_start():
    """The empty accumulator (no previous sample: ``u_prev`` is NaN)."""
    return (0.0, 0.0, 0.0, 0.0, math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _error(count, emax, esum2, e):
    if e != e:     # NaN: no estimate for this sample
        return count, emax, esum2
    return count + 1.0, max(emax, abs(e)), esum2 + e * e


def window_add(a, u, v, x3, e1, e2, e3):
    """``a`` with one window sample folded in: u, the applied v, the extended state x3, errors e1..e3."""
    n = a[0] + 1.0
    d = u - a[1]
    mean = a[1] + d / n
    m2 = a[2] + d * (u - mean)
    prev = a[10]
    seps = a[8] + 1.0 if (prev > 1.0 and u <= 1.0) else a[8]
    imps = a[9] + 1.0 if (prev > -1.0 and u <= -1.0) else a[9]
    c1, m1, s1 = _error(a[14], a[17], a[20], e1)
    c2, m2e, s2 = _error(a[15], a[18], a[21], e2)
    c3, m3, s3 = _error(a[16], a[19], a[22], e3)
    return (n, mean, m2, a[3] + u * u, min(a[4], u), max(a[5], u),
            a[6] + 1.0 if u > 1.0 else a[6], a[7] + 1.0 if u < -1.0 else a[7], seps, imps, u,
            a[11] + v * v, max(a[12], abs(v)), max(a[13], abs(x3)),
            c1, c2, c3, m1, m2e, m3, s1, s2, s3)


def _ratio(x, n):
    return x / n if n > 0 else math.nan


def window_finish(a):
    """The statistics of :data:`STATISTICS` from an accumulator (ratios NaN where the window is empty)."""
    n = a[0]
    return (a[1], math.sqrt(_ratio(a[3], n)), math.sqrt(_ratio(a[2], n)),
            a[4], a[5], _ratio(a[6], n), a[8], a[9], _ratio(a[7], n),
            math.sqrt(_ratio(a[11], n)), a[12],
            a[17] if a[14] > 0 else math.nan, a[18] if a[15] > 0 else math.nan,
            a[19] if a[16] > 0 else math.nan,
            math.sqrt(_ratio(a[20], a[14])), math.sqrt(_ratio(a[21], a[15])), math.sqrt(_ratio(a[22], a[16])),
            a[13], n)


def window_of_trace(u, v, x3, e1, e2, e3, mask):
    """:func:`window_finish` of the samples k with ``mask[k]`` (arrays of one length), in order."""
    a = window_start()
    for k in range(len(u)):
        if mask[k]:
            a = window_add(a, u[k], v[k], x3[k], e1[k], e2[k], e3[k])
    return window_finish(a)


__all__ = ["ACCUMULATOR", "STATISTICS", "window_add", "window_finish", "window_of_trace", "window_start"]
