"""Two-parameter maps: per cell the motion class, the maximal Lyapunov exponent and the number of
coexisting attractors (docs/dynamics.md, "Two-parameter maps").

The map is cut into tiles, one task each (:mod:`gear_sim.execution`), each needing only its own
parameter values.  This process writes every finished tile to ``<folder>/tiles/`` (atomically) and
into the map's ``.npy`` arrays, memory-mapped one tile at a time, so nothing it holds grows with the
map; a map run again in the same folder reuses its tiles (resume).

Files in the folder: ``map.json`` (specification, motion labels, timings), ``motion.npy``
(index into the labels, int16), ``period.npy`` (int16), ``max_exponent.npy`` (float64),
``attractors.npy`` (int16), ``map.npz`` (all of them and the parameter values), ``map.csv``
and ``map.png``.
"""
from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.attractors import Box, SearchSettings, count_distinct, run_identification
from gear_sim.analysis.catalog import resolve_system, system_ref
from gear_sim.analysis.classify import (APERIODIC, CHAOTIC, PERIODIC, QUASI_PERIODIC, UNRESOLVED,
                                        classify_motion)
from gear_sim.analysis.orbit import SweepSettings
from gear_sim.analysis.table import Column, write_blocks
from gear_sim.analysis.sweep import run_sweep
from gear_sim.execution import Backend, as_backend, iter_results
from gear_sim.params import ParameterError, check_int

#: the arrays of a map: name -> dtype
FIELDS = {"motion": np.int16, "period": np.int16, "max_exponent": np.float64, "attractors": np.int16}
#: the order of motion kinds in the legend
KIND_ORDER = (PERIODIC, QUASI_PERIODIC, CHAOTIC, UNRESOLVED, APERIODIC)
DEFAULT_TILE = 16


class MapFolderError(ParameterError):
    """The output folder holds another map (or cannot be used)."""


@dataclass(frozen=True)
class MapSettings:
    """How every cell is computed.

    sweep : steps per period, transient, recorded periods and Lyapunov periods (n_lyap > 0).
    n_ics : initial conditions for counting coexisting attractors (0: not counted).
    box : where those come from; seed : their seed.
    search : the attractor search's settings (its steps_per_period is the sweep's).
    tile : cells per tile side.
    """

    sweep: SweepSettings = SweepSettings(400, 300, 100, 300)
    n_ics: int = 4
    box: Box = Box((-3.0, -3.0), (3.0, 3.0))
    seed: int = 0
    search: SearchSettings = SearchSettings(n_lyap=0)
    tile: int = DEFAULT_TILE

    def __post_init__(self) -> None:
        if not self.sweep.n_lyap:
            raise ParameterError("a map needs the Lyapunov exponent: sweep.n_lyap must be > 0")
        check_int("n_ics", self.n_ics, 0)
        check_int("tile", self.tile, 1)
        if self.search.steps_per_period != self.sweep.steps_per_period:
            object.__setattr__(self, "search", replace(self.search, steps_per_period=self.sweep.steps_per_period))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["box"] = dict(lo=list(self.box.lo), hi=list(self.box.hi))
        d["search"] = {k: v for k, v in asdict(self.search).items() if k != "grid_box"}
        g = self.search.grid_box
        d["search"]["grid_box"] = None if g is None else dict(lo=list(g.lo), hi=list(g.hi))
        return d


@dataclass(frozen=True)
class Tile:
    """Cells [r0, r1) x [c0, c1) of the map: rows are p2 values, columns p1 values."""

    index: int
    r0: int
    r1: int
    c0: int
    c1: int


def tiles_of(n1: int, n2: int, size: int) -> list[Tile]:
    out = []
    for r0 in range(0, n2, size):
        for c0 in range(0, n1, size):
            out.append(Tile(len(out), r0, min(r0 + size, n2), c0, min(c0 + size, n1)))
    return out


