"""The objects of the attractor search: the box of initial conditions, the search settings, an
attractor of the stroboscopic map, and basin fractions with their sampling errors."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from gear_sim.analysis.classify import MotionClass
from gear_sim.params import ParameterError, check_int

#: label of an initial condition whose trajectory diverged
DIVERGED = -1
#: label of an initial condition not identified within max_periods
UNRESOLVED = -2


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
            check_int(name, getattr(self, name), low)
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


def default_grid_box(ic_box: Box) -> Box:
    """The recurrence grid's default box: the initial-condition box scaled by 3 about its centre."""
    return replace(ic_box.scaled(3.0), name="grid box")
