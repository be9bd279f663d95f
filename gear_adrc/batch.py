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
``simulate`` computes bit for bit (``test/test_adrc_batch.py``).  :func:`lane_settings` turns
per-run (or shared) plants, configs and ``simulate``'s options into the arrays the kernel reads
(columns by name); :func:`noise_array` is the plant's seeded measurement noise of every run.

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

from gear_adrc.batch_kernel import G_COLUMNS, K_COLUMNS, M_COLUMNS, OBSERVER_CODES, kernel
from gear_adrc.closed_loop import COLUMNS as TRACE_COLUMNS
from gear_adrc.closed_loop import X0
from gear_adrc.config import ControllerConfig, observer_gains_tuple
from gear_adrc.law import law_gains
from gear_sim.execution import Backend, map_tasks
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS as _PD

#: |u| beyond which a lane counts as diverged (default)
BLOWUP = 1e6


# -- the runs' inputs -------------------------------------------------------------------------


@dataclass
class LaneSettings:
    """The kernel's inputs for R runs (arrays, picklable): see :func:`lane_settings`."""

    PL: np.ndarray          # (R, 5) plant parameters
    G: np.ndarray           # (R, len(G_COLUMNS))
    K: np.ndarray           # (R, len(K_COLUMNS)) int64: observer code, delay, 1 if the observer integrates the applied input
    h: np.ndarray           # (R,)
    noise_std: np.ndarray   # (R,)
    noise_seed: np.ndarray  # (R,) int64

    def __len__(self) -> int:
        return len(self.h)

    def take(self, idx: np.ndarray) -> "LaneSettings":
        return LaneSettings(self.PL[idx], self.G[idx], self.K[idx], self.h[idx], self.noise_std[idx],
                            self.noise_seed[idx])


def _per_run(name: str, value: Any, n: int, dtype: Any = float,
             ok: Callable[[np.ndarray], np.ndarray] | None = None, what: str = "") -> np.ndarray:
    """``value`` as one entry per run (a scalar repeated), each ``ok`` (else ParameterError: ``name must be what``)."""
    a = np.asarray(value, dtype=dtype)
    if a.ndim == 0:
        a = np.full(n, a, dtype=dtype)
    elif a.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have one entry per run ({n}), got shape {a.shape}")
    if ok is not None and not np.all(good := ok(a)):
        raise ParameterError(f"{name} must be {what}, got {a[~good][0]!r}")
    return a


def _as_list(name: str, value: Any, n: int | None, cls: type) -> list:
    if isinstance(value, cls):
        return [value] * (n or 1)
    out = list(value)
    for v in out:
        if not isinstance(v, cls):
            raise TypeError(f"{name} must hold {cls.__name__} objects, got {type(v).__name__}")
    return out


