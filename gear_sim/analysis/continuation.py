"""Global continuation of attractors and basin fractions over one parameter (Attractors.jl's
``global_continuation``; docs/dynamics.md, "Global continuation").

At every value the attractors are found from fresh seeded samples of the box, computed once for
both directions, in parallel; sweeping up or down (:data:`DIRECTIONS`), the previous value's
attractors also seed the search, and attractors are matched across values (by seed, then by the
distance of their centres, else born), so that each keeps one identity.  :func:`coexistence_table`
lists births, deaths and the windows where attractors coexist.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.attractors import (Attractor, Box, SearchSettings, basin_fractions, characterise_many,
                                          default_grid_box, group_trajectories, run_identification)
from gear_sim.execution import Backend
from gear_sim.params import ParameterError

#: sweep directions
UP, DOWN = "up", "down"
DIRECTIONS = (UP, DOWN)


@dataclass
class Branch:
    """One attractor identity over the sweep: where it exists and what it is there.

    present : shape (n,), True where the attractor exists (values in increasing order).
    fraction, stderr : basin fraction and its binomial standard error, shape (n,) (NaN where absent).
    members : value index -> the Attractor there.
    """

    id: int
    present: np.ndarray
    fraction: np.ndarray
    stderr: np.ndarray
    members: dict[int, Attractor] = field(default_factory=dict)

    def labels(self, lo: int = 0, hi: int | None = None) -> list[str]:
        """Distinct motion labels along the branch (value indices lo..hi), in order."""
        out: list[str] = []
        for i in sorted(self.members):
            lab = self.members[i].label
            if lo <= i and (hi is None or i <= hi) and (not out or out[-1] != lab):
                out.append(lab)
        return out


@dataclass
class Continuation:
    """Attractors over a sweep in one direction; ``values`` increasing, ``order`` the sweep order."""

    system: str
    param_name: str
    direction: str
    values: np.ndarray
    branches: list[Branch]


@dataclass(frozen=True)
class Event:
    """A birth, a death or a coexistence window, with the values that bracket its edges."""

    kind: str           # "born", "dies", "coexist"
    ids: tuple[int, ...]
    start: float
    stop: float
    text: str


@dataclass
class CoexistenceTable:
    """Births, deaths and coexistence windows of one continuation."""

    direction: str
    param_name: str
    events: list[Event]

    def format(self) -> str:
        lines = [f"sweeping {self.param_name} {self.direction}:"]
        lines += [f"  {e.text}" for e in self.events] or ["  (nothing)"]
        return "\n".join(lines)


@dataclass
class ContinuationResult:
    """Continuations in each direction asked for, and the settings."""

    system: str
    param_name: str
    values: np.ndarray
    params: np.ndarray
    runs: dict[str, Continuation]
    settings: SearchSettings
    n_ics: int
    rk4_steps: int = 0

    def tables(self) -> dict[str, CoexistenceTable]:
        return {d: coexistence_table(c) for d, c in self.runs.items()}

    def save_npz(self, path: str | Path) -> Path:
        arrays: dict[str, np.ndarray] = dict(values=self.values, params=self.params)
        meta: dict[str, Any] = dict(system=self.system, param_name=self.param_name, n_ics=self.n_ics, runs={})
        for d, c in self.runs.items():
            for name in ("present", "fraction", "stderr"):
                arrays[f"{d}_{name}"] = np.array([getattr(b, name) for b in c.branches]).reshape(len(c.branches), -1)
            meta["runs"][d] = [dict(id=b.id, labels=b.labels()) for b in c.branches]
        np.savez_compressed(path, **arrays, meta=json.dumps(meta))
        return Path(path)

    def rows(self) -> list[dict[str, Any]]:
        """Long format: one row per (direction, value, attractor)."""
        out = []
        for d, c in self.runs.items():
            for b in c.branches:
                for i, a in sorted(b.members.items()):
                    out.append(dict(direction=d, value=float(self.values[i]), id=b.id, label=a.label,
                                    kind=a.motion.kind, period=a.period, regime=a.motion.regime,
                                    max_exponent=a.motion.max_exponent, fraction=float(b.fraction[i]),
                                    stderr=float(b.stderr[i]), x1=float(a.points[0, 0]), x2=float(a.points[0, 1])))
        return out


def _continue(system: Any, P: np.ndarray, order: Sequence[int], fresh: list[tuple[np.ndarray, list[Attractor]]],
              settings: SearchSettings, gbox: Box, match_distance: float) -> tuple[list[dict[int, Attractor]],
                                                                                   list[dict[int, int]], int]:
    """Sequential seeded sweep: per value, {id: attractor} and {id: index into that value's list}; steps used."""
    n = len(P)
    prev: dict[int, Attractor] = {}
    next_id = 0
    members: list[dict[int, Attractor]] = [dict() for _ in range(n)]
    where: list[dict[int, int]] = [dict() for _ in range(n)]
    steps = 0
    for vi in order:
        p = P[vi]
        _, f_atts = fresh[vi]
        prev_ids = list(prev)
        atts = list(f_atts)
        seed_lab = np.zeros(0, np.int64)  # the label of each previous attractor's seed (its last point)
        if prev_ids:
            seeds = np.stack([prev[i].points[-1] for i in prev_ids])
            verdict = run_identification(system, np.tile(p, (len(seeds), 1)), seeds, settings, gbox, atts,
                                         backend=Backend("serial"))
            steps += int(verdict[3].sum()) * settings.steps_per_period
            seed_lab, atts = group_trajectories(system, p, verdict, settings, gbox, atts)
        assign: dict[int, int] = {}  # current index -> id
        # 1. by seed
        claims: dict[int, list[int]] = {}
        for s, lab in enumerate(seed_lab):
            if lab >= 0:
                claims.setdefault(int(lab), []).append(prev_ids[s])
        for c, ids in claims.items():
            best = min(ids, key=lambda i: (float(np.abs(prev[i].centre - atts[c].centre).max()), i))
            assign[c] = best
        used = set(assign.values())
        # 2. by distance
        for c in range(len(atts)):
            if c in assign:
                continue
            left = [i for i in prev_ids if i not in used]
            if left:
                d = [float(np.abs(prev[i].centre - atts[c].centre).max()) for i in left]
                k = int(np.argmin(d))
                if d[k] <= match_distance:
                    assign[c] = left[k]
                    used.add(left[k])
        # 3. births
        for c in range(len(atts)):
            if c not in assign:
                assign[c] = next_id
                next_id += 1
        next_id = max(next_id, max(assign.values(), default=-1) + 1)
        prev = {}
        for c, i in assign.items():
            prev[i] = atts[c]
            members[vi][i] = atts[c]
            where[vi][i] = c
    return members, where, steps


def _align_ids(up: list[dict[int, Attractor]], down: list[dict[int, Attractor]], where: list[dict[int, int]]) -> None:
    """Renumber the down sweep's ids (in place) so that a branch sharing an attractor with an up
    branch at some value takes its id (one colour per attractor in both directions)."""
    ids = sorted({i for m in down for i in m})
    owner: dict[tuple[int, bytes], int] = {(vi, a.points.tobytes()): i for vi, m in enumerate(up) for i, a in m.items()}
    taken: set[int] = set()
    new: dict[int, int] = {}
    for i in ids:
        cands = sorted({owner[(vi, m[i].points.tobytes())] for vi, m in enumerate(down)
                        if i in m and (vi, m[i].points.tobytes()) in owner} - taken)
        if cands:
            new[i] = cands[0]
            taken.add(cands[0])
    nxt = max([i for m in up for i in m] + list(new.values()) + [-1]) + 1
    for i in ids:
        if i not in new:
            new[i] = nxt
            nxt += 1
    for vi in range(len(down)):
        down[vi] = {new[i]: a for i, a in down[vi].items()}
        where[vi] = {new[i]: c for i, c in where[vi].items()}


def global_continuation(system: Any, param_name: str, values: Sequence[float], *,
                        base: Mapping[str, float] | Any = None, box: Box, n_ics: int = 64, seed: int = 0,
                        settings: SearchSettings = SearchSettings(), directions: Sequence[str] = DIRECTIONS,
                        match_distance: float | None = None, backend: Backend | None = None,
                        progress: Callable[[int], None] | None = None) -> ContinuationResult:
    """Attractors and basin fractions over a parameter, matched across values, sweeping up and/or down.

    Parameters
    ----------
    system : any ForcedSystem.
    param_name : the parameter varied; values : its values (sorted here, >= 2 of them).
    base : the other parameters.
    box : the box the n_ics fresh initial conditions per value are drawn from (seed + value index).
    directions : ("up", "down") or one of them.
    match_distance : the largest centre distance for matching by distance (default: a tenth of
        the box's larger side).
    backend : where the fresh samples run (the process pool by default); results do not depend on it.
    progress : called with the number of fresh initial conditions finished.
    """
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim != 1 or vals.size < 2:
        raise ParameterError(f"values must hold at least 2 values of {param_name}, got shape {vals.shape}")
    if not np.all(np.isfinite(vals)):
        raise ParameterError(f"values of {param_name} must be finite")
    vals = np.unique(vals)
    if vals.size < 2:
        raise ParameterError(f"values of {param_name} must hold at least 2 distinct values")
    bad = [d for d in directions if d not in DIRECTIONS]
    if bad or not directions:
        raise ParameterError(f"directions must be among {DIRECTIONS}, got {list(directions)}")
    if int(n_ics) < 1:
        raise ParameterError(f"n_ics must be >= 1, got {n_ics}")
    P = system.param_grid(param_name, vals, base)
    gbox = settings.grid_box or default_grid_box(box)
    md = match_distance if match_distance is not None else 0.1 * max(box.hi[0] - box.lo[0], box.hi[1] - box.lo[1])
    n = len(vals)
    X = np.vstack([box.sample(n_ics, seed + i) for i in range(n)])
    verdict = run_identification(system, np.repeat(P, n_ics, axis=0), X, settings, gbox, backend=backend,
                                 progress=progress)
    steps = int(verdict[3].sum()) * settings.steps_per_period
    fresh = []
    for i in range(n):
        sl = slice(i * n_ics, (i + 1) * n_ics)
        fresh.append(group_trajectories(system, P[i], tuple(v[sl] for v in verdict), settings, gbox))
    runs_raw = {}
    for d in directions:
        order = range(n) if d == UP else range(n - 1, -1, -1)
        members, where, s = _continue(system, P, order, fresh, settings, gbox, md)
        runs_raw[d] = (members, where)
        steps += s
    # characterise every distinct attractor once per value (the fresh ones are shared by both
    # directions), all values in one batched run on the backend
    todo: dict[tuple[int, bytes], Attractor] = {}
    for members, _ in runs_raw.values():
        for i in range(n):
            for a in members[i].values():
                todo.setdefault((i, a.points.tobytes()), a)
    keys = list(todo)
    done = characterise_many(system, P[[k[0] for k in keys]], [todo[k] for k in keys], settings, backend=backend)
    cache = dict(zip(keys, done))
    if UP in runs_raw and DOWN in runs_raw:
        _align_ids(runs_raw[UP][0], *runs_raw[DOWN])
    fractions = [basin_fractions(labels, len(atts)) for labels, atts in fresh]
    runs = {}
    for d, (members, where) in runs_raw.items():
        ids = sorted({i for m in members for i in m})
        branches = []
        for bid in ids:
            present = np.array([bid in m for m in members])
            frac = np.full(n, np.nan)
            err = np.full(n, np.nan)
            mem = {}
            for i in range(n):
                if bid in members[i]:
                    c = where[i][bid]
                    fresh_one = c < len(fresh[i][1])  # else found by a seed only: no basin in the samples
                    frac[i] = fractions[i].fraction[c] if fresh_one else 0.0
                    err[i] = fractions[i].stderr[c] if fresh_one else 0.0
                    a = cache[(i, members[i][bid].points.tobytes())]
                    mem[i] = Attractor(bid, a.motion, a.points, a.cells)
            branches.append(Branch(bid, present, frac, err, mem))
        runs[d] = Continuation(system.name, param_name, d, vals, branches)
    return ContinuationResult(system=system.name, param_name=param_name, values=vals, params=P, runs=runs,
                              settings=settings, n_ics=int(n_ics), rk4_steps=steps)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b] (inclusive) of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def _describe(b: Branch, lo: int, hi: int) -> str:
    return f"#{b.id} ({' -> '.join(b.labels(lo, hi))})"