def compute_tile(ref: str, base: np.ndarray, i1: int, i2: int, v1: np.ndarray, v2: np.ndarray,
                 settings: MapSettings) -> dict[str, Any]:
    """One tile (the task): cells for p2 = v2[r] (rows) x p1 = v1[c] (columns).

    Returns the fields of :data:`FIELDS` but with ``labels`` (the tile's motion labels) as the
    motion's vocabulary, and the RK4 steps taken.
    """
    system = resolve_system(ref)
    n2, n1 = len(v2), len(v1)
    P = np.tile(base, (n1 * n2, 1))
    P[:, i1] = np.tile(v1, n2)
    P[:, i2] = np.repeat(v2, n1)
    s = settings.sweep
    X0 = np.tile(np.asarray(system.default_x0, dtype=np.float64), (len(P), 1))
    pts, ext, exps = run_sweep(system, "poincare_lyapunov", P, X0, (s.steps_per_period, s.n_transient, s.n_record,
                                                                     s.n_lyap), backend=Backend("serial"))
    steps = len(P) * s.steps_per_period * (s.n_transient + s.n_lyap)
    codes: dict[str, int] = {}  # motion label -> its index in this tile
    motion = np.empty(len(P), np.int16)
    period = np.empty(len(P), np.int16)
    for k in range(len(P)):
        m = classify_motion(pts[k], exps[k], ext[k], system.regime)
        motion[k] = codes.setdefault(m.label, len(codes))
        period[k] = m.period
    natt = np.full(len(P), -1, np.int16)
    if settings.n_ics:
        ics = settings.box.sample(settings.n_ics, settings.seed)
        n = settings.n_ics
        gbox = settings.search.grid_box or settings.box.scaled(3.0)
        v = run_identification(system, np.repeat(P, n, axis=0), np.tile(ics, (len(P), 1)), settings.search, gbox,
                               backend=Backend("serial"))
        steps += int(v[3].sum()) * s.steps_per_period
        for k in range(len(P)):
            natt[k] = count_distinct(tuple(a[k * n:(k + 1) * n] for a in v), settings.search)
    return dict(labels=list(codes), motion=motion.reshape(n2, n1), period=period.reshape(n2, n1),
                max_exponent=exps[:, 0].reshape(n2, n1).copy(), attractors=natt.reshape(n2, n1), steps=steps)


def warm_up(ref: str, base: np.ndarray, i1: int, i2: int, settings: MapSettings) -> None:
    """Load the compiled kernels a tile calls (numba loads cached machine code at the first call) by
    computing one tiny cell with the same argument types."""
    tiny = replace(settings, sweep=SweepSettings(4, 0, 1, 1), n_ics=min(settings.n_ics, 1),
                   search=replace(settings.search, steps_per_period=4, max_periods=2))
    compute_tile(ref, base, i1, i2, base[i1:i1 + 1], base[i2:i2 + 1], tiny)


def _forks_workers(backend: Backend | None) -> bool:
    """Whether the tiles run in worker processes forked from this one (the pool, a local Dask cluster)."""
    b = as_backend(backend)
    return (b.kind == "pool" and b.n_workers > 1) or (b.kind == "dask" and b.scheduler == "local")


def _array_property(name: str, what: str) -> property:
    """A read-only attribute that reads the map array ``name`` (shape (n2, n1))."""
    return property(lambda self: self.array(name), doc=f"{what}, shape (n2, n1), memory-mapped")


@dataclass
class ParameterMap:
    """A finished map in ``folder``; the arrays are read from its ``.npy`` files (memory-mapped).

    values1 (n1,), values2 (n2,): the two parameters' values; arrays have shape (n2, n1).
    labels : motion labels, index = the ``motion`` array's value.
    """

    folder: Path
    system: str
    names: tuple[str, str]
    values1: np.ndarray
    values2: np.ndarray
    labels: list[str]
    tiles_total: int
    tiles_computed: int
    tiles_reused: int
    rk4_steps: int
    meta: dict[str, Any] = field(default_factory=dict)

    def array(self, name: str) -> np.ndarray:
        if name not in FIELDS:
            raise KeyError(f"no map array {name!r}; known: {list(FIELDS)}")
        return np.load(self.folder / f"{name}.npy", mmap_mode="r")

    motion = _array_property("motion", "index into ``labels`` of each cell's motion")
    max_exponent = _array_property("max_exponent", "maximal Lyapunov exponent")
    attractors = _array_property("attractors", "coexisting attractors found (-1: not counted)")
    period = _array_property("period", "period of the motion in forcing periods (0: not periodic)")


