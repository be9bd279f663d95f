"""The plant's own record of every sample, written to an ``.npz`` at shutdown (``trajectory_file``; no ROS)."""
from __future__ import annotations

import array
from pathlib import Path
from typing import Union

#: the columns, one value per sample integrated (docs/ros.md, ``trajectory_file``)
COLUMNS = ("t", "y", "x1", "x2", "x3", "v", "answered", "control_age")


class Trajectory:
    """Per sample: t, y, x1, x2, x3 (the truth at t_k), v applied over [t_k, t_k + h), answered (1: the
    control came in time, else 0), control_age (real time: the age of the last valid control at the
    tick, in sample periods; NaN before the first one and in lockstep)."""

    def __init__(self) -> None:
        self._cols = {c: array.array("d") for c in COLUMNS}
        self._append = tuple(self._cols[c].append for c in COLUMNS)

    def __len__(self) -> int:
        return len(self._cols["t"])

    def add(self, t: float, y: float, x1: float, x2: float, x3: float, v: float, answered: bool,
            control_age: float) -> None:
        for app, value in zip(self._append, (t, y, x1, x2, x3, v, 1.0 if answered else 0.0, control_age)):
            app(value)

    def save(self, path: Union[str, Path]) -> None:
        """Write the columns to ``path`` (``numpy.savez``); OSError if it cannot."""
        import numpy as np

        np.savez(path, **{c: np.frombuffer(a, dtype=np.float64) if len(a) else np.zeros(0)
                          for c, a in self._cols.items()})
