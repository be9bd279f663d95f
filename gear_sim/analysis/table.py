"""One writer for every result table: CSV rendered column by column, or Parquet.

A table is a list of :class:`Column`.  A column holds its *distinct* values once and says how
they repeat down the rows (``every``): row r holds ``values[(r // every) % len(values)]``.  So a
bifurcation diagram's swept value is stored once per value, not once per section point, and
the per-value columns are rendered once.  CSV cells are rendered by compiled kernels
(:mod:`gear_sim.analysis.cells`) with the same characters as Python's formatting; Parquet keeps
the float64 values themselves (no rounding), for large results.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

#: the formats a result can be written in
FORMATS = ("csv", "parquet")


@dataclass(frozen=True)
class Column:
    """One column: its name, distinct values (shape (m,)), how its cells print and repeat.

    fmt : '.<p>g' (floats), 'd' (integers), another format spec of :func:`format`, or 'r' (``str``
        of each value, as :mod:`csv` writes it: floats by their shortest repr, None as an empty cell).
    every : rows per value; row r holds values[(r // every) % m].
    labels : if given, values are integer codes into these strings (a categorical column).
    """

    name: str
    values: Any
    fmt: str = "r"
    every: int = 1
    labels: Sequence[str] | None = None


def _csv_text(v: Any) -> str:
    """A cell as :mod:`csv` (QUOTE_MINIMAL) writes it: ``str`` of the value, None empty."""
    s = "" if v is None else str(v)
    if any(ch in s for ch in ',"\r\n'):
        s = '"' + s.replace('"', '""') + '"'
    return s


def _python_cells(texts: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    raw = [t.encode() for t in texts]
    width = max((len(b) for b in raw), default=1) or 1
    chars = np.zeros((len(raw), width), np.uint8)
    for i, b in enumerate(raw):
        chars[i, :len(b)] = np.frombuffer(b, np.uint8)
    return chars, np.array([len(b) for b in raw], np.int64)


def _render(col: Column) -> tuple[np.ndarray, np.ndarray]:
    # the compiled kernels are imported when a table is rendered: numba costs 0.4 s an import, which a
    # command that only reads its arguments (and builds its Columns' specs) should not pay
    from gear_sim.analysis import cells

    if col.labels is not None:
        chars, lens = _python_cells([_csv_text(k) for k in col.labels])
        codes = np.asarray(col.values, dtype=np.int64)
        return chars[codes], lens[codes]
    if col.fmt.endswith("g") and col.fmt.startswith("."):
        return cells.render_g(np.asarray(col.values, dtype=np.float64), int(col.fmt[1:-1]))
    if col.fmt == "d":
        return cells.render_d(np.asarray(col.values))
    if col.fmt == "r":
        return _python_cells([_csv_text(v) for v in col.values])
    return _python_cells([_csv_text(format(v, col.fmt)) for v in col.values])


def _n_rows(columns: Sequence[Column]) -> int:
    return max((len(c.values) * c.every for c in columns), default=0)


def csv_bytes(columns: Sequence[Column], header: bool = True) -> bytes:
    """The CSV text of a table (with its header line unless told), '\\r\\n' line ends as :mod:`csv` writes."""
    n = _n_rows(columns)
    head = (",".join(_csv_text(c.name) for c in columns) + "\r\n").encode() if header else b""
    if n == 0:
        return head
    rendered = [_render(c) for c in columns]
    counts = np.array([len(ln) for _, ln in rendered], np.int64)
    if np.any(counts == 0):
        raise ValueError(f"columns {[c.name for c, k in zip(columns, counts) if not k]} of a non-empty table have no values")
    width = max(ch.shape[1] for ch, _ in rendered)
    chars = np.concatenate([np.pad(ch, ((0, 0), (0, width - ch.shape[1]))) for ch, _ in rendered])
    lens = np.concatenate([ln for _, ln in rendered])
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    every = np.array([c.every for c in columns], np.int64)
    from gear_sim.analysis import cells

    return head + cells.join_rows(chars, lens, start, every, counts, n).tobytes()


def _arrow(col: Column, n: int) -> Any:
    import pyarrow as pa
    idx = (np.arange(n) // col.every) % max(len(col.values), 1)
    if col.labels is not None:
        return pa.DictionaryArray.from_arrays(np.asarray(col.values, dtype=np.int32)[idx], list(col.labels))
    if col.fmt == "d" or col.fmt.endswith("g"):
        return np.asarray(col.values)[idx]
    values = list(col.values)
    return [values[i] for i in idx]


def write_blocks(path: str | os.PathLike, blocks: Iterable[Sequence[Column]], fmt: str = "csv") -> Path:
    """Write a table given as consecutive blocks of rows (the same columns in each) as ``fmt``
    ('csv' or 'parquet') at ``path`` with that suffix, atomically; returns the path written."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    path = Path(path).with_suffix(f".{fmt}")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if fmt == "csv":
            with open(tmp, "wb") as fh:
                for i, cols in enumerate(blocks):
                    fh.write(csv_bytes(cols, header=i == 0))
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq
            writer = None
            for cols in blocks:
                n = _n_rows(cols)
                t = pa.table({c.name: _arrow(c, n) for c in cols})
                writer = writer or pq.ParquetWriter(tmp, t.schema)
                writer.write_table(t)
            if writer is None:
                pq.write_table(pa.table({}), tmp)
            else:
                writer.close()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_table(path: str | os.PathLike, columns: Sequence[Column], fmt: str = "csv") -> Path:
    """Write one table (:func:`write_blocks` with one block)."""
    return write_blocks(path, [columns], fmt)


def write_rows(path: str | os.PathLike, rows: Sequence[Mapping[str, Any]], fmt: str = "csv",
               empty: Sequence[str] = ("id",)) -> Path:
    """Write a list of dicts (the same keys, in order) as :class:`csv.DictWriter` does; ``empty``:
    the header of a table without rows."""
    names = list(rows[0]) if rows else list(empty)
    return write_table(path, [Column(k, [r[k] for r in rows]) for k in names], fmt)