def _digest(spec: dict[str, Any]) -> str:
    return hashlib.sha1(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def _write_atomic_npz(path: Path, **arrays: Any) -> None:
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _tile_path(folder: Path, t: Tile) -> Path:
    return folder / "tiles" / f"tile_{t.index:06d}.npz"


def _load_tile(path: Path) -> dict[str, Any] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
        d["labels"] = json.loads(str(d["labels"]))
        d["steps"] = int(d["steps"])
        return d
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        return None  # a torn or foreign file: computed again


def _label_key(label: str) -> tuple:
    kind = next((k for k in KIND_ORDER if label.startswith(k)), "")
    if label.startswith("period-"):
        kind = PERIODIC
        n = int(label.split(",")[0].split("-")[1])
    else:
        n = 0
    return (KIND_ORDER.index(kind) if kind in KIND_ORDER else len(KIND_ORDER), n, label)


def parameter_map(system: Any, name1: str, values1: Sequence[float], name2: str, values2: Sequence[float], *,
                  folder: str | os.PathLike, base: Mapping[str, float] | Any = None,
                  settings: MapSettings = MapSettings(), backend: Backend | None = None, restart: bool = False,
                  progress: Callable[[int], None] | None = None,
                  on_tile: Callable[[Tile], None] | None = None) -> ParameterMap:
    """Compute (or resume) a two-parameter map into ``folder``.

    Parameters
    ----------
    system : any ForcedSystem (built in, or a module-level variable: tasks find it by reference).
    name1, values1 : the first parameter (columns, x axis) and its values (>= 2, finite).
    name2, values2 : the second parameter (rows, y axis).
    folder : where the tiles, arrays and figures go; a folder holding the same map resumes it.
    restart : throw away tiles of a different map found in ``folder`` instead of refusing.
    backend : where the tiles run (default: the process pool); results do not depend on it.
    progress : called with the number of cells of each finished tile (reused tiles included).
    on_tile : called after each computed tile is written (e.g. to interrupt in tests).
    """
    if name1 == name2:
        raise ParameterError(f"the two parameters must differ, got {name1!r} twice")
    vecs, index = [], []
    for nm, vals in ((name1, values1), (name2, values2)):
        index.append(system.param_index(nm))
        v = np.asarray(vals, dtype=np.float64)
        if v.ndim != 1 or v.size < 2:
            raise ParameterError(f"{nm} needs at least 2 values (a grid of one cell is not a map), got {v.size}")
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"values of {nm} must be finite")
        vecs.append(v)
    v1, v2 = vecs
    i1, i2 = index
    basev = system.param_vector(base)
    for nm, v in ((name1, v1), (name2, v2)):  # the extreme values must be valid parameters
        for a in (v.min(), v.max()):
            system.param_vector(dict(zip(system.param_names, basev)), **{nm: float(a)})
    ref = system_ref(system)
    folder = Path(folder)
    (folder / "tiles").mkdir(parents=True, exist_ok=True)
    spec = dict(system=ref, names=[name1, name2], values1=v1.tolist(), values2=v2.tolist(),
                base=dict(zip(system.param_names, basev.tolist())), settings=settings.to_dict())
    digest = _digest(spec)
    manifest = folder / "map.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text()).get("digest")
        except (OSError, ValueError):
            old = None
        if old != digest:
            if not restart:
                raise MapFolderError(f"{folder} holds a different map (digest {old} != {digest}); use another "
                                     f"folder or restart=True (--restart) to replace it")
            for f in (folder / "tiles").glob("tile_*.npz"):
                f.unlink()
    manifest.write_text(json.dumps(dict(digest=digest, spec=spec, complete=False), indent=1))
    n1, n2 = len(v1), len(v2)
    for nm, dt in FIELDS.items():
        np.lib.format.open_memmap(folder / f"{nm}.npy", mode="w+", dtype=dt, shape=(n2, n1))[:] = -1
    tiles = tiles_of(n1, n2, settings.tile)
    todo, reused, steps = [], 0, 0

    def store(t: Tile, d: dict[str, Any]) -> None:
        for nm in FIELDS:
            if nm == "motion":
                continue
            mm = np.load(folder / f"{nm}.npy", mmap_mode="r+")
            mm[t.r0:t.r1, t.c0:t.c1] = d[nm]
            mm.flush()
            del mm

    for t in tiles:
        d = _load_tile(_tile_path(folder, t))
        if d is not None and d["motion"].shape == (t.r1 - t.r0, t.c1 - t.c0):
            store(t, d)
            reused += 1
            steps += d["steps"]
            if progress:
                progress(d["motion"].size)
        else:
            todo.append(t)
    tasks = [(ref, basev, i1, i2, v1[t.c0:t.c1], v2[t.r0:t.r1], settings) for t in todo]
    if todo and _forks_workers(backend):
        warm_up(ref, basev, i1, i2, settings)  # loaded once here; the forked workers inherit the kernels
    for k, d in iter_results(compute_tile, tasks, backend=backend):
        t = todo[k]
        _write_atomic_npz(_tile_path(folder, t), labels=json.dumps(d["labels"]), steps=d["steps"],
                          **{nm: d[nm] for nm in FIELDS})
        store(t, d)
        steps += d["steps"]
        if progress:
            progress(d["motion"].size)
        if on_tile:
            on_tile(t)
    # motion labels: the union over the tiles, in a fixed order; then the global codes
    labels: set[str] = set()
    for t in tiles:
        labels.update(_load_tile(_tile_path(folder, t))["labels"])
    vocab = sorted(labels, key=_label_key)
    mm = np.load(folder / "motion.npy", mmap_mode="r+")
    for t in tiles:
        d = _load_tile(_tile_path(folder, t))
        lut = np.array([vocab.index(lab) for lab in d["labels"]], dtype=np.int16)
        mm[t.r0:t.r1, t.c0:t.c1] = lut[d["motion"]]
    mm.flush()
    del mm
    meta = dict(digest=digest, spec=spec, complete=True, labels=vocab, tiles=len(tiles),
                tiles_computed=len(todo), tiles_reused=reused, rk4_steps=steps)
    manifest.write_text(json.dumps(meta, indent=1))
    _write_npz(folder, v1, v2)
    return ParameterMap(folder=folder, system=system.name, names=(name1, name2), values1=v1, values2=v2,
                        labels=vocab, tiles_total=len(tiles), tiles_computed=len(todo), tiles_reused=reused,
                        rk4_steps=steps, meta=meta)


