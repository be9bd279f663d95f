"""Running the ``find_attractors`` kernel over many initial conditions: in chunks of :data:`CHUNK`
on any backend (:mod:`gear_sim.execution`), with known attractors as capture tables."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.analysis.attractor_types import Attractor, Box, SearchSettings
from gear_sim.analysis.sweep import LANES
from gear_sim.execution import Backend, as_backend, map_tasks
from gear_sim.kernels import kernel_spec, load_kernels
from gear_sim.params import ParameterError

#: initial conditions per task (fixed, so results do not depend on the backend)
CHUNK = 512


def _search_chunk(spec: dict[str, Any], P: np.ndarray, X0: np.ndarray, args: tuple) -> tuple:
    return load_kernels(spec).find_attractors(P, X0, *args)


@dataclass(frozen=True)
class _Known:
    """Capture tables for the kernel: cycle points (K, 2), their radii and labels; grid-cell labels; periods."""

    points: np.ndarray
    radii: np.ndarray
    labels: np.ndarray
    cells: np.ndarray
    periods: np.ndarray


def _known_tables(attractors: Sequence[Attractor], s: SearchSettings) -> _Known:
    pts, rad, lab = [], [], []
    cells = np.full(0, -1, np.int64)
    periods = np.zeros(len(attractors), np.int64)
    for k, a in enumerate(attractors):
        if a.periodic:
            pts.append(a.points)
            rad.append(np.full(len(a.points), s.capture_radius))
            lab.append(np.full(len(a.points), k, np.int64))
            periods[k] = s.capture_periods * max(a.period, 1)
        else:
            if cells.size == 0:
                cells = np.full(s.grid_cells * s.grid_cells, -1, np.int64)
            cells[a.cells] = k
            periods[k] = s.set_capture_periods
    if pts:
        return _Known(np.ascontiguousarray(np.vstack(pts)), np.concatenate(rad), np.concatenate(lab), cells, periods)
    return _Known(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), cells, periods)


def run_identification(system: Any, P: np.ndarray, X0: np.ndarray, settings: SearchSettings, grid_box: Box,
                       known: Sequence[Attractor] = (), *, backend: Backend | None = None,
                       progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """The kernel's verdict on every row of (P (M, n_params), X0 (M, 2)), in chunks of :data:`CHUNK`.

    Returns (status, period, label, periods used, count, sample) as the kernel does; the
    ``known`` attractors (indices 0..K-1) may capture trajectories (label = their index).
    """
    s = settings
    P = np.ascontiguousarray(P, dtype=np.float64)
    X0 = np.ascontiguousarray(X0, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != system.n_params or X0.shape != (P.shape[0], 2):
        raise ParameterError(f"P must be (M, {system.n_params}) and X0 (M, 2), got {P.shape} and {X0.shape}")
    kn = _known_tables(known, s)
    box = np.array([grid_box.lo[0], grid_box.hi[0], grid_box.lo[1], grid_box.hi[1], s.radius])
    args = (s.steps_per_period, s.phase, LANES, s.max_periods, s.max_period, s.tol, s.n_recur, s.n_sample, box,
            s.grid_cells, kn.points, kn.radii, kn.labels, kn.cells, kn.periods)
    spec = kernel_spec(system)
    backend = as_backend(backend)
    M = P.shape[0]
    starts = list(range(0, M, CHUNK))
    if backend.kind == "pool" and backend.n_workers > 1 and len(starts) > 1:
        load_kernels(spec)  # compile once; forked workers inherit it
    tasks = [(spec, P[a:a + CHUNK], X0[a:a + CHUNK], args) for a in starts]
    outs = map_tasks(_search_chunk, tasks, backend=backend, progress=progress,
                     weights=[min(CHUNK, M - a) for a in starts])
    return tuple(np.concatenate([o[k] for o in outs], axis=0) for k in range(6))
