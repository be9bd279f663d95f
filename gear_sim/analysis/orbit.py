"""Stroboscopic Poincaré sections and orbit (bifurcation) diagrams of any
:class:`~gear_sim.systems.ForcedSystem`."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.sweep import run_sweep
from gear_sim.analysis.table import Column, write_table
from gear_sim.execution import Backend
from gear_sim.params import ParameterError, check_int


@dataclass(frozen=True)
class SweepSettings:
    """How a steady state is computed.

    steps_per_period : fixed RK4 steps per forcing period T = 2π/ω.
    n_transient : periods discarded before recording.
    n_record : periods whose section points x(nT) are kept.
    n_lyap : periods over which Lyapunov exponents are averaged (after the
        transient; the recorded periods are its last ``n_record``), or 0 for none.
    """

    steps_per_period: int = 400
    n_transient: int = 300
    n_record: int = 100
    n_lyap: int = 0

    def __post_init__(self) -> None:
        for name, low in (("steps_per_period", 4), ("n_transient", 0), ("n_record", 1), ("n_lyap", 0)):
            check_int(name, getattr(self, name), low)
        if self.n_lyap and self.n_lyap < self.n_record:
            raise ParameterError(f"n_lyap must be >= n_record = {self.n_record} (or 0), got {self.n_lyap}")


@dataclass
class OrbitDiagram:
    """Section points over a parameter sweep.

    values : swept parameter values, shape (n,).
    points : section points x(kT), shape (n, n_record, 2).
    extremes : (min x1, max x1, min x2, max x2) over the recorded periods, shape (n, 4).
    exponents : Lyapunov exponents (λ1 >= λ2), shape (n, 2), or None.
    params : full parameter vectors, shape (n, n_params).
    """

    system: str
    param_name: str
    values: np.ndarray
    points: np.ndarray
    extremes: np.ndarray
    params: np.ndarray
    param_names: tuple[str, ...]
    settings: SweepSettings
    exponents: np.ndarray | None = None
    x0: tuple[float, float] = (0.0, 0.0)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def max_exponent(self) -> np.ndarray | None:
        return None if self.exponents is None else self.exponents[:, 0]

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        arrays = dict(values=self.values, points=self.points, extremes=self.extremes, params=self.params,
                      x0=np.asarray(self.x0))
        if self.exponents is not None:
            arrays["exponents"] = self.exponents
        np.savez_compressed(path, **arrays, meta=json.dumps(self.describe()))
        return path

    def describe(self) -> dict[str, Any]:
        return dict(system=self.system, param_name=self.param_name, param_names=list(self.param_names),
                    settings=self.settings.__dict__, x0=list(self.x0), **self.meta)

    def table(self) -> list[Column]:
        """Long format: one row per section point (value, k, x1, x2, x1_min, x1_max[, lambda1, lambda2])."""
        n = self.points.shape[1]
        cols = [Column(self.param_name, self.values, ".10g", n), Column("k", np.arange(n), "d"),
                Column("x1", self.points[:, :, 0].ravel(), ".12g"), Column("x2", self.points[:, :, 1].ravel(), ".12g"),
                Column("x1_min", self.extremes[:, 0], ".12g", n), Column("x1_max", self.extremes[:, 1], ".12g", n)]
        if self.exponents is not None:
            cols += [Column("lambda1", self.exponents[:, 0], ".8g", n), Column("lambda2", self.exponents[:, 1], ".8g", n)]
        return cols

    def save_csv(self, path: str | Path) -> Path:
        """:meth:`table` as CSV."""
        return write_table(path, self.table())

    def exponent_table(self) -> list[Column]:
        """One row per value: (value, lambda1, lambda2, sum)."""
        e = self.exponents
        if e is None:
            raise ValueError("this diagram has no Lyapunov exponents (computed without lyapunov=True)")
        return [Column(self.param_name, self.values, ".10g"), Column("lambda1", e[:, 0], ".8g"),
                Column("lambda2", e[:, 1], ".8g"), Column("sum", e[:, 0] + e[:, 1], ".8g")]


def _x0_rows(system: Any, x0: Sequence[float] | np.ndarray | None, n: int) -> np.ndarray:
    if x0 is None:
        x0 = system.default_x0
    x = np.asarray(x0, dtype=np.float64)
    if x.shape == (2,):
        return np.tile(x, (n, 1))
    if x.shape == (n, 2):
        return x
    raise ParameterError(f"x0 must have shape (2,) or ({n}, 2), got {x.shape}")


def sweep_params(system: Any, P: np.ndarray, *, x0: Sequence[float] | np.ndarray | None = None,
                 settings: SweepSettings = SweepSettings(), workers: int | None = None,
                 backend: Backend | None = None, progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, ...]:
    """Steady states for every parameter row of P: (points, extremes[, exponents])."""
    X0 = _x0_rows(system, x0, P.shape[0])
    s = settings
    if s.n_lyap:
        return run_sweep(system, "poincare_lyapunov", P, X0,
                         (s.steps_per_period, s.n_transient, s.n_record, s.n_lyap),
                         workers=workers, backend=backend, progress=progress)
    return run_sweep(system, "poincare", P, X0, (s.steps_per_period, s.n_transient, s.n_record),
                     workers=workers, backend=backend, progress=progress)


def orbit_diagram(system: Any, param_name: str, values: Sequence[float], *,
                  base: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None,
                  steps_per_period: int = 400, n_transient: int = 300, n_record: int = 100,
                  lyapunov: bool = False, n_lyap: int = 300, workers: int | None = None,
                  backend: Backend | None = None, progress: Callable[[int], None] | None = None) -> OrbitDiagram:
    """Bifurcation (orbit) diagram: section points x(kT) after the transient, over a parameter.

    Parameters
    ----------
    system : any ForcedSystem (e.g. ``gear_sim.model.GEAR_PAIR``).
    param_name : the parameter swept (``"omega"`` for the paper's Fig. 2).
    values : its values, shape (n,).
    base : the other parameters (mapping or GearParams); system defaults otherwise.
    x0 : initial state, shape (2,) or (n, 2); the system's default otherwise.
    lyapunov : also compute the two Lyapunov exponents over ``n_lyap`` periods.
    workers : processes (default: all CPUs); results do not depend on it.
    backend : where to run (:class:`gear_sim.execution.Backend`; default the process pool).
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size == 0:
        raise ParameterError(f"values must be a non-empty 1-D sequence, got shape {values.shape}")
    P = system.param_grid(param_name, values, base)
    settings = SweepSettings(steps_per_period, n_transient, n_record, n_lyap if lyapunov else 0)
    X0 = _x0_rows(system, x0, len(values))
    out = sweep_params(system, P, x0=X0, settings=settings, workers=workers, backend=backend,
                       progress=progress)
    return OrbitDiagram(system=system.name, param_name=param_name, values=values, points=out[0],
                        extremes=out[1], params=P, param_names=system.param_names, settings=settings,
                        exponents=out[2] if lyapunov else None, x0=tuple(map(float, X0[0])))


def poincare_section(system: Any, params: Mapping[str, float] | Any = None, *,
                     x0: Sequence[float] | None = None, steps_per_period: int = 400,
                     n_transient: int = 300, n_record: int = 100) -> np.ndarray:
    """Stroboscopic Poincaré section x(kT), k = n_transient .. n_transient+n_record-1; shape (n_record, 2)."""
    P = system.param_vector(params)[None, :]
    settings = SweepSettings(steps_per_period, n_transient, n_record, 0)
    pts, _ = sweep_params(system, P, x0=x0, settings=settings, workers=1)
    return pts[0]
