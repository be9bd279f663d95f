"""Basins of attraction on a grid of initial conditions (u0, u0'), as Attractors.jl's ``basins_of_attraction``.

A pilot run on an evenly spread subset of the grid finds the attractors first;
the whole grid then runs with them known, so that most trajectories stop as
soon as they have stayed next to one of them for a few periods (early
stopping).  Trajectories that find something new are grouped as usual.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gear_sim.analysis.attractors import (Attractor, Box, Fractions, SearchSettings, basin_fractions,
                                          default_grid_box, find_attractors, identify)
from gear_sim.analysis.table import Column, write_table
from gear_sim.execution import Backend
from gear_sim.params import ParameterError

#: initial conditions of the pilot run (an evenly spread subset of the grid)
DEFAULT_PILOT = 256


@dataclass
class Basins:
    """A basin image.

    x1, x2 : cell-centre coordinates of the grid, shapes (n1,), (n2,).
    labels : attractor index of each initial condition (or DIVERGED / UNRESOLVED), shape (n2, n1):
        row i2 is x2 = x2[i2] (an image with the origin at the lower left).
    periods_used : periods iterated per initial condition, shape (n2, n1).
    attractors : the attractors (index = label), with points to draw.
    fractions : basin fractions with binomial standard errors.
    """

    system: str
    params: np.ndarray
    param_names: tuple[str, ...]
    box: Box
    x1: np.ndarray
    x2: np.ndarray
    labels: np.ndarray
    periods_used: np.ndarray
    attractors: list[Attractor]
    fractions: Fractions
    settings: SearchSettings
    state_names: tuple[str, str] = ("x1", "x2")

    @property
    def rk4_steps(self) -> int:
        return int(self.periods_used.sum()) * self.settings.steps_per_period

    def describe(self) -> dict[str, Any]:
        return dict(system=self.system, params=dict(zip(self.param_names, map(float, self.params))),
                    box=dict(lo=list(self.box.lo), hi=list(self.box.hi)), shape=[len(self.x1), len(self.x2)],
                    settings={k: v for k, v in asdict(self.settings).items() if k != "grid_box"},
                    attractors=[attractor_row(a, self.fractions) for a in self.attractors],
                    diverged=self.fractions.diverged, unresolved=self.fractions.unresolved,
                    rk4_steps=self.rk4_steps)

    def save_npz(self, path: str | Path) -> Path:
        pts = [a.points for a in self.attractors]
        np.savez_compressed(path, x1=self.x1, x2=self.x2, labels=self.labels, periods_used=self.periods_used,
                            params=self.params, fraction=self.fractions.fraction, stderr=self.fractions.stderr,
                            attractor_points=np.vstack(pts) if pts else np.zeros((0, 2)),
                            attractor_index=np.concatenate([np.full(len(p), k) for k, p in enumerate(pts)])
                            if pts else np.zeros(0, np.int64), meta=json.dumps(self.describe()))
        return Path(path)

    def table(self) -> list[Column]:
        """One row per initial condition: x1, x2 (x1 varying fastest), label."""
        return [Column(self.state_names[0], self.x1, ".10g"), Column(self.state_names[1], self.x2, ".10g", len(self.x1)),
                Column("label", self.labels.ravel(), "d")]

    def save_csv(self, path: str | Path) -> Path:
        """:meth:`table` as CSV."""
        return write_table(path, self.table())


def attractor_row(a: Attractor, fractions: Fractions | None = None) -> dict[str, Any]:
    """One attractor as a table row (id, motion, period, regime, λ1, fraction ± stderr, a point)."""
    row = dict(id=a.id, label=a.label, kind=a.motion.kind, period=a.period, regime=a.motion.regime,
               max_exponent=a.motion.max_exponent, x1=float(a.points[0, 0]), x2=float(a.points[0, 1]))
    if fractions is not None and a.id < len(fractions.fraction):
        row.update(fraction=float(fractions.fraction[a.id]), stderr=float(fractions.stderr[a.id]))
    return row


def pilot_indices(m: int, n: int) -> np.ndarray:
    """n indices spread evenly over 0..m-1 (all of them if m <= n)."""
    if m <= n:
        return np.arange(m)
    return np.unique(np.linspace(0, m - 1, n).round().astype(np.int64))


def basins_of_attraction(system: Any, params: Mapping[str, float] | Any = None, *, box: Box,
                         shape: tuple[int, int] = (200, 200), settings: SearchSettings = SearchSettings(),
                         pilot: int = DEFAULT_PILOT, early_stopping: bool = True,
                         backend: Backend | None = None,
                         progress: Callable[[int], None] | None = None) -> Basins:
    """Basins of attraction over an n1 x n2 grid of initial conditions in ``box``.

    Parameters
    ----------
    system : any ForcedSystem.
    params : parameter mapping; the system's defaults otherwise.
    box : the initial conditions' box (x1 = u0, x2 = u0').
    shape : (n1, n2) cells along x1 and x2 (each >= 2).
    pilot : initial conditions of the pilot run that finds the attractors first (0: none).
    early_stopping : False turns the pilot and the captures off: every trajectory is iterated
        until its own cycle or set is identified (for comparison).
    backend : where the chunks run; the labels do not depend on it.
    progress : called with the number of initial conditions finished (pilot included).
    """
    if not isinstance(box, Box):
        raise ParameterError(f"box must be a Box, got {type(box).__name__}")
    p = system.param_vector(params)
    g1, g2 = box.grid(shape)
    X = np.column_stack([np.tile(g1, len(g2)), np.repeat(g2, len(g1))])  # row-major over (x2, x1)
    gbox = settings.grid_box or default_grid_box(box)
    known: list[Attractor] = []
    if pilot and early_stopping:
        sel = pilot_indices(len(X), int(pilot))
        _, _, known = identify(system, p, X[sel], settings, gbox, backend=backend, progress=progress)
    verdict, labels, atts = identify(system, p, X, settings, gbox, known, backend=backend, progress=progress)
    return Basins(system=system.name, params=p, param_names=system.param_names, box=box, x1=g1, x2=g2,
                  labels=labels.reshape(len(g2), len(g1)), periods_used=verdict[3].reshape(len(g2), len(g1)),
                  attractors=atts, fractions=basin_fractions(labels, len(atts)), settings=settings,
                  state_names=tuple(system.state_names))


def basins_fractions(system: Any, params: Mapping[str, float] | Any = None, *, box: Box, n: int = 1000,
                     seed: int = 0, settings: SearchSettings = SearchSettings(),
                     backend: Backend | None = None) -> tuple[Fractions, list[Attractor]]:
    """Basin fractions from n seeded random initial conditions in ``box`` (with binomial standard errors)."""
    r = find_attractors(system, params, box.sample(n, seed), box=box, settings=settings, backend=backend)
    return r.fractions(), r.attractors
