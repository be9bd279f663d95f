"""Mesh stiffness and static transmission error from data: tables read from CSV (:mod:`.reading`),
held as a Fourier series or a periodic spline (:mod:`.series`), driving the gear pair's general form
(:mod:`.system`); :func:`mesh_model` puts them together.  docs/model.md, "Mesh tables"."""
from gear_sim.mesh.model import DEFAULT_HARMONICS, MeshModel, mesh_model
from gear_sim.mesh.reading import MIN_POINTS, MeshTable, TableError, read_table, write_table
from gear_sim.mesh.system import fourier_system, spline_system

__all__ = ["DEFAULT_HARMONICS", "MIN_POINTS", "MeshModel", "MeshTable", "TableError", "fourier_system",
           "mesh_model", "read_table", "spline_system", "write_table"]
