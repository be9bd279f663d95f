"""The speed sweep with the ADRC loop closed: one batched closed-loop lane per speed.

:func:`controlled_run` runs :func:`gear_adrc.batch.simulate_batch` with one lane per speed of an
open-loop :class:`~gear_sim.analysis.speed_sweep.SpeedSweep` (the same plant parameters), the control
on from the start.  Each lane starts from the plant's initial state: with the disturbance cancelled
the loop has one rest point, u = 1 + fav (docs/model.md), so there is no branch to carry from one
speed to the next.  All lanes run the same number of samples: ``n_settle`` then ``n_record`` forcing
periods of the lowest speed, so every speed's window holds at least ``n_record`` of its periods.

The result is a :class:`~gear_sim.analysis.speed_sweep.SpeedRun` (direction ``"controlled"``) with the
batch's metrics: DTE mean, RMS about the mean, peak-to-peak, the time out of contact and the back-side
impacts per period.  The dynamic factor is the open-loop sweep's: the largest |F| of the dynamic mesh
force F = (1 + k1 cos ωt) f(u) + 2ξ u' (:func:`gear_sim.gearpair.mesh_force`) over the window's
samples, divided by the static force fav; the lanes run with their sample tables recorded, in chunks
of at most :data:`TRACE_BYTES`, and each chunk is reduced to its forces before the next.  A diverged
lane's force covers the samples before it diverged.  The motion class holds the contact regime only.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from gear_adrc.batch import BatchResult, simulate_batch
from gear_adrc.closed_loop import COLUMNS
from gear_adrc.config import ControllerConfig
from gear_sim.analysis.classify import MotionClass
from gear_sim.analysis.speed_sweep import SpeedRun, SpeedSweep
from gear_sim.gearpair import mesh_force
from gear_sim.model import contact_regime
from gear_sim.params import GearParams, ParameterError

#: the kind of motion class of a closed-loop speed (no section points: the regime alone says it)
CLOSED_LOOP = "closed loop"
#: the most bytes of sample tables held at once (lanes run in chunks of this size)
TRACE_BYTES = 64 * 2**20
_X1, _X2 = COLUMNS.index("x1"), COLUMNS.index("x2")


def window_forces(traces: np.ndarray, plants: list[GearParams], h: float, settle_time: float,
                  diverged_time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(max |F|, mean F) of each lane's dynamic mesh force over its window: the samples t_k = k h with
    t_k >= settle_time (as the batch's metrics) and before ``diverged_time`` (NaN: not diverged).
    traces (L, n + 1, 10) in :data:`gear_adrc.closed_loop.COLUMNS` order; NaN for an empty window."""
    t = np.arange(traces.shape[1]) * h
    fmax, fmean = np.full(len(plants), np.nan), np.full(len(plants), np.nan)
    for j, p in enumerate(plants):
        w = t + 1e-9 * h >= settle_time
        if np.isfinite(diverged_time[j]):
            w &= t < diverged_time[j]
        if w.any():
            f = mesh_force(traces[j, w, _X1], traces[j, w, _X2], t[w], p)
            fmax[j], fmean[j] = float(np.max(np.abs(f))), float(np.mean(f))
    return fmax, fmean


def controlled_run(sweep: SpeedSweep, config: ControllerConfig, *, n_settle: int = 30, n_record: int = 20,
                   backend: Any = None) -> tuple[SpeedRun, BatchResult]:
    """The closed-loop run over ``sweep``'s speeds (a gear pair sweep); (run, the batch's metrics)."""
    if sweep.system != "gear_pair":
        raise ParameterError(f"the closed loop controls the gear pair, not {sweep.system!r}")
    for name, n in (("n_settle", n_settle), ("n_record", n_record)):
        if int(n) != n or n < 1:
            raise ParameterError(f"{name} must be an integer >= 1, got {n!r}")
    v = sweep.values
    base = {k: sweep.base[k] for k in ("xi", "k1", "fe", "fav")}
    plants = [GearParams(**base, omega=float(w)) for w in v]
    T = 2.0 * math.pi / float(v[0])
    n_samples = int(math.ceil((n_settle + n_record) * T / config.h))
    settle = n_settle * T
    chunk = max(1, TRACE_BYTES // ((n_samples + 1) * len(COLUMNS) * 8))
    parts, fmax, fmean = [], [], []
    for a in range(0, v.size, chunk):
        lanes = plants[a:a + chunk]
        part = simulate_batch(lanes, config, n_samples, settle_time=settle, control_on_time=0.0, record=True,
                              backend=backend)
        fm, fa = window_forces(part.traces, lanes, config.h, settle, part.diverged_time)
        part.traces = None
        parts.append(part)
        fmax.append(fm)
        fmean.append(fa)
    b = BatchResult.concatenate(parts)
    force_max, force_mean = np.concatenate(fmax), np.concatenate(fmean)
    with np.errstate(divide="ignore", invalid="ignore"):
        kv = force_max / base["fav"]
    periods = b.n_window * config.h * v / (2.0 * math.pi)
    classes = [MotionClass("diverged" if d else CLOSED_LOOP, 0, contact_regime((lo, hi, np.nan, np.nan)))
               for d, lo, hi in zip(b.diverged, b.u_min, b.u_max)]
    run = SpeedRun("controlled", v, np.empty((v.size, 0, 2)), b.u_mean, b.u_rms_vib, b.u_ptp, kv,
                   1.0 - b.mesh_fraction - b.backside_fraction, b.backside_fraction,
                   b.backside_impacts / periods, force_max, force_mean, classes)
    return run, b
