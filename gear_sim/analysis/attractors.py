"""Attractors of the stroboscopic map of any :class:`~gear_sim.systems.ForcedSystem`, found by recurrences
(Attractors.jl's ``AttractorsViaRecurrences``; docs/dynamics.md, "Finding attractors").

The compiled ``find_attractors`` kernel iterates every initial condition only until its attractor
is identified, in chunks of :data:`CHUNK` whatever the backend (so the labels are bit-identical on
every backend and worker count); :mod:`~gear_sim.analysis.grouping` groups the trajectories into
attractors, which this module characterises.  Every name of the search
(:mod:`~gear_sim.analysis.attractor_types` too) is importable from here.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.attractor_types import (DIVERGED, UNRESOLVED, Attractor, Box, Fractions, SearchSettings,
                                               basin_fractions, default_grid_box)
from gear_sim.analysis.classify import PERIODIC, MotionClass, classify_motion
from gear_sim.analysis.grouping import count_distinct, cycle_distance, group_trajectories
from gear_sim.analysis.sweep import LANES, run_batches, run_sweep
from gear_sim.execution import Backend
from gear_sim.params import ParameterError

__all__ = ["CHUNK", "DIVERGED", "UNRESOLVED", "Attractor", "AttractorSearch", "Box", "Fractions", "SearchSettings",
           "basin_fractions", "characterise_many", "count_distinct", "cycle_distance",
           "default_grid_box", "find_attractors", "group_trajectories", "identify", "run_identification"]

#: initial conditions per task (fixed, so results do not depend on the backend)
CHUNK = 512


def _known_tables(attractors: Sequence[Attractor], s: SearchSettings) -> tuple[np.ndarray, ...]:
    """The kernel's capture tables: cycle points (K, 2), their radii (K,) and labels (K,); the label of
    each grid cell (G * G, or empty); the periods (n,) in a row that identify each attractor."""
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
        return np.ascontiguousarray(np.vstack(pts)), np.concatenate(rad), np.concatenate(lab), cells, periods
    return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), cells, periods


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
    box = np.array([grid_box.lo[0], grid_box.hi[0], grid_box.lo[1], grid_box.hi[1], s.radius])
    args = (s.steps_per_period, s.phase, LANES, s.max_periods, s.max_period, s.tol, s.n_recur, s.n_sample, box,
            s.grid_cells, *_known_tables(known, s))
    return run_batches(system, "find_attractors", P, X0, args, size=CHUNK, pad=False, backend=backend,
                       progress=progress)


@dataclass
class AttractorSearch:
    """Attractors found from a set of initial conditions, and the label of each.

    ics : initial conditions, shape (M, 2).
    labels : index into ``attractors`` of each one's attractor, or DIVERGED / UNRESOLVED, shape (M,).
    status : the kernel's verdict (gear_sim.kernels.STATUS_*), shape (M,).
    periods_used : periods iterated before the verdict, shape (M,).
    params : the parameter vector, shape (n_params,).
    """

    system: str
    params: np.ndarray
    param_names: tuple[str, ...]
    ics: np.ndarray
    labels: np.ndarray
    status: np.ndarray
    periods_used: np.ndarray
    attractors: list[Attractor]
    settings: SearchSettings
    grid_box: Box

    @property
    def rk4_steps(self) -> int:
        """RK4 steps the identification took (over every initial condition)."""
        return int(self.periods_used.sum()) * self.settings.steps_per_period

    def fractions(self) -> "Fractions":
        return basin_fractions(self.labels, len(self.attractors))


def characterise_many(system: Any, P: np.ndarray, attractors: Sequence[Attractor], settings: SearchSettings, *,
                      backend: Backend | None = None) -> list[Attractor]:
    """Motion class, regime and Lyapunov exponents of attractors at parameter rows P (one row each,
    shape (m, n_params)).

    The tangent dynamics run from the last point of each for ``n_lyap`` periods (batches of
    LANES on ``backend``, serial by default); the motion is classified from the recorded section
    points, the exponents and the extremes (the system's regime)."""
    s = settings
    todo = list(attractors)
    if not todo:
        return []
    X0 = np.stack([a.points[-1] for a in todo])
    n_lyap = max(s.n_lyap, 1)
    n_rec = min(64, n_lyap)
    pts, ext, exps = run_sweep(system, "poincare_lyapunov", np.asarray(P, dtype=np.float64), X0,
                               (s.steps_per_period, 0, n_rec, n_lyap), backend=backend or Backend("serial"))
    out = []
    for k, a in enumerate(todo):
        lam = float(exps[k, 0]) if s.n_lyap else float("nan")
        regime = system.regime(ext[k]) if system.regime is not None else ""
        if a.periodic:
            motion = MotionClass(PERIODIC, a.period, regime, lam)
        else:
            # a slowly converging cycle, first taken for a set, is periodic here
            motion = classify_motion(pts[k], exps[k] if s.n_lyap else None, ext[k], system.regime,
                                     max_period=s.max_period)
        out.append(replace(a, motion=motion))
    return out


def identify(system: Any, p: np.ndarray, X0: np.ndarray, settings: SearchSettings, grid_box: Box,
             known: Sequence[Attractor] = (), *, backend: Backend | None = None,
             progress: Callable[[int], None] | None = None
             ) -> tuple[tuple[np.ndarray, ...], np.ndarray, list[Attractor]]:
    """The attractors of initial conditions X0 (M, 2) at parameters p: (the kernel's verdict
    (:func:`run_identification` on ``backend``), labels (M,), attractors): the ``known`` ones first,
    then the new ones, characterised (:func:`characterise_many`, serial)."""
    verdict = run_identification(system, np.tile(p, (len(X0), 1)), X0, settings, grid_box, known, backend=backend,
                                 progress=progress)
    labels, atts = group_trajectories(system, p, verdict, settings, grid_box, known)
    new = atts[len(known):]
    return verdict, labels, atts[:len(known)] + characterise_many(system, np.tile(p, (len(new), 1)), new, settings)


def find_attractors(system: Any, params: Mapping[str, float] | Any = None, ics: np.ndarray | None = None, *,
                    box: Box | None = None, settings: SearchSettings = SearchSettings(),
                    known: Sequence[Attractor] = (), backend: Backend | None = None,
                    progress: Callable[[int], None] | None = None) -> AttractorSearch:
    """Identify the attractor of every initial condition at one parameter set.

    Parameters
    ----------
    system : any ForcedSystem.
    params : parameter mapping (or dataclass); the system's defaults otherwise.
    ics : initial conditions, shape (M, 2).
    box : the box the initial conditions come from; sets the recurrence grid when
        ``settings.grid_box`` is None (default: the bounding box of ``ics``).
    known : attractors found before at the same parameters (e.g. by a pilot run): they
        keep their indices and capture the trajectories that come next to them.
    backend : where the chunks run (default: the process pool); results do not depend on it.
    """
    p = system.param_vector(params)
    X0 = np.asarray(ics, dtype=np.float64)
    if X0.ndim != 2 or X0.shape[1] != 2 or X0.shape[0] < 1:
        raise ParameterError(f"ics must have shape (M, 2) with M >= 1, got {X0.shape}")
    if not np.all(np.isfinite(X0)):
        raise ParameterError("ics must be finite")
    if box is None:
        lo, hi = X0.min(axis=0), X0.max(axis=0)
        pad = np.maximum(hi - lo, 1.0) * 0.05
        box = Box(tuple(lo - pad), tuple(hi + pad), "ics' bounding box")
    gbox = settings.grid_box or default_grid_box(box)
    verdict, labels, atts = identify(system, p, X0, settings, gbox, known, backend=backend, progress=progress)
    return AttractorSearch(system=system.name, params=p, param_names=system.param_names, ics=X0, labels=labels,
                           status=verdict[0], periods_used=verdict[3], attractors=atts, settings=settings,
                           grid_box=gbox)