def lane_settings(plants: GearParams | Sequence[GearParams], configs: ControllerConfig | Sequence[ControllerConfig],
                  *, x0: Sequence[float] = X0,
                  noise_std: Any = _PD["noise_std"], noise_seed: Any = _PD["noise_seed"],
                  actuator_limit: Any = _PD["actuator_limit"], control_enable_time: Any = _PD["control_enable_time"],
                  delay_samples: Any = 0, control_on_time: Any = None) -> LaneSettings:
    """Per-run kernel inputs from per-run (or shared) plants, configs and the options of ``simulate``.

    ``plants`` and ``configs``: one object (shared) or a sequence, one per run (equal lengths).
    Scalars apply to every run, arrays of shape (R,) give one value per run.
    ``control_on_time``: None keeps each config's ``enabled``/``enable_time``; a time (inf: never).
    """
    n_p = None if isinstance(plants, GearParams) else len(plants)
    n_c = None if isinstance(configs, ControllerConfig) else len(configs)
    if n_p is not None and n_c is not None and n_p != n_c:
        raise ParameterError(f"plants and configs must have the same length, got {n_p} and {n_c}")
    n = n_p or n_c or 1
    for name, val in (("noise_std", noise_std), ("noise_seed", noise_seed), ("actuator_limit", actuator_limit),
                      ("control_enable_time", control_enable_time), ("delay_samples", delay_samples),
                      ("control_on_time", control_on_time)):
        a = np.asarray(val if val is not None else 0.0, dtype=float)
        if a.ndim == 1 and n_p is None and n_c is None:
            n = len(a)
            break
    ps = _as_list("plants", plants, n, GearParams)
    cs = _as_list("configs", configs, n, ControllerConfig)
    if len(ps) != n or len(cs) != n:
        raise ParameterError(f"expected {n} plants and configs, got {len(ps)} and {len(cs)}")
    std = _per_run("noise_std", noise_std, n, ok=lambda a: (a >= 0) & np.isfinite(a), what="finite and >= 0")
    seed = _per_run("noise_seed", noise_seed, n, np.int64)
    lim = _per_run("actuator_limit", actuator_limit, n, ok=lambda a: a > 0, what="> 0 (inf: none)")
    cet = _per_run("control_enable_time", control_enable_time, n, ok=lambda a: a >= 0, what=">= 0")
    dl = np.asarray(delay_samples)
    if np.any(dl != np.round(dl)) or np.any(dl < 0):
        raise ParameterError(f"delay_samples must be integers >= 0, got {delay_samples!r}")
    delay = _per_run("delay_samples", dl, n, np.int64)
    on = None if control_on_time is None else _per_run("control_on_time", control_on_time, n,
                                                        ok=lambda a: a >= 0, what=">= 0 (inf: never)")
    PL = np.array([p.as_array() for p in ps]).reshape(n, 5)
    G = np.empty((n, len(G_COLUMNS)))
    K = np.empty((n, len(K_COLUMNS)), dtype=np.int64)
    h = np.empty(n)
    for i, c in enumerate(cs):
        if on is None:
            t_on = c.enable_time if c.enabled else math.inf
        else:
            t_on = float(on[i])
        G[i] = (*observer_gains_tuple(c), *law_gains(c), t_on, lim[i], cet[i], float(x0[0]), float(x0[1]))
        K[i] = (OBSERVER_CODES[c.observer], delay[i], 1 if c.observer_input == "applied" else 0)
        h[i] = c.h
    return LaneSettings(PL, G, K, h, std, seed)


def noise_array(noise_std: np.ndarray, noise_seed: np.ndarray, n_samples: int) -> np.ndarray:
    """The measurement noise of each run, shape (R, n_samples + 1): sample k of run i is the k-th
    ``numpy.random.default_rng(noise_seed[i]).standard_normal()`` times noise_std[i] (GearPlant's)."""
    out = np.zeros((len(noise_std), n_samples + 1))
    for i, (s, seed) in enumerate(zip(noise_std, noise_seed)):
        if s != 0.0:
            out[i] = s * np.random.default_rng(int(seed)).standard_normal(n_samples + 1)
    return out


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

    def take(self, idx: np.ndarray) -> "BatchResult":
        """The runs ``idx`` (an index array), in that order."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        return BatchResult(**{k: v[idx] if isinstance(v, np.ndarray) else v for k, v in kw.items()})

    @classmethod
    def concatenate(cls, parts: Sequence["BatchResult"]) -> "BatchResult":
        """The runs of ``parts`` one after the other (n_samples and settle_time: the first's)."""
        kw = {f.name: getattr(parts[0], f.name) for f in fields(cls)}
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) if isinstance(v, np.ndarray) else v
                      for k, v in kw.items()})


METRIC_FIELDS = tuple(f.name for f in fields(BatchResult) if f.name not in ("n_samples", "settle_time", "traces"))
#: scalar metric names of :meth:`BatchResult.metric`: the kernel's columns and u_ptp
METRIC_NAMES = (*M_COLUMNS, "u_ptp")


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
    col = dict(zip(M_COLUMNS, M.T))
    kw = {c: col[c] for c in METRIC_FIELDS if c in col}
    kw.update({c: col[c].astype(np.int64) for c in ("separations", "backside_impacts", "n_window")})
    kw.update({key: np.column_stack([col[f"{key}_{i}"] for i in (1, 2, 3)]) for key in ("err_max", "err_rms")})
    kw["diverged"] = col["diverged"] > 0
    return BatchResult(**kw, n_samples=n, settle_time=float(settle_time), traces=traces)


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
