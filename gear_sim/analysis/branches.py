"""Branches of periodic orbits seeded from the attractors (or a given point), and their tables.

:func:`orbit_branches` is the API behind ``gear-sim orbits``: at the start
parameters it finds the periodic attractors (:func:`~gear_sim.analysis.attractors.find_attractors`
from a grid of initial conditions) or takes the user's point, solves each orbit by
shooting and follows it both ways (:func:`~gear_sim.analysis.orbits.continue_orbit`);
a seed whose orbit already lies on a branch found before starts no new one (the two
attractors of the gear pair at ω = 0.66 lie on one S-shaped branch).  Optionally
the period-2n branch of every period doubling found is followed too, and the two
branches born at every branch point (the asymmetric orbits of a symmetry-breaking
pitchfork), each one task.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.attractors import Box, find_attractors
from gear_sim.analysis.catalog import resolve_system, system_ref
from gear_sim.analysis.locate import PointCurve, locate_point, point_curve
from gear_sim.analysis.orbits import Branch, ContinuationSettings, continue_orbit, find_orbit
from gear_sim.analysis.shooting import PeriodicOrbit, ShootingError, ShootingSettings, flow, shoot
from gear_sim.analysis.switching import switch_branch_point, switch_period_doubling
from gear_sim.analysis.table import write_rows
from gear_sim.execution import Backend, map_tasks


@dataclass
class Seed:
    """Where a branch starts: a point, its period and where it came from."""

    x: tuple[float, float]
    period: int
    source: str


def attractor_seeds(system: Any, params: Mapping[str, float] | Any, *, box: Any = None, grid: int = 8,
                    max_period: int = 8) -> list[Seed]:
    """A point of every periodic attractor (period <= max_period) from a grid x grid of initial conditions."""
    box = box or Box((-3.0, -3.0), (3.0, 3.0), "seed box")
    g1 = np.linspace(box.lo[0], box.hi[0], grid)
    g2 = np.linspace(box.lo[1], box.hi[1], grid)
    ics = np.array([(a, b) for a in g1 for b in g2])
    if isinstance(params, np.ndarray):
        params = dict(zip(system.param_names, map(float, params)))
    found = find_attractors(system, params, ics, box=box, backend=Backend("serial"))
    return [Seed(tuple(map(float, a.points[0])), int(a.period), f"attractor {a.id}: {a.label}")
            for a in found.attractors if a.periodic and 1 <= a.period <= max_period]


def on_branch(system: Any, branch: Branch, orbit: PeriodicOrbit, index: int, tol: float = 1e-6) -> bool:
    """Whether ``orbit`` (or its image under P^k) lies on ``branch``: the orbit is re-solved at its
    parameter value from the branch point nearest that value on each segment crossing it."""
    if branch.period % orbit.period and orbit.period % branch.period:
        return False
    lam = orbit.params[index]
    v = branch.values
    settings = orbit.extra.get("shooting", ShootingSettings())
    targets = [orbit.x]
    for _ in range(max(branch.period, orbit.period) - 1):
        targets.append(flow(system, orbit.params, targets[-1], 1, settings).x)
    for i in np.flatnonzero((v[:-1] - lam) * (v[1:] - lam) <= 0):
        near = branch.orbits[i] if abs(v[i] - lam) <= abs(v[i + 1] - lam) else branch.orbits[i + 1]
        try:
            o = shoot(system, orbit.params, near.x, period=branch.period, settings=settings)
        except ShootingError:
            continue
        if any(np.max(np.abs(o.x - t)) < tol * (1 + np.max(np.abs(t))) for t in targets):
            return True
    return False


def orbit_branches(system: Any, param: str, bounds: tuple[float, float], *,
                   params: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None, period: int = 1,
                   seeds: Sequence[Seed] | None = None, settings: ContinuationSettings = ContinuationSettings(),
                   shooting: ShootingSettings = ShootingSettings(), switch_doublings: bool = False,
                   switch_branch_points: bool = False, settle_periods: int = 0,
                   progress: Callable[[str], None] | None = None,
                   backend: Any = None) -> list[Branch]:
    """Every branch through the seeds at ``params``, followed in ``param`` over ``bounds``.

    x0, period : one seed (the user's point); else ``seeds``; else the periodic attractors.
    switch_doublings : also follow the period-2n branch born at each period doubling found.
    switch_branch_points : also follow both branches born at each branch point found.
    settle_periods : forward periods from each seed before Newton (for a rough point).
    backend : where the switched-onto branches run, one task each (serial by default); the
        seeds' branches run here, one after the other, as each must know the ones before it.
    """
    index = system.param_index(param)
    p = system.param_vector(params)
    if x0 is not None:
        seeds = [Seed((float(x0[0]), float(x0[1])), int(period), "given point")]
    elif seeds is None:
        seeds = attractor_seeds(system, p)
    branches: list[Branch] = []
    for seed in seeds:
        o = find_orbit(system, p, seed.x, period=seed.period, settings=shooting, settle_periods=settle_periods)
        if any(on_branch(system, b, o, index) for b in branches):
            if progress:
                progress(f"seed {seed.source} at ({seed.x[0]:.4g}, {seed.x[1]:.4g}) lies on a branch found before")
            continue
        if progress:
            progress(f"branch {len(branches)}: period-{o.period} orbit from {seed.source}, "
                     f"multipliers {np.round(o.multipliers, 4)}")
        branches.append(continue_orbit(system, param, o, bounds, settings=settings, progress=progress))
    kinds = {"period doubling": (1,)} if switch_doublings else {}
    if switch_branch_points:
        kinds["branch point"] = (1, -1)
    todo = [(bif, d) for b in branches for bif in b.bifurcations if bif.kind in kinds for d in kinds[bif.kind]]
    if progress:
        for k, (bif, d) in enumerate(todo):
            what = (f"period-{2 * bif.orbit.period}" if bif.kind == "period doubling"
                    else f"direction {d:+d}")
            progress(f"branch {len(branches) + k}: {what} from the {bif.kind} at {param} = {bif.value:.8g}")
    if todo:
        ref = system_ref(system)
        branches += map_tasks(_switch_task, [(ref, param, bif, bounds, settings, d) for bif, d in todo],
                              backend=backend or Backend("serial"))
    return branches


def _switch_task(ref: str, param: str, bif: Any, bounds: tuple[float, float], settings: ContinuationSettings,
                 direction: int) -> Branch:
    system = resolve_system(ref)
    if bif.kind == "period doubling":
        return switch_period_doubling(system, param, bif, bounds, settings=settings)
    return switch_branch_point(system, param, bif, bounds, settings=settings, directions=(direction,))[0]


def _curve_task(ref: str, param: str, other: str, mu0: float, ends: tuple[float, float], n: int, bif: Any
                ) -> tuple[PointCurve | None, list[str]]:
    system = resolve_system(ref)
    side = "max" if bif.detail.startswith("max") else "min"
    kw = dict(side=side, switching=float(bif.detail.split("= ")[1]) if bif.detail else None)
    try:
        start = locate_point(system, param, bif.orbit, bif.kind, **kw)
    except ShootingError as exc:
        return None, [str(exc)]
    halves = [point_curve(system, param, other, np.linspace(mu0, end, max(n // 2, 2)), start, **kw) for end in ends]
    c = halves[1]
    c.other_values = np.concatenate([halves[0].other_values[::-1], c.other_values[1:]])
    c.values = np.concatenate([halves[0].values[::-1], c.values[1:]])
    c.points = halves[0].points[::-1] + c.points[1:]
    return c, [h.stop for h in halves if h.stop]


def two_parameter_curves(system: Any, branches: Sequence[Branch], other: str, bounds: tuple[float, float], *,
                         n: int = 100, kinds: Sequence[str] = ("fold", "grazing"), backend: Any = None
                         ) -> tuple[list[PointCurve], list[str]]:
    """Every bifurcation of ``kinds`` on ``branches`` followed over ``other`` in ``bounds`` (about n values,
    from the branches' own value of ``other`` both ways), each curve a task on ``backend`` (serial
    by default).  Returns the curves (``label`` says which point each starts from) and the reasons
    a curve stopped short or could not start."""
    if not branches:
        return [], []
    param = branches[0].param_name
    mu0 = float(branches[0].orbits[0].params[system.param_names.index(other)])
    ref = system_ref(system)
    todo = [(k, bif) for k, b in enumerate(branches) for bif in b.bifurcations if bif.kind in kinds]
    results = map_tasks(_curve_task, [(ref, param, other, mu0, tuple(bounds), int(n), bif) for _, bif in todo],
                        backend=backend or Backend("serial"))
    curves, notes = [], []
    for (k, bif), (c, why) in zip(todo, results):
        label = f"(branch {k}, {bif.value:.4f} at {other} = {mu0:g}) {bif.detail}".rstrip()
        notes += [f"{bif.kind} curve {label}: {w}" for w in why]
        if c is not None:
            c.label = label
            c.detail = bif.detail
            curves.append(c)
    return curves, notes


def branch_table(branches: Sequence[Branch]) -> list[dict]:
    """All points of all branches, one row each, with the branch's index first."""
    return [{"branch": k, **row} for k, b in enumerate(branches) for row in b.rows()]


def bifurcation_table(branches: Sequence[Branch]) -> list[dict]:
    """The located bifurcations of all branches, one row each."""
    out = []
    for k, b in enumerate(branches):
        for bif in b.bifurcations:
            m = bif.orbit.multipliers
            out.append({"branch": k, "kind": bif.kind, b.param_name: bif.value, "detail": bif.detail,
                        "period": bif.orbit.period, "x1": bif.orbit.x[0], "x2": bif.orbit.x[1],
                        "mu1_re": m[0].real, "mu1_im": m[0].imag, "mu2_re": m[1].real, "mu2_im": m[1].imag})
    return out


def save_branches(branches: Sequence[Branch], folder: str | Path, stem: str = "orbits") -> list[Path]:
    """``{stem}.csv`` (branch table), ``{stem}_bifurcations.csv``, ``{stem}.npz`` and ``{stem}.json``."""
    folder = Path(folder)
    rows, bifs = branch_table(branches), bifurcation_table(branches)
    paths = []
    for name, table in ((f"{stem}.csv", rows), (f"{stem}_bifurcations.csv", bifs)):
        paths.append(write_rows(folder / name, table, empty=("branch",)))
    arrays = {}
    for k, b in enumerate(branches):
        arrays[f"b{k}_values"] = b.values
        arrays[f"b{k}_points"] = b.column("x")
        arrays[f"b{k}_multipliers"] = b.column("multipliers")
        arrays[f"b{k}_stable"] = b.stable
        for c in ("x1_min", "x1_max", "x1_rms"):
            arrays[f"b{k}_{c}"] = b.column(c)
    np.savez(folder / f"{stem}.npz", **arrays)
    paths.append(folder / f"{stem}.npz")
    summary = {"branches": [{"period": b.period, "param": b.param_name, "points": len(b.orbits),
                             "start": b.start, "stops": {str(d): s for d, s in b.stops.items()},
                             "newton_iterations": b.newton_iterations} for b in branches],
               "bifurcations": bifs, "points": rows}
    with open(folder / f"{stem}.json", "w") as fh:
        json.dump(summary, fh, indent=1, default=float)
    paths.append(folder / f"{stem}.json")
    return paths
