"""Grouping identified trajectories into distinct attractors: cycles by their points, aperiodic
sets by the recurrence-grid cells they visit."""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from gear_sim.analysis.attractor_types import DIVERGED, UNRESOLVED, Attractor, Box, SearchSettings
from gear_sim.analysis.classify import PERIODIC, MotionClass, detect_period
from gear_sim.analysis.shooting import cycle_is_unstable
from gear_sim.analysis.sweep import run_sweep
from gear_sim.execution import Backend
from gear_sim.kernels import STATUS_CAPTURED, STATUS_DIVERGED, STATUS_PERIODIC, STATUS_RECURRENT


def _cell_codes(points: np.ndarray, box: Box, G: int) -> np.ndarray:
    """Recurrence-grid cell code of each point (-1 outside the box), shape (m,)."""
    pts = np.asarray(points, dtype=np.float64)
    a = np.floor((pts[:, 0] - box.lo[0]) * (G / (box.hi[0] - box.lo[0])))
    b = np.floor((pts[:, 1] - box.lo[1]) * (G / (box.hi[1] - box.lo[1])))
    ok = np.isfinite(a) & np.isfinite(b) & (a >= 0) & (a < G) & (b >= 0) & (b < G)
    out = np.full(len(pts), -1, np.int64)
    out[ok] = a[ok].astype(np.int64) * G + b[ok].astype(np.int64)
    return out


def _dilate(cells: np.ndarray, G: int) -> np.ndarray:
    """The cells and their 8 neighbours."""
    a, b = np.divmod(cells, G)
    out = []
    for da in (-1, 0, 1):
        for db in (-1, 0, 1):
            aa, bb = a + da, b + db
            ok = (aa >= 0) & (aa < G) & (bb >= 0) & (bb < G)
            out.append(aa[ok] * G + bb[ok])
    return np.unique(np.concatenate(out))


