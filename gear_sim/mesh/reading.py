"""Reading a mesh table: one mesh cycle of the stiffness k(θ) or the static transmission error e(θ) from CSV.

The format (docs/model.md, "Mesh tables"): lines starting with ``#`` are comments; the first other line
is a header of two names, the phase column and the value column; every further line is one point.

* phase column ``phase`` (fraction of one mesh cycle, 0 <= phase <= 1), ``theta_deg`` (0..360) or
  ``theta_rad`` (0..2π); strictly increasing, within one cycle.  A last row at the end of the cycle
  (phase 1, 360° or 2π) closes it and must repeat the first row's value (the table is periodic).
* value column: for a stiffness table any name (the values are normalised by their mean over the cycle,
  so the unit does not matter; every value must be > 0); for an STE table ``e`` (in units of the
  backlash half-width b, the model's dimensionless e/b) or ``e_um`` (micrometres).

:func:`read_table` returns a :class:`MeshTable` or raises :class:`TableError` naming the file, the line
and the bound.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_sim.params import ParameterError

#: phase column names and the length of one mesh cycle in their unit
PHASE_UNITS = {"phase": 1.0, "theta_deg": 360.0, "theta_rad": 2.0 * math.pi}
#: STE value column names and their unit
STE_UNITS = {"e": "b", "e_um": "um"}
#: fewest points of a table
MIN_POINTS = 8
#: a closing row must repeat the first value within this fraction of the table's range (peak to peak)
PERIODIC_RTOL = 1e-3


class TableError(ParameterError):
    """A mesh table is unreadable or out of bounds; the message names the file, the line and the bound."""


@dataclass(frozen=True)
class MeshTable:
    """One mesh cycle of a tabulated quantity.

    Attributes
    ----------
    path : the file it was read from.
    kind : 'stiffness' or 'ste'.
    phase : shape (n,), fraction of the mesh cycle of each point, 0 <= phase < 1, increasing.
    values : shape (n,), the values at those phases (the closing row, if any, dropped).
    unit : the value column's unit: '' for a stiffness table, 'b' or 'um' for an STE table
        (:mod:`gear_sim.mesh.physical` makes them SI: 'N/m', 'm').
    value_name, header_line : the value column's name (lower case) and the header's line number.
    """

    path: str
    kind: str
    phase: np.ndarray
    values: np.ndarray
    unit: str = ""
    value_name: str = ""
    header_line: int = 0

    @property
    def n_points(self) -> int:
        return int(self.phase.size)


def _rows(path: Path) -> tuple[list[tuple[int, list[str]]], int, list[str]]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise TableError(f"mesh table {str(path)!r}: cannot read it: {exc.strerror}") from None
    header, hline, rows = None, 0, []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header, hline = [c.lower() for c in cells], lineno
        else:
            rows.append((lineno, cells))
    if header is None:
        raise TableError(f"mesh table {str(path)!r}: no header line (phase,value)")
    return rows, hline, header


def read_table(path: str | Path, kind: str) -> MeshTable:
    """Read and check one mesh cycle of ``kind`` 'stiffness' or 'ste' from CSV ``path``.

    Raises :class:`TableError` (naming the file, the line and the bound) when a value is not a finite
    number, a stiffness is <= 0, the phases are not increasing within one cycle, a closing row does
    not repeat the first value (not periodic), or there are fewer than :data:`MIN_POINTS` points.
    """
    if kind not in ("stiffness", "ste"):
        raise ValueError(f"kind must be 'stiffness' or 'ste', got {kind!r}")
    path = Path(path)
    name = str(path)
    rows, hline, header = _rows(path)
    if len(header) != 2:
        raise TableError(f"{name}: line {hline}: the header must name 2 columns (phase,value), got {len(header)}")
    if header[0] not in PHASE_UNITS:
        raise TableError(f"{name}: line {hline}: the phase column must be one of {sorted(PHASE_UNITS)}, "
                         f"got {header[0]!r}")
    unit = ""
    if kind == "ste":
        if header[1] not in STE_UNITS:
            raise TableError(f"{name}: line {hline}: the STE column must be one of {sorted(STE_UNITS)}, "
                             f"got {header[1]!r}")
        unit = STE_UNITS[header[1]]
    cycle = PHASE_UNITS[header[0]]
    lines, phase, values = [], [], []
    for lineno, cells in rows:
        if len(cells) != 2:
            raise TableError(f"{name}: line {lineno}: a row must hold 2 values (phase,value), got {len(cells)}")
        nums = []
        for col, cell in zip(header, cells):
            try:
                v = float(cell)
            except ValueError:
                raise TableError(f"{name}: line {lineno}: {col} must be a number, got {cell!r}") from None
            if not math.isfinite(v):
                raise TableError(f"{name}: line {lineno}: {col} must be finite, got {cell!r}")
            nums.append(v)
        ph = nums[0] / cycle
        if ph < 0.0 or ph > 1.0 + 1e-12:
            raise TableError(f"{name}: line {lineno}: not periodic: {header[0]} must lie within one mesh cycle, "
                             f"0 <= {header[0]} <= {cycle:g}, got {nums[0]:g}")
        if phase and ph <= phase[-1]:
            raise TableError(f"{name}: line {lineno}: {header[0]} must increase, got {nums[0]:g} after "
                             f"{phase[-1] * cycle:g}")
        if kind == "stiffness" and nums[1] <= 0.0:
            raise TableError(f"{name}: line {lineno}: stiffness must be > 0, got {nums[1]:g}")
        lines.append(lineno)
        phase.append(ph)
        values.append(nums[1])
    if phase and phase[-1] >= 1.0 - 1e-12:
        # the closing row: one cycle after the first point (a first point at 0), with its value
        if phase[0] > 1e-12:
            raise TableError(f"{name}: line {lines[-1]}: not periodic: a row at the end of the cycle "
                             f"({header[0]} = {cycle:g}) needs a first row at {header[0]} = 0")
        span = max(values) - min(values)
        tol = PERIODIC_RTOL * (span if span > 0 else max(abs(values[0]), 1.0))
        if abs(values[-1] - values[0]) > tol:
            raise TableError(f"{name}: line {lines[-1]}: not periodic: the value at the end of the cycle must "
                             f"equal the first (line {lines[0]}: {values[0]:g}) within {tol:.3g} "
                             f"({PERIODIC_RTOL:g} of the range), got {values[-1]:g}")
        phase, values = phase[:-1], values[:-1]
    if len(phase) < MIN_POINTS:
        raise TableError(f"{name}: a mesh table needs at least {MIN_POINTS} points over the cycle, "
                         f"got {len(phase)}")
    return MeshTable(path=name, kind=kind, phase=np.array(phase), values=np.array(values), unit=unit,
                     value_name=header[1], header_line=hline)


def write_table(path: str | Path, phase: np.ndarray, values: np.ndarray, value_name: str,
                comment: str = "") -> None:
    """Write a mesh table (phase as a fraction of the cycle) in the format :func:`read_table` reads."""
    lines = [f"# {c}" for c in comment.splitlines()] + [f"phase,{value_name}"]
    lines += [f"{float(a)!r},{float(b)!r}" for a, b in zip(phase, values)]
    Path(path).write_text("\n".join(lines) + "\n")
