"""Maps of closed-loop metrics over any two design settings (gains, plant, disturbances), no ROS.

:func:`gain_map` evaluates every cell of an (x, y) grid of two :data:`gear_adrc.design.SETTINGS`
with the batched closed loop (:func:`gear_adrc.design.evaluate`): per cell the peak-to-peak
reduction against the uncontrolled plant, time in mesh, separations, control effort, estimation
errors and the stability flag (neither diverged nor left the mesh).  Cells whose settings make no
valid controller (e.g. an unstable observer) are marked invalid with the reason.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from gear_adrc.design import Problem, SettingError, evaluate, setting, try_points
from gear_sim.analysis.table import Column, write_table

#: the metrics a map holds, (name, label)
MAP_METRICS: tuple[tuple[str, str], ...] = (
    ("ptp_reduction", "peak-to-peak reduction of u"),
    ("mesh_fraction", "time in mesh (u > 1)"),
    ("separations", "tooth separations"),
    ("v_rms", "control effort v RMS"),
    ("err_max_1", "max |z1 - x1|"),
    ("err_max_2", "max |z2 - x2|"),
    ("err_max_3", "max |z3 - x3|"),
    ("err_rms_3", "RMS z3 - x3"),
    ("u_ptp", "peak-to-peak of u"),
)
#: the map metrics that are fractions, shown in percent (as the command line prints them)
PERCENT_METRICS = frozenset({"ptp_reduction", "mesh_fraction"})


@dataclass
class GainMap:
    """Metrics on a grid: ``metrics[name]`` and ``stable``/``valid`` have shape (len(y), len(x)).

    stable : valid, not diverged and in mesh throughout the window.
    valid : the cell's settings made a valid controller and plant; ``reasons`` says why not.
    """

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    metrics: dict[str, np.ndarray]
    stable: np.ndarray
    valid: np.ndarray
    diverged: np.ndarray
    reasons: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, x=self.x, y=self.y, stable=self.stable, valid=self.valid, diverged=self.diverged,
                            **self.metrics, x_name=np.array(self.x_name), y_name=np.array(self.y_name),
                            meta=np.array(json.dumps(self.meta, default=str)))
        return path

    def save_csv(self, path: str | Path) -> Path:
        """One row per cell: x, y, the metrics, stable, valid, reason."""
        flat = lambda a: np.asarray(a, float).ravel().tolist()  # noqa: E731  (row-major: x fastest)
        return write_table(path, [Column(self.x_name, flat(self.x)),
                                  Column(self.y_name, flat(self.y), every=len(self.x)),
                                  *(Column(n, flat(m)) for n, m in self.metrics.items()),
                                  Column("stable", np.asarray(self.stable, np.int64).ravel(), "d"),
                                  Column("valid", np.asarray(self.valid, np.int64).ravel(), "d"),
                                  Column("reason", list(self.reasons))])


def axis_values(name: str, start: float, stop: float, count: int, log: bool = False, label: str = "") -> np.ndarray:
    """``count`` values from start to stop (geometric with ``log``), each checked against the setting's bound."""
    s = setting(name, label or None)
    who = f"{label} {name}".strip()
    if int(count) != count or count < 1:
        raise SettingError(f"{who}: the range needs a count >= 1, got {count}")
    if count > 1 and not start < stop:
        raise SettingError(f"{who}: empty range {start:g} .. {stop:g} (start must be < stop)")
    s.check(start, who)
    s.check(stop, who)
    if log:
        if not start > 0:
            raise SettingError(f"{who}: a log axis needs start > 0, got {start:g}")
        vals = np.geomspace(start, stop, int(count))
    else:
        vals = np.linspace(start, stop, int(count))
    if s.integer:
        vals = np.unique(np.round(vals))
    return vals


def gain_map(problem: Problem, x_name: str, x: Sequence[float], y_name: str, y: Sequence[float], *,
             progress: Callable[[int], None] | None = None) -> GainMap:
    """Evaluate the grid ``x`` (columns) by ``y`` (rows) of two settings around the problem's base point."""
    base = problem.base
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    values = [{x_name: xv, y_name: yv} for yv in y for xv in x]
    pts, why = try_points(base, values)
    ok = [i for i, p in enumerate(pts) if p is not None]
    shape = (len(y), len(x))
    metrics = {n: np.full(len(values), np.nan) for n, _ in MAP_METRICS}
    stable = np.zeros(len(values), dtype=bool)
    diverged = np.zeros(len(values), dtype=bool)
    if ok:
        ev = evaluate(problem, [pts[i] for i in ok], progress=progress)
        for n, _ in MAP_METRICS:
            metrics[n][ok] = ev.metric(n)
        stable[ok] = ev.result.stable
        diverged[ok] = ev.result.diverged
    valid = np.array([p is not None for p in pts])
    meta = dict(x=x_name, y=y_name, duration=problem.duration, settle_time=problem.settle_time,
                control_on_time=problem.control_on_time,
                base=dict(plant=base.plant.to_dict(), controller=base.config.to_dict(), noise_std=base.noise_std,
                          noise_seed=base.noise_seed, delay=base.delay, actuator_limit=base.actuator_limit))
    return GainMap(x_name, x, y_name, y, {n: m.reshape(shape) for n, m in metrics.items()}, stable.reshape(shape),
                   valid.reshape(shape), diverged.reshape(shape), why, meta)


__all__ = ["GainMap", "MAP_METRICS", "PERCENT_METRICS", "axis_values", "gain_map"]