def _write_npz(folder: Path, v1: np.ndarray, v2: np.ndarray) -> None:
    """map.npz: the .npy files streamed into one zip (never all in memory) and the values."""
    tmp = folder / f"map.npz.{os.getpid()}.tmp"
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for nm in FIELDS:
            z.write(folder / f"{nm}.npy", arcname=f"{nm}.npy")
        for nm, v in (("values1", v1), ("values2", v2)):
            with z.open(f"{nm}.npy", "w") as fh:
                np.lib.format.write_array(fh, v)
    os.replace(tmp, folder / "map.npz")


def load_map(folder: str | os.PathLike) -> ParameterMap:
    """A finished map from its folder."""
    folder = Path(folder)
    meta = json.loads((folder / "map.json").read_text())
    if not meta.get("complete"):
        raise MapFolderError(f"{folder}: the map is not complete; run it again to resume")
    spec = meta["spec"]
    return ParameterMap(folder=folder, system=spec["system"], names=tuple(spec["names"]),
                        values1=np.array(spec["values1"]), values2=np.array(spec["values2"]), labels=meta["labels"],
                        tiles_total=meta["tiles"], tiles_computed=meta["tiles_computed"],
                        tiles_reused=meta["tiles_reused"], rk4_steps=meta["rk4_steps"], meta=meta)


def map_blocks(m: ParameterMap, rows: int = 256):
    """The map as table blocks of ``rows`` values of p2 each: one row per cell (p1, p2, motion label,
    period, max_exponent, attractors), p1 varying fastest; a block at a time is held in memory."""
    n1 = len(m.values1)
    arrays = {nm: m.array(nm) for nm in FIELDS}
    for r0 in range(0, len(m.values2), rows):
        sl = slice(r0, r0 + rows)
        yield [Column(m.names[0], m.values1, ".10g"), Column(m.names[1], m.values2[sl], ".10g", n1),
               Column("motion", np.asarray(arrays["motion"][sl]).ravel(), labels=m.labels),
               Column("period", np.asarray(arrays["period"][sl]).ravel(), "d"),
               Column("max_exponent", np.asarray(arrays["max_exponent"][sl]).ravel(), ".8g"),
               Column("attractors", np.asarray(arrays["attractors"][sl]).ravel(), "d")]


def write_csv(m: ParameterMap, path: str | os.PathLike, fmt: str = "csv") -> Path:
    """The map's table (:func:`map_blocks`) as ``fmt`` ('csv' or 'parquet') at ``path`` with that suffix."""
    return write_blocks(path, map_blocks(m), fmt)
