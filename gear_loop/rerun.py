"""An observer re-run over a recorded measurement stream, and its estimation errors (no ROS).

:func:`rerun_observer` feeds the recorded y_k and the recorded applied control
to a :class:`~gear_adrc.controller.Controller` with any configuration, exactly
as the controller node calls it::

    v = controller.step(y_k, v_applied=v_{k-1})     # v_{k-1}: applied over [t_{k-1}, t_k)

After ``step(y_k)`` the estimates refer to t_{k+1} (docs/adrc.md); errors are
taken against the truth at t_{k+1} (:func:`as_result`, :func:`error_stats`).
:func:`fill_measurements` restores the measurements a noise-free recording lost,
from the plant's truth.  :mod:`gear_loop.evaluate` compares such runs on a session.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from gear_adrc.closed_loop import ClosedLoopResult
from gear_adrc.config import ControllerConfig
from gear_adrc.controller import MAX_PREDICTION_SAMPLES, Controller, MeasurementError, ObserverDivergedError
from gear_adrc.metrics import EstimationStats, window_statistics
from gear_sim.params import GearParams


@dataclass
class ObserverRun:
    """Estimates of one observer over the recorded samples (arrays of shape (n,), NaN before it started).

    Attributes
    ----------
    name : label used in tables and figures.
    config : the controller configuration.
    z1, z2, z3 : estimates after the update with y_k (refer to t_{k+1}).
    v_cmd : the control this controller would have commanded at sample k (not applied).
    start_index : first row processed.
    skipped : rows without a finite measurement (not processed).
    """

    name: str
    config: ControllerConfig
    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    v_cmd: np.ndarray
    start_index: int
    skipped: int = 0
    diverged_at: Optional[float] = None


def rerun_observer(y: np.ndarray, v_applied: np.ndarray, t: np.ndarray, config: ControllerConfig, *,
                   start_index: int = 0, name: str = "re-run",
                   initial: Optional[tuple[float, float, float, float]] = None,
                   skip: Optional[np.ndarray] = None) -> ObserverRun:
    """Run a fresh :class:`Controller` over a recorded measurement stream.

    Parameters
    ----------
    y : measured y_k per sample, shape (n,); NaN rows (missing messages) leave NaN
        estimates; the observer predicts over them (:meth:`Controller.predict`), as the
        controller node does over measurements it never received.
    v_applied : control applied over [t_k, t_k + h) per sample, shape (n,); row k-1 is
        passed as ``v_applied`` at sample k (0 for the first processed sample, as a fresh
        controller assumes).
    t : sample times t_k, shape (n,); the controller's clock starts at t[start_index]
        (for ``enable_time``).
    config : the configuration to evaluate (its h should be the recording's).
    start_index : first row to process (e.g. where the recorded controller started).
    initial : (z1, z2, z3, v) after the update with y at ``start_index`` (e.g. the recorded
        controller's, when the recording starts after the controller did); the run then
        continues from those estimates with row ``start_index + 1``.  None: a fresh observer
        (z1 = y, z2 = z3 = 0) at ``start_index``.
    skip : rows not to process, shape (n,) bool (e.g. measurements the recorded controller
        never received), handled like missing measurements.  A gap of more missing rows in a row than
        the controller node's default ``max_prediction_samples`` re-initialises the observer at the next
        measurement, as the node does.

    Returns
    -------
    ObserverRun
    """
    n = len(y)
    if not (len(v_applied) == n == len(t)):
        raise ValueError(f"y, v_applied and t must have the same length, got {len(y)}, {len(v_applied)}, {len(t)}")
    if not 0 <= start_index < n:
        raise ValueError(f"start_index must be in [0, {n}), got {start_index}")
    ctl = Controller(config)
    out = np.full((4, n), np.nan)
    first = start_index
    prev_v = 0.0
    if initial is not None:
        if start_index + 1 >= n:
            raise ValueError("initial state given at the last row: nothing left to run")
        first = start_index + 1
        ctl.reset(t0=float(t[first]))
        ctl.observer.set_state(initial[:3])
        ctl.v = float(initial[3])
        prev_v = float(v_applied[start_index]) if math.isfinite(v_applied[start_index]) else ctl.v
        out[:, start_index] = initial
    else:
        ctl.reset(t0=float(t[start_index]))
    skipped = 0
    diverged = None
    gap: list[tuple[int, float]] = []  # rows the controller never got since its last measurement
    for k in range(first, n):
        yk = y[k]
        vk = prev_v if k == first else v_applied[k - 1]
        if not math.isfinite(vk):
            vk = ctl.v
        if not math.isfinite(yk) or (skip is not None and skip[k]):
            skipped += 1
            if k > first:
                gap.append((k, vk))
            continue
        if gap:
            # as the controller node does when the next measurement shows the gap: predict through
            # it (its model, Controller.predict), or re-initialise after more than max_prediction_samples
            if len(gap) > MAX_PREDICTION_SAMPLES:
                ctl.reset(None, t0=float(t[k]))
            else:
                for _, v_gap in gap:
                    ctl.predict(v_applied=v_gap)
            gap = []
        try:
            v = ctl.step(yk, v_applied=vk)
        except (MeasurementError, ObserverDivergedError):
            diverged = float(t[k])
            break
        z = ctl.z
        out[0, k], out[1, k], out[2, k], out[3, k] = z[0], z[1], z[2], v
    return ObserverRun(name, config, out[0], out[1], out[2], out[3], start_index, skipped, diverged)


@dataclass
class ErrorStats(EstimationStats):
    """:class:`gear_adrc.metrics.EstimationStats` over one window of a recording (rows start <= t <= stop)."""

    window: str
    start: float
    stop: float
    n: int


def as_result(run: ObserverRun, t: np.ndarray, x1: np.ndarray, x2: np.ndarray, x3: np.ndarray,
              plant_params: GearParams) -> ClosedLoopResult:
    """A run as a :class:`ClosedLoopResult` over the recorded truth, for its errors ẑ_i(t_k) - x_i(t_k)
    (``errors()``) and the truth of z3 (``extended_state()``)."""
    return ClosedLoopResult(t=t, y=x1, x1=x1, x2=x2, x3=x3, v=np.zeros_like(t), v_cmd=run.v_cmd,
                            z1=run.z1, z2=run.z2, z3=run.z3, plant_params=plant_params, config=run.config,
                            control_on_time=math.inf)


def error_stats(errors: Sequence[np.ndarray], t: np.ndarray, truth3: np.ndarray, v_cmd: np.ndarray,
                window: str, start: float, stop: float) -> ErrorStats:
    """:class:`ErrorStats` of the rows with start <= t <= stop that have an estimate (finite first error),
    by :mod:`gear_adrc.window`'s definitions; the RMS of ``v_cmd`` over its finite rows among them."""
    ok = (t >= start - 1e-9) & (t <= stop + 1e-9) & np.isfinite(errors[0])
    n = int(np.count_nonzero(ok))
    zero = np.zeros(len(t))
    s = window_statistics(zero, zero, truth3, errors, ok)
    vv = v_cmd[ok & np.isfinite(v_cmd)]
    return ErrorStats(tuple(s[f"err_max_{i}"] for i in (1, 2, 3)), tuple(s[f"err_rms_{i}"] for i in (1, 2, 3)),
                      s["x3_max_abs"] if n else math.nan, float(np.sqrt(np.mean(vv ** 2))) if len(vv) else math.nan,
                      window=window, start=float(start), stop=float(stop), n=n)


def fill_measurements(t: np.ndarray, y: np.ndarray, x1: np.ndarray,
                      x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Missing measurements of a noise-free session, from the plant's truth.

    y_k = x1(t_k) exactly where the truth row was recorded; where it was lost as
    well, the cubic Hermite interpolant of (x1, x2 = x1') between the nearest
    recorded rows (error O(Δt^4) for a gap Δt).  Gaps at the ends stay NaN.

    Returns
    -------
    (y_filled, interpolated) : arrays of shape (n,); ``interpolated`` marks the rows filled by
        interpolation (not exact); rows filled with x1 are exact.
    """
    y = np.array(y, dtype=float, copy=True)
    missing = ~np.isfinite(y)
    if not np.any(missing):
        return y, missing
    exact = missing & np.isfinite(x1)
    y[exact] = x1[exact]
    missing = missing & ~exact
    rest = np.flatnonzero(~np.isfinite(y))
    have = np.flatnonzero(np.isfinite(x1) & np.isfinite(x2))
    if len(rest) and len(have) >= 2:
        j = np.searchsorted(have, rest)
        inside = (j > 0) & (j < len(have))
        r, j = rest[inside], j[inside]
        a, b = have[j - 1], have[j]
        dt = t[b] - t[a]
        s = (t[r] - t[a]) / dt
        y[r] = ((2 * s**3 - 3 * s**2 + 1) * x1[a] + (s**3 - 2 * s**2 + s) * dt * x2[a]
                + (-2 * s**3 + 3 * s**2) * x1[b] + (s**3 - s**2) * dt * x2[b])
    return y, missing & np.isfinite(y)
