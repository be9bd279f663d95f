"""Mesh tables of a physical gear pair: k(θ) in N/m and e(θ) in µm, to the model's dimensionless tables and back.

A gear file (docs/units.md, "Mesh tables in a gear file") names its tables as ``mesh.stiffness_table``
and ``mesh.ste_table`` (paths relative to the gear file); ``--mesh-table``/``--ste-table`` with
``--gear`` replace them.  The value column's header carries the unit: a stiffness table's is
``k_N_per_m`` or ``k_N_per_um``, an STE table's ``e_um``.  The pair holds them in SI (N/m, m):

* the mean mesh stiffness k0 is the table's mean over the cycle (:func:`mean_stiffness`, the mean
  the Fourier and spline forms normalise by), so a stiffness table replaces ``mesh.stiffness`` and
  ``mesh.stiffness_variation``;
* the dimensionless tables are κ(θ) = k(θ)/k0 and e(θ)/b (b the half backlash), :func:`dimensionless`;
  :func:`physical` is the inverse.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gear_sim.mesh.model import MeshModel, mesh_model
from gear_sim.mesh.reading import MeshTable, TableError, read_table
from gear_sim.mesh.series import uniform_samples

#: value column names of a stiffness table with units, and the factor to N/m
STIFFNESS_UNITS = {"k_n_per_m": 1.0, "k_n_per_um": 1e6}
#: the STE column of a physical table (µm) and its factor to m
STE_UNIT = 1e-6
#: the gear file's table keys and the kind of table each holds
TABLE_KEYS = {"mesh.stiffness_table": "stiffness", "mesh.ste_table": "ste"}


def read_physical_table(path: str | Path, kind: str) -> MeshTable:
    """A table with its unit in the header, its values in SI (stiffness N/m, STE m; ``unit`` 'N/m' or 'm').

    TableError naming the file, the header line and the names allowed when the column has no unit."""
    t = read_table(path, kind)
    if kind == "stiffness":
        factor = STIFFNESS_UNITS.get(t.value_name)
        if factor is None:
            raise TableError(f"{t.path}: line {t.header_line}: a gear pair's stiffness table names its unit: "
                             f"the value column must be one of {sorted(STIFFNESS_UNITS)}, got {t.value_name!r}")
        return replace(t, values=t.values * factor, unit="N/m")
    if t.unit != "um":
        raise TableError(f"{t.path}: line {t.header_line}: a gear pair's STE table is in µm: the value column "
                         f"must be 'e_um', got {t.value_name!r}")
    return replace(t, values=t.values * STE_UNIT, unit="m")


def mean_stiffness(table: MeshTable) -> float:
    """k0 [N/m]: the mean over the cycle of the table's uniform samples (those the representations normalise)."""
    return float(np.mean(uniform_samples(table)))


def dimensionless(stiffness: MeshTable | None, ste: MeshTable | None, k0: float, b: float
                  ) -> tuple[MeshTable | None, MeshTable | None]:
    """The model's tables of SI tables: κ = k/k0 (unit '') and e/b (unit 'b'), b the half backlash [m]."""
    k = None if stiffness is None else replace(stiffness, values=stiffness.values / k0, unit="")
    e = None if ste is None else replace(ste, values=ste.values / b, unit="b")
    return k, e


def physical(stiffness: MeshTable | None, ste: MeshTable | None, k0: float, b: float
             ) -> tuple[MeshTable | None, MeshTable | None]:
    """The inverse of :func:`dimensionless`: k = κ k0 [N/m] and e = (e/b) b [m]."""
    k = None if stiffness is None else replace(stiffness, values=stiffness.values * k0, unit="N/m")
    e = None if ste is None else replace(ste, values=ste.values * b, unit="m")
    return k, e


def pair_mesh_model(pair, params, backlash_um: float | None = None, *, harmonics: int | None = None,
                    points: int | None = None) -> MeshModel:
    """The table-driven model of a :class:`~gear_sim.gearpair.GearPair` with tables at ``params`` (its
    dimensionless set at the operating point) and the backlash (default the pair's): :func:`mesh_model` of
    its :func:`dimensionless` tables; a table the pair lacks is the cosine of ``params.k1`` or ``params.fe``."""
    b = float(pair.dte_um(1.0, backlash_um)) * 1e-6
    k, e = dimensionless(pair.stiffness_table, pair.ste_table, pair.stiffness_N_per_m, b)
    return mesh_model(k, e, harmonics=harmonics, points=points, base=params)


def table_paths(mesh: dict, base: Path, source: str = "") -> dict[str, Path]:
    """The gear file's table keys (``mesh`` its parsed section) as paths, relative ones against ``base``
    (the gear file's folder): kind -> path."""
    out = {}
    for key, kind in TABLE_KEYS.items():
        name = key.split(".", 1)[1]
        if name in mesh:
            value = mesh[name]
            if not isinstance(value, (str, Path)):
                raise TableError(f"{source}: {key} must be a file name (a CSV table), got {value!r}")
            out[kind] = base / Path(value)
    return out
