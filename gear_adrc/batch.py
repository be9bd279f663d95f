"""Many closed loops at once: the offline loop of :func:`gear_adrc.closed_loop.simulate`, compiled and batched.

Every run ("lane") is an independent closed loop: the sampled plant (docs/model.md,
``substeps`` RK4 steps per sample with the control held), one of the three observers
(``han``, ``linear``, ``plain`` + PD) and its law, the switch-on time, the controller's
rate/output limits, the plant's interlock and actuator clamp, a transport delay of n
samples, model mismatch (the plant's xi, fav, ... differ from the observer's) and
measurement noise.  Lanes that share the sample time advance in lock-step inside one
compiled kernel (:mod:`gear_adrc.batch_kernel`), each at its own ω, stepped as the plant steps
(the excitation's phase carried by angle addition, :mod:`gear_sim.plain`).  The kernel
calls the observers' and the law's own functions compiled, so a lane computes what
``simulate`` computes bit for bit (``test/test_adrc_batch.py``).  The per-run
inputs are built by :func:`gear_adrc.lanes.lane_settings`.

Metrics are accumulated in the kernel over t_k >= ``settle_time`` by :mod:`gear_adrc.window`'s
functions, the ones :func:`gear_adrc.metrics.compute_metrics` runs over a trace, so memory holds one
row of numbers per run; the full sample table is kept only with ``record=True``.
A lane whose measurement, estimates or control become non-finite, or whose |u|
exceeds ``blowup``, is marked diverged and frozen (``simulate`` would raise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Callable, Sequence

import numpy as np

from gear_adrc.batch_kernel import M_COLUMNS, kernel
from gear_adrc.closed_loop import COLUMNS as TRACE_COLUMNS
from gear_adrc.config import ControllerConfig
from gear_adrc.lanes import LaneSettings, lane_settings, noise_array
from gear_sim.execution import Backend, map_tasks
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS as _PD

#: |u| beyond which a lane counts as diverged (default)
BLOWUP = 1e6


# -- the runs ------------------------------------------------------------------------------


@dataclass
class BatchResult:
    """Metrics of R closed-loop runs over t >= settle_time; every field has shape (R,) unless noted.

    The definitions are :class:`gear_adrc.metrics.RunMetrics`'s: u statistics, mesh fraction
    (u > 1), separations (u crossing 1 downwards), back-side impacts (u entering u < -1),
    control effort of the applied v, estimation errors ẑ_i(t_k) - x_i(t_k) (err_* shape (R, 3)).
    ``diverged``: the run blew up (non-finite values or |u| > blowup) at ``diverged_time``;
    its metrics cover the samples before.  ``traces``: (R, n_samples + 1, 10) in
    :data:`gear_adrc.closed_loop.COLUMNS` order with ``record=True``, else None.
    """

    u_mean: np.ndarray
    u_rms: np.ndarray
    u_rms_vib: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    mesh_fraction: np.ndarray
    separations: np.ndarray
    backside_impacts: np.ndarray
    backside_fraction: np.ndarray
    v_rms: np.ndarray
    v_max_abs: np.ndarray
    err_max: np.ndarray
    err_rms: np.ndarray
    x3_max_abs: np.ndarray
    n_window: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray
    n_samples: int
    settle_time: float
    traces: np.ndarray | None = None

    @property
    def u_ptp(self) -> np.ndarray:
        return self.u_max - self.u_min

    @property
    def in_mesh(self) -> np.ndarray:
        """True where the teeth stayed in mesh over the whole window (and the run did not diverge)."""
        return (self.mesh_fraction == 1.0) & ~self.diverged

    @property
    def stable(self) -> np.ndarray:
        """The stability flag: neither diverged nor left the mesh."""
        return self.in_mesh

    def __len__(self) -> int:
        return len(self.u_mean)

    def ptp_reduction(self, baseline_ptp: np.ndarray | float) -> np.ndarray:
        """1 - u_ptp / baseline_ptp (the uncontrolled runs' peak-to-peak), shape (R,)."""
        return 1.0 - self.u_ptp / np.asarray(baseline_ptp, dtype=float)

    def metric(self, name: str) -> np.ndarray:
        """A metric by name: a field, ``u_ptp``, or ``err_max_i`` / ``err_rms_i`` (i = 1, 2, 3)."""
        if name in ("u_ptp", "in_mesh", "stable"):
            return getattr(self, name)
        for key in ("err_max", "err_rms"):
            if name.startswith(key + "_"):
                return getattr(self, key)[:, int(name[-1]) - 1]
        if name in METRIC_FIELDS:
            return getattr(self, name)
        raise KeyError(f"unknown metric {name!r}; known: {sorted(METRIC_NAMES)}")

    def row(self, i: int) -> dict[str, float]:
        """Run i's metrics as a flat dict."""
        return {n: float(self.metric(n)[i]) for n in METRIC_NAMES}

    @classmethod
    def concatenate(cls, parts: Sequence["BatchResult"]) -> "BatchResult":
        first = parts[0]
        kw: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in ("n_samples", "settle_time"):
                kw[f.name] = getattr(first, f.name)
            elif f.name == "traces":
                kw[f.name] = None if first.traces is None else np.concatenate([p.traces for p in parts])
            else:
                kw[f.name] = np.concatenate([getattr(p, f.name) for p in parts])
        return cls(**kw)


METRIC_FIELDS = tuple(f.name for f in fields(BatchResult) if f.name not in ("n_samples", "settle_time", "traces"))
#: scalar metric names of :meth:`BatchResult.metric`
METRIC_NAMES = ("u_mean", "u_rms", "u_rms_vib", "u_min", "u_max", "u_ptp", "mesh_fraction", "separations",
                "backside_impacts", "backside_fraction", "v_rms", "v_max_abs", "err_max_1", "err_max_2",
                "err_max_3", "err_rms_1", "err_rms_2", "err_rms_3", "x3_max_abs", "n_window", "diverged",
                "diverged_time")


def _empty_result(n_samples: int, settle_time: float) -> BatchResult:
    kw = {f: np.empty((0, 3) if f in ("err_max", "err_rms") else 0) for f in METRIC_FIELDS}
    kw["diverged"] = np.empty(0, dtype=bool)
    return BatchResult(**kw, n_samples=n_samples, settle_time=settle_time)


def _kernel_groups(lanes: LaneSettings) -> list[tuple[float, np.ndarray]]:
    """(h, lane indices) of each kernel call: the lanes that share h, whatever their omegas."""
    return [(h, np.flatnonzero(lanes.h == h)) for h in np.unique(lanes.h)]


def run_lanes(lanes: LaneSettings, n_samples: int, substeps: int, settle_time: float, record: bool = False,
              blowup: float = BLOWUP, noise: np.ndarray | None = None) -> BatchResult:
    """Run the kernel for ``lanes`` in this process (grouped by h); results in lane order.

    ``noise``: a pre-generated array (R, n_samples + 1) to use instead of the seeded one.
    """
    R = len(lanes)
    n = int(n_samples)
    M = np.full((R, len(M_COLUMNS)), np.nan)
    traces = np.full((R, n + 1, len(TRACE_COLUMNS)), np.nan) if record else None
    if noise is None and np.any(lanes.noise_std != 0.0):
        noise = noise_array(lanes.noise_std, lanes.noise_seed, n)
    if noise is not None and noise.shape != (R, n + 1):
        raise ParameterError(f"noise must have shape (runs, n_samples + 1) = {(R, n + 1)}, got {noise.shape}")
    fn = kernel()
    for h, idx in _kernel_groups(lanes):
        Mg = np.empty((len(idx), len(M_COLUMNS)))
        Rg = np.full((len(idx), n + 1 if record else 0, len(TRACE_COLUMNS)), np.nan)   # NaN after a divergence
        ng = np.empty((len(idx), 0)) if noise is None else np.ascontiguousarray(noise[idx])
        fn(n, int(substeps), float(h), np.ascontiguousarray(lanes.PL[idx]),
           np.ascontiguousarray(lanes.G[idx]), np.ascontiguousarray(lanes.K[idx]), ng, float(settle_time),
           float(blowup), Mg, Rg)
        M[idx] = Mg
        if record:
            traces[idx] = Rg
    col = {c: M[:, i] for i, c in enumerate(M_COLUMNS)}
    return BatchResult(
        u_mean=col["u_mean"], u_rms=col["u_rms"], u_rms_vib=col["u_rms_vib"], u_min=col["u_min"],
        u_max=col["u_max"], mesh_fraction=col["mesh_fraction"], separations=col["separations"].astype(np.int64),
        backside_impacts=col["backside_impacts"].astype(np.int64), backside_fraction=col["backside_fraction"],
        v_rms=col["v_rms"], v_max_abs=col["v_max_abs"], err_max=M[:, 11:14].copy(), err_rms=M[:, 14:17].copy(),
        x3_max_abs=col["x3_max_abs"], n_window=col["n_window"].astype(np.int64), diverged=col["diverged"] > 0,
        diverged_time=col["diverged_time"], n_samples=n, settle_time=float(settle_time), traces=traces)


#: runs per task handed to a backend (fixed, so results never depend on the worker count)
CHUNK = 256


def simulate_batch(plants: GearParams | Sequence[GearParams], configs: ControllerConfig | Sequence[ControllerConfig],
                   n_samples: int, *, settle_time: float = 0.0, substeps: int = _PD["substeps"],
                   record: bool = False, noise: np.ndarray | None = None, blowup: float = BLOWUP,
                   backend: Backend | None = None, chunk: int = CHUNK,
                   progress: Callable[[int], None] | None = None, **options: Any) -> BatchResult:
    """R closed loops of ``n_samples`` samples each: :func:`gear_adrc.closed_loop.simulate` for every run.

    Parameters
    ----------
    plants, configs : one shared object or one per run.
    n_samples : sample intervals per run (>= 1); ``substeps`` RK4 steps per sample.
    settle_time : the metrics cover t_k >= settle_time.
    record : also keep every run's sample table (``traces``, memory R x (n_samples + 1) x 10).
    noise : pre-generated measurement noise (R, n_samples + 1) instead of the seeded one.
    backend : where the chunks of ``chunk`` runs go (None: this process); the results do not depend on it.
    progress : called with the number of runs as each chunk finishes.
    options : ``x0, noise_std, noise_seed, actuator_limit, control_enable_time, delay_samples,
        control_on_time`` as in ``simulate`` (scalars, or arrays with one value per run).
    """
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 1:
        raise ParameterError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be an integer >= 1, got {substeps!r}")
    st = float(settle_time)
    if not (math.isfinite(st) and st >= 0):
        raise ParameterError(f"settle_time must be finite and >= 0, got {settle_time!r}")
    lanes = lane_settings(plants, configs, **options)
    return run_lane_settings(lanes, int(n_samples), settle_time=st, substeps=int(substeps), record=record,
                             noise=noise, blowup=blowup, backend=backend, chunk=chunk, progress=progress)


def run_lane_settings(lanes: LaneSettings, n_samples: int, *, settle_time: float, substeps: int = _PD["substeps"],
                      record: bool = False, noise: np.ndarray | None = None, blowup: float = BLOWUP,
                      backend: Backend | None = None, chunk: int = CHUNK,
                      progress: Callable[[int], None] | None = None) -> BatchResult:
    """:func:`simulate_batch` for prepared :class:`LaneSettings` (chunks of ``chunk`` runs on ``backend``)."""
    R = len(lanes)
    if R == 0:
        return _empty_result(n_samples, settle_time)
    bounds = [(i, min(i + chunk, R)) for i in range(0, R, chunk)]
    tasks = [(lanes.take(np.arange(a, b)), n_samples, substeps, settle_time, record, blowup,
              None if noise is None else noise[a:b]) for a, b in bounds]
    if backend is None or len(tasks) == 1:
        parts = []
        for t in tasks:
            parts.append(run_lanes(*t))
            if progress is not None:
                progress(len(t[0]))
    else:
        parts = map_tasks(run_lanes, tasks, backend=backend, progress=progress, weights=[b - a for a, b in bounds])
    return BatchResult.concatenate(parts)


__all__ = ["BatchResult", "LaneSettings", "METRIC_NAMES", "lane_settings", "noise_array", "run_lanes",
           "run_lane_settings", "simulate_batch", "kernel"]
