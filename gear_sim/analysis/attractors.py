"""Attractors of the stroboscopic map of any :class:`~gear_sim.systems.ForcedSystem`, found by recurrences.

Modelled on Attractors.jl's ``AttractorsViaRecurrences``: every initial condition
is iterated on the period map x -> x(T) by the compiled ``find_attractors`` kernel
(:mod:`gear_sim.kernels`) only until its attractor is identified, so that most
trajectories stop after a few tens of periods:

* a periodic orbit, when its last n section points repeat within a tolerance;
* an aperiodic (chaotic or quasi-periodic) set, after a long run of recurrences
  to cells of a state-space grid the trajectory visited before;
* divergence, when it leaves ``|x1|, |x2| <= radius``;
* a known attractor (found before, e.g. by a pilot run), when it stays next to it
  for a few periods in a row (a capture).

:func:`find_attractors` then groups the identified trajectories into distinct
attractors (cycles by their points, sets by their grid cells), gives every initial
condition the index of its attractor (or :data:`DIVERGED` / :data:`UNRESOLVED`)
and characterises each attractor (motion class, maximal Lyapunov exponent and,
for the gear pair, contact regime) with the sweep kernels.

Work is cut into chunks of :data:`CHUNK` initial conditions, whatever the
backend (:mod:`gear_sim.execution`), so the labels are bit-identical on every
backend and for every number of workers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.classify import PERIODIC, MotionClass, classify_motion, detect_period
from gear_sim.analysis.shooting import cycle_is_unstable
from gear_sim.analysis.sweep import LANES, run_sweep
from gear_sim.execution import Backend, as_backend, map_tasks
from gear_sim.kernels import (STATUS_CAPTURED, STATUS_DIVERGED, STATUS_PERIODIC, STATUS_RECURRENT, kernel_spec,
                              load_kernels)
from gear_sim.params import ParameterError

#: label of an initial condition whose trajectory diverged
DIVERGED = -1
#: label of an initial condition not identified within max_periods
UNRESOLVED = -2
#: initial conditions per task (fixed, so results do not depend on the backend)
CHUNK = 512


@dataclass(frozen=True)
class Box:
    """A rectangle of the state plane: lo = (x1_min, x2_min), hi = (x1_max, x2_max)."""

    lo: tuple[float, float]
    hi: tuple[float, float]
    name: str = "box"

    def __post_init__(self) -> None:
        lo, hi = tuple(map(float, self.lo)), tuple(map(float, self.hi))
        if len(lo) != 2 or len(hi) != 2:
            raise ParameterError(f"{self.name} needs two lower and two upper bounds")
        for a, b, axis in zip(lo, hi, ("x1", "x2")):
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ParameterError(f"{self.name}: the {axis} bounds must be finite, got [{a:g}, {b:g}]")
            if not b > a:
                raise ParameterError(f"{self.name} is empty: the {axis} upper bound must be > the lower one, "
                                     f"got [{a:g}, {b:g}]")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def from_bounds(cls, bounds: Sequence[float], name: str = "box") -> "Box":
        """From (x1_min, x1_max, x2_min, x2_max)."""
        b = [float(v) for v in bounds]
        if len(b) != 4:
            raise ParameterError(f"{name} takes 4 numbers X1MIN X1MAX X2MIN X2MAX, got {len(b)}")
        return cls((b[0], b[2]), (b[1], b[3]), name)

    def scaled(self, factor: float) -> "Box":
        """The box scaled by ``factor`` about its centre."""
        c = [(a + b) / 2 for a, b in zip(self.lo, self.hi)]
        w = [(b - a) / 2 * factor for a, b in zip(self.lo, self.hi)]
        return Box((c[0] - w[0], c[1] - w[1]), (c[0] + w[0], c[1] + w[1]), self.name)

    def grid(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates (x1 values (n1,), x2 values (n2,)) of an n1 x n2 grid."""
        n1, n2 = (int(s) for s in shape)
        if n1 < 2 or n2 < 2:
            raise ParameterError(f"a grid needs at least 2 x 2 cells, got {n1} x {n2}")
        e1 = np.linspace(self.lo[0], self.hi[0], n1 + 1)
        e2 = np.linspace(self.lo[1], self.hi[1], n2 + 1)
        return 0.5 * (e1[1:] + e1[:-1]), 0.5 * (e2[1:] + e2[:-1])

    def sample(self, n: int, seed: int) -> np.ndarray:
        """n uniformly random points (seeded), shape (n, 2)."""
        if int(n) < 1:
            raise ParameterError(f"number of initial conditions must be >= 1, got {n}")
        rng = np.random.default_rng(seed)
        return np.column_stack([rng.uniform(self.lo[0], self.hi[0], int(n)),
                                rng.uniform(self.lo[1], self.hi[1], int(n))])