def coexistence_table(c: Continuation) -> CoexistenceTable:
    """Each attractor's birth and death (in the sweep's direction) and every coexistence window.

    An edge between grid values v_k and v_(k+1) is reported as the bracket [v_k, v_(k+1)].
    """
    v = c.values
    n = len(v)
    events: list[Event] = []
    name = c.param_name
    for b in c.branches:
        for lo, hi in _runs(b.present):
            first, last = (lo, hi) if c.direction == UP else (hi, lo)
            step = 1 if c.direction == UP else -1
            if 0 <= first - step < n:
                a, z = sorted((v[first - step], v[first]))
                events.append(Event("born", (b.id,), float(a), float(z),
                                    f"{_describe(b, lo, hi)} is born between {name} = {a:.4g} and {z:.4g}"))
            if 0 <= last + step < n:
                a, z = sorted((v[last], v[last + step]))
                events.append(Event("dies", (b.id,), float(a), float(z),
                                    f"{_describe(b, lo, hi)} dies between {name} = {a:.4g} and {z:.4g}"))
    for i, b1 in enumerate(c.branches):
        for b2 in c.branches[i + 1:]:
            for lo, hi in _runs(b1.present & b2.present):
                events.append(Event("coexist", (b1.id, b2.id), float(v[lo]), float(v[hi]),
                                    f"{_describe(b1, lo, hi)} and {_describe(b2, lo, hi)} coexist from "
                                    f"{name} = {v[lo]:.4g} to {v[hi]:.4g}"))
    for (la, lb), runs in motion_windows(c).items():
        for lo, hi in runs:
            events.append(Event("motions coexist", (), float(v[lo]), float(v[hi]),
                                f"{la} and {lb} coexist from {name} = {v[lo]:.4g} to {v[hi]:.4g}"))
    events.sort(key=lambda e: (e.start, e.kind))
    return CoexistenceTable(c.direction, name, events)


def motion_windows(c: Continuation) -> dict[tuple[str, str], list[tuple[int, int]]]:
    """For every two distinct motion labels (e.g. 'period-1, in mesh' and 'period-1, single-sided
    impact'): the runs of value indices [a, b] where attractors of both coexist."""
    n = len(c.values)
    at: list[set[str]] = [set() for _ in range(n)]
    for b in c.branches:
        for i, a in b.members.items():
            at[i].add(a.label)
    labels = sorted(set().union(*at)) if at else []
    out = {}
    for k, la in enumerate(labels):
        for lb in labels[k + 1:]:
            runs = _runs(np.array([la in s and lb in s for s in at]))
            if runs:
                out[(la, lb)] = runs
    return out
