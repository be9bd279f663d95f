"""The frequency-response figure of continued branches (PNG, matplotlib Agg).

Top: max x1 over the orbit against the parameter; bottom: the section point x1(nT).
Stable orbits solid, unstable dashed, each located bifurcation marked and labelled,
optionally over a brute-force orbit diagram (:func:`gear_sim.analysis.orbit.orbit_diagram`:
its max x1 over the recorded window on top, its section points below).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gear_sim.figure import pyplot, save

#: marker and short label of each bifurcation kind
MARKERS = {"fold": ("o", "F"), "period doubling": ("s", "PD"), "neimark-sacker": ("D", "NS"), "grazing": ("^", "G"),
           "branch point": ("v", "BP")}
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of equal values of a boolean array, overlapping by one point."""
    edges = np.flatnonzero(np.diff(mask.astype(int))) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges + 1, [len(mask)]])
    return [(int(a), int(min(b, len(mask)))) for a, b in zip(starts, stops)]


def plot_branches(branches: Sequence[Any], path: str | Path, *, diagram: Any = None,
                  state_name: str = "x1", title: str | None = None) -> Path:
    """Draw the branches (and the brute-force ``diagram`` beneath them, if given) to ``path``."""
    fig, axes = pyplot().subplots(2, 1, figsize=(10, 8), sharex=True)
    if diagram is not None:
        axes[0].plot(diagram.values, diagram.extremes[:, 1], ".", ms=1.5, color="0.6", label="forward integration")
        n, m, _ = diagram.points.shape
        axes[1].scatter(np.repeat(diagram.values, m), diagram.points[:, :, 0].ravel(), s=0.3, c="0.6", lw=0,
                        rasterized=True)
    seen = set()
    for k, b in enumerate(branches):
        colour = COLOURS[k % len(COLOURS)]
        v = b.values
        top = b.column("x1_max")
        pts = b.column("x")
        stable = b.stable
        for a, z in _runs(stable):
            ls = "-" if stable[a] else "--"
            lab = f"branch {k} (period {b.period}) {'stable' if stable[a] else 'unstable'}"
            lab = lab if lab not in seen else None
            seen.add(lab)
            axes[0].plot(v[a:z], top[a:z], ls, color=colour, lw=1.4, label=lab)
            axes[1].plot(v[a:z], pts[a:z, 0], ls, color=colour, lw=1.2)
        for bif in b.bifurcations:
            marker, short = MARKERS.get(bif.kind, ("x", bif.kind))
            for ax, y in ((axes[0], bif.orbit.x1_max), (axes[1], bif.orbit.x[0])):
                ax.plot([bif.value], [y], marker, color="k", mfc="none", ms=7)
                ax.annotate(f"{short} {bif.value:.4f}", (bif.value, y), textcoords="offset points", xytext=(4, 4),
                            fontsize=7)
    param = branches[0].param_name if branches else "parameter"
    axes[0].set_ylabel(f"max {state_name}")
    axes[1].set_ylabel(f"{state_name}(nT)")
    axes[1].set_xlabel(param)
    axes[0].legend(fontsize=7, loc="best")
    keys = ", ".join(f"{s} = {k}" for k, (_, s) in MARKERS.items())
    axes[0].set_title(title or f"Periodic orbits over {param} (solid stable, dashed unstable; {keys})", fontsize=9)
    fig.tight_layout()
    return save(fig, path, dpi=150)


def plot_curves(curves: Sequence[Any], path: str | Path, *, param_map: Any = None, title: str | None = None) -> Path:
    """Two-parameter curves of folds / grazing (x: the continued parameter, y: the other), optionally over
    the coexisting-attractor count of a ``gear-sim map`` (:func:`gear_sim.analysis.maps.load_map`)."""
    fig, ax = pyplot().subplots(figsize=(9, 6))
    if param_map is not None and curves:
        names = tuple(param_map.names)
        att = np.asarray(param_map.attractors, dtype=float)
        v1, v2 = param_map.values1, param_map.values2
        if names == (curves[0].other, curves[0].param):
            att, v1, v2 = att.T, v2, v1
        ext = (v1[0], v1[-1], v2[0], v2[-1])
        top = max(int(np.nanmax(att)) if att.size else 1, 1)
        im = ax.imshow(att, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                       cmap=pyplot().get_cmap("Greys", top + 1), vmin=-0.5, vmax=top + 0.5, alpha=0.6)
        fig.colorbar(im, ax=ax, label="coexisting attractors (gear-sim map)", ticks=range(top + 1))
    styles = {"fold": "-", "grazing": ":", "period doubling": "--"}
    for k, c in enumerate(curves):
        ax.plot(c.values, c.other_values, styles.get(c.kind, "-"), color=COLOURS[k % len(COLOURS)], lw=1.6,
                label=f"{c.kind} {getattr(c, 'label', '')}".rstrip())
    if curves:
        ax.set_xlabel(curves[0].param)
        ax.set_ylabel(curves[0].other)
        ax.legend(fontsize=7, loc="best")
    ax.set_title(title or "Fold (solid) and grazing (dotted) curves of the periodic orbits", fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=150)