def cycle_distance(cycles: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """max over a cycle's points of the distance (max-norm) to the nearest point of ref; cycles (m, n, 2), ref (n', 2)."""
    d = np.abs(cycles[:, :, None, :] - ref[None, None, :, :]).max(axis=-1)
    return d.min(axis=2).max(axis=1)


def _minimal_cycle(points: np.ndarray, match_tol: float) -> np.ndarray:
    """The cycle with its shortest period: an n-cycle whose points repeat with a divisor d of n
    (within match_tol) is a d-cycle (a slowly converging orbit can pass the n-test first)."""
    n = len(points)
    scale = match_tol * (1.0 + np.abs(points).max())
    for d in range(1, n):
        if n % d == 0 and np.all(np.abs(points[d:] - points[:-d]) <= scale):
            return points[-d:]
    return points


def _trace_set(system: Any, p: np.ndarray, x: np.ndarray, s: SearchSettings) -> np.ndarray:
    """Section points over set_periods periods from a point on a set, shape (set_periods, 2)."""
    pts, _ = run_sweep(system, "poincare", p[None, :], np.asarray(x, dtype=np.float64)[None, :],
                       (s.steps_per_period, 0, s.set_periods), backend=Backend("serial"))
    return pts[0]


def _identified(verdict: tuple[np.ndarray, ...], s: SearchSettings):
    """(i, points, recurrent, n) of each trajectory i that found a cycle or an aperiodic set, in index order:
    a periodic one's cycle at its shortest period (n its length); a recurrent one's recorded points, or
    their last n if they repeat with period n (a slowly converging cycle), else n = 0 (a set)."""
    status, period, _, _, count, sample = verdict
    for i in np.flatnonzero((status == STATUS_PERIODIC) | (status == STATUS_RECURRENT)):
        if status[i] == STATUS_PERIODIC:
            pts = _minimal_cycle(sample[i, :int(period[i])], s.match_tol)
            yield int(i), pts, False, len(pts)
        else:
            pts = sample[i, :count[i]]
            n = detect_period(pts, max_period=s.max_period, rtol=1e-4)
            yield int(i), pts[-n:] if n else pts, True, n


def group_trajectories(system: Any, p: np.ndarray, verdict: tuple[np.ndarray, ...], settings: SearchSettings,
                       grid_box: Box, known: Sequence[Attractor] = ()) -> tuple[np.ndarray, list[Attractor]]:
    """Labels (M,) and attractors (the known ones first, then new ones by first initial condition).

    Cycles of equal period match when within ``match_tol``; a recurrent set matches an
    attractor when most of its recorded points fall in (the neighbourhood of) its cells.
    A recurrent trajectory whose recorded points repeat is a slowly converging cycle.
    """
    s = settings
    status, _, klabel, _, count, sample = verdict
    M = status.size
    labels = np.full(M, UNRESOLVED, np.int64)
    labels[status == STATUS_DIVERGED] = DIVERGED
    cap = status == STATUS_CAPTURED
    labels[cap] = klabel[cap]
    attractors = list(known)
    cycles: dict[int, list[int]] = {}  # period -> trajectories
    cyc_pts: dict[int, np.ndarray] = {}
    sets = []
    for i, pts, _, n in _identified(verdict, s):
        if n:
            cycles.setdefault(n, []).append(i)
            cyc_pts[i] = pts
        else:
            sets.append(i)
    first_of: dict[int, int] = {}  # attractor index -> first initial condition (new ones)
    for n in sorted(cycles):
        idx = np.array(sorted(cycles[n]), dtype=np.int64)
        C = np.stack([cyc_pts[i] for i in idx])
        todo = np.ones(len(idx), dtype=bool)
        for k, a in enumerate(attractors):
            if a.periodic and a.period == n and todo.any():
                near = cycle_distance(C[todo], a.points) <= s.match_tol * (1.0 + np.abs(a.points).max())
                sel = np.flatnonzero(todo)[near]
                labels[idx[sel]] = k
                todo[sel] = False
        while todo.any():
            j = int(np.flatnonzero(todo)[0])
            ref = C[j]
            near = cycle_distance(C[todo], ref) <= s.match_tol * (1.0 + np.abs(ref).max())
            sel = np.flatnonzero(todo)[near]
            todo[sel] = False
            if cycle_is_unstable(system, p, ref, s.steps_per_period, s.match_tol * (1.0 + np.abs(ref).max())):
                continue  # e.g. started on a saddle: an unstable invariant set is no attractor (UNRESOLVED)
            k = len(attractors)
            attractors.append(Attractor(k, MotionClass(PERIODIC, n), ref.copy()))
            first_of[k] = int(idx[j])
            labels[idx[sel]] = k
    G = s.grid_cells
    for i in sets:
        cells = _cell_codes(sample[i, :count[i]], grid_box, G)
        cells = cells[cells >= 0]
        hit = -1
        for k, a in enumerate(attractors):
            if not a.periodic and cells.size and np.mean(np.isin(cells, a.cells)) >= 0.5:
                hit = k
                break
        if hit < 0:
            trace = _trace_set(system, p, sample[i, count[i] - 1], s)
            own = _cell_codes(np.vstack([sample[i, :count[i]], trace]), grid_box, G)
            hit = len(attractors)
            attractors.append(Attractor(hit, MotionClass("aperiodic"), trace[-min(len(trace), 500):].copy(),
                                        _dilate(own[own >= 0], G)))
            first_of[hit] = i
        labels[i] = hit
    # new attractors numbered in the order of their first initial condition
    n_known = len(known)
    new = sorted(first_of, key=first_of.get)
    if new:
        lut = np.arange(len(attractors))
        lut[new] = np.arange(n_known, len(attractors))
        ok = labels >= 0
        labels[ok] = lut[labels[ok]]
        ordered = list(known) + [attractors[old] for old in new]
        attractors = [replace(a, id=k) if k >= n_known else a for k, a in enumerate(ordered)]
    return labels, attractors


def count_distinct(verdict: tuple[np.ndarray, ...], settings: SearchSettings) -> int:
    """Number of distinct bounded attractors among trajectories at one parameter set (no tracing).

    Cycles are told apart as in :func:`group_trajectories`; aperiodic sets by their recorded points'
    bounding boxes (overlapping boxes are one set).  Diverged and unresolved trajectories do not count.
    """
    cycles: list[np.ndarray] = []
    boxes: list[np.ndarray] = []
    for _, pts, recurrent, n in _identified(verdict, settings):
        if not n:
            bb = np.concatenate([pts.min(axis=0), pts.max(axis=0)])
            if not any(np.all(bb[:2] <= o[2:]) and np.all(o[:2] <= bb[2:]) for o in boxes):
                boxes.append(bb)
            continue
        if recurrent:
            pts = _minimal_cycle(pts, settings.match_tol)
        tol = settings.match_tol * (1.0 + np.abs(pts).max())
        if not any(len(c) == len(pts) and cycle_distance(pts[None], c)[0] <= tol for c in cycles):
            cycles.append(pts)
    return len(cycles) + len(boxes)