@dataclass(frozen=True)
class SearchSettings:
    """How trajectories are identified (the recurrence algorithm's knobs).

    steps_per_period : RK4 steps per forcing period.
    max_periods : periods after which a trajectory is called unresolved.
    max_period : longest cycle looked for (period-n, n <= max_period).
    tol : cycle tolerance, relative: |x_k - x_(k-n)| <= tol (1 + |x_k|) per coordinate.
    n_recur : recurrences in a row on the grid that mark an aperiodic set.
    n_sample : points recorded on such a set (and the most cycle points kept).
    grid_cells : cells per axis of the recurrence grid.
    grid_box : the recurrence grid's box (None: the initial-condition box scaled by 3).
    radius : a trajectory with |x1| or |x2| > radius has diverged.
    capture_radius : distance (max-norm) to a known cycle point that counts as next to it.
    capture_periods : periods in a row next to a known cycle that identify it.
    set_capture_periods : periods in a row in a known set's cells that identify it.
    match_tol : two cycles are one attractor if every point of one is within
        match_tol (1 + |x|) of a point of the other.
    set_periods : periods traced on a newly found set to learn its cells.
    n_lyap : periods for each attractor's Lyapunov exponents (0: not computed).
    phase : the section is taken at t = (n + phase) T, 0 <= phase < 1.
    """

    steps_per_period: int = 400
    max_periods: int = 1000
    max_period: int = 16
    tol: float = 1e-6
    n_recur: int = 100
    n_sample: int = 32
    grid_cells: int = 50
    grid_box: Box | None = None
    radius: float = 1e6
    capture_radius: float = 1e-2
    capture_periods: int = 3
    set_capture_periods: int = 30
    match_tol: float = 1e-3
    set_periods: int = 500
    n_lyap: int = 200
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name, low in (("steps_per_period", 4), ("max_periods", 2), ("max_period", 1), ("n_recur", 1),
                          ("n_sample", 1), ("grid_cells", 2), ("capture_periods", 1),
                          ("set_capture_periods", 1), ("set_periods", 1), ("n_lyap", 0)):
            v = getattr(self, name)
            if int(v) != v or v < low:
                raise ParameterError(f"{name} must be an integer >= {low}, got {v!r}")
        for name in ("tol", "radius", "capture_radius", "match_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
        if not (0.0 <= self.phase < 1.0):
            raise ParameterError(f"phase must be in [0, 1), got {self.phase!r}")
        if self.n_sample < self.max_period:
            raise ParameterError(f"n_sample must be >= max_period = {self.max_period}, got {self.n_sample}")


@dataclass
class Attractor:
    """One attractor of the period map.

    id : its identity (index in its search; kept across parameter values by the continuation).
    motion : motion class (period-n / chaotic / quasi-periodic ..., regime, max exponent).
    points : section points on it, shape (m, 2): the n cycle points, or points of the set.
    cells : for an aperiodic set, the recurrence-grid cells it visits (sorted codes), else None.
    """

    id: int
    motion: MotionClass
    points: np.ndarray
    cells: np.ndarray | None = None

    @property
    def label(self) -> str:
        return self.motion.label

    @property
    def periodic(self) -> bool:
        return self.cells is None

    @property
    def period(self) -> int:
        return self.motion.period

    @property
    def centre(self) -> np.ndarray:
        return self.points.mean(axis=0)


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


@dataclass(frozen=True)
class Fractions:
    """Basin fractions of attractors 0..n-1 (and of the diverged / unresolved) with binomial standard errors.

    fraction, stderr : shape (n,); stderr = sqrt(f (1 - f) / total).
    """

    fraction: np.ndarray
    stderr: np.ndarray
    diverged: float
    unresolved: float
    total: int


def basin_fractions(labels: np.ndarray, n_attractors: int) -> Fractions:
    """Fractions of initial conditions per attractor, with sampling (binomial) standard errors."""
    labels = np.asarray(labels)
    total = int(labels.size)
    if total == 0:
        raise ParameterError("no initial conditions to count")
    counts = np.array([np.count_nonzero(labels == k) for k in range(n_attractors)], dtype=np.float64)
    f = counts / total
    return Fractions(fraction=f, stderr=np.sqrt(f * (1.0 - f) / total),
                     diverged=float(np.count_nonzero(labels == DIVERGED)) / total,
                     unresolved=float(np.count_nonzero(labels == UNRESOLVED)) / total, total=total)


# --- running the kernel -------------------------------------------------------------------------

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


# --- grouping trajectories into attractors ---------------------------------------------------------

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


def group_trajectories(system: Any, p: np.ndarray, verdict: tuple[np.ndarray, ...], settings: SearchSettings,
                       grid_box: Box, known: Sequence[Attractor] = ()) -> tuple[np.ndarray, list[Attractor]]:
    """Labels (M,) and attractors (the known ones first, then new ones by first initial condition).

    Cycles of equal period match when within ``match_tol``; a recurrent set matches an
    attractor when most of its recorded points fall in (the neighbourhood of) its cells.
    A recurrent trajectory whose recorded points repeat is a slowly converging cycle.
    """
    s = settings
    status, period, klabel, _, count, sample = verdict
    M = status.size
    labels = np.full(M, UNRESOLVED, np.int64)
    labels[status == STATUS_DIVERGED] = DIVERGED
    cap = status == STATUS_CAPTURED
    labels[cap] = klabel[cap]
    attractors = list(known)
    # cycles: (index, period, points)
    cycles: dict[int, list[int]] = {}
    cyc_pts: dict[int, np.ndarray] = {}
    for i in np.flatnonzero(status == STATUS_PERIODIC):
        pts = _minimal_cycle(sample[i, :int(period[i])], s.match_tol)
        cycles.setdefault(len(pts), []).append(int(i))
        cyc_pts[int(i)] = pts
    sets = []
    for i in np.flatnonzero(status == STATUS_RECURRENT):
        pts = sample[i, :count[i]]
        n = detect_period(pts, max_period=s.max_period, rtol=1e-4)
        if n:
            cycles.setdefault(n, []).append(int(i))
            cyc_pts[int(i)] = pts[-n:]
        else:
            sets.append(int(i))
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
    remap = {old: n_known + r for r, old in enumerate(new)}
    if remap:
        lut = np.arange(len(attractors))
        for old, nw in remap.items():
            lut[old] = nw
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
    status, period, _, _, count, sample = verdict
    cycles: list[np.ndarray] = []
    boxes: list[np.ndarray] = []
    for i in range(status.size):
        if status[i] == STATUS_PERIODIC:
            pts = _minimal_cycle(sample[i, :int(period[i])], settings.match_tol)
        elif status[i] == STATUS_RECURRENT:
            pts = sample[i, :count[i]]
            n = detect_period(pts, max_period=settings.max_period, rtol=1e-4)
            if not n:
                bb = np.concatenate([pts.min(axis=0), pts.max(axis=0)])
                if not any(np.all(bb[:2] <= o[2:]) and np.all(o[:2] <= bb[2:]) for o in boxes):
                    boxes.append(bb)
                continue
            pts = _minimal_cycle(pts[-n:], settings.match_tol)
        else:
            continue
        tol = settings.match_tol * (1.0 + np.abs(pts).max())
        if not any(len(c) == len(pts) and cycle_distance(pts[None], c)[0] <= tol for c in cycles):
            cycles.append(pts)
    return len(cycles) + len(boxes)


def characterise(system: Any, p: np.ndarray, attractors: Sequence[Attractor], settings: SearchSettings,
                 start: int = 0, *, backend: Backend | None = None) -> list[Attractor]:
    """Motion class, regime and Lyapunov exponents of attractors[start:] from a point on each."""
    todo = list(attractors[start:])
    done = characterise_many(system, np.tile(p, (len(todo), 1)), todo, settings, backend=backend)
    return list(attractors[:start]) + done


def characterise_many(system: Any, P: np.ndarray, attractors: Sequence[Attractor], settings: SearchSettings, *,
                      backend: Backend | None = None) -> list[Attractor]:
    """:func:`characterise` for attractors at parameter rows P (one row each, shape (m, n_params)).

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


def default_grid_box(ic_box: Box) -> Box:
    """The recurrence grid's default box: the initial-condition box scaled by 3 about its centre."""
    return replace(ic_box.scaled(3.0), name="grid box")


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
    verdict = run_identification(system, np.tile(p, (len(X0), 1)), X0, settings, gbox, known,
                                 backend=backend, progress=progress)
    labels, atts = group_trajectories(system, p, verdict, settings, gbox, known)
    atts = characterise(system, p, atts, settings, start=len(known))
    return AttractorSearch(system=system.name, params=p, param_names=system.param_names, ics=X0, labels=labels,
                           status=verdict[0], periods_used=verdict[3], attractors=atts, settings=settings,
                           grid_box=gbox)
