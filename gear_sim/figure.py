"""What every PNG figure of the project shares: matplotlib with the Agg backend, imported when the
first figure is made (a verb asked for no figure never imports it), and one way to write a figure.

Writing: zlib level :data:`PNG_COMPRESS_LEVEL` instead of PIL's default 6 (level 1 encodes these
figures in about 60 % of the time for files 1.1-1.2x larger).  Each figure is laid out once, by
``tight_layout`` before :func:`save` (matplotlib's constrained layout took longer on the many-panel
figures, bench/bench_writers.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

#: zlib level of the PNGs (0-9)
PNG_COMPRESS_LEVEL = 1


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend (no display needed), imported on first use."""
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: str | Path, *, dpi: int) -> Path:
    """Write ``fig`` to ``path`` (PNG, ``dpi``), close it and return the path."""
    path = Path(path)
    try:
        fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    finally:
        pyplot().close(fig)
    return path
