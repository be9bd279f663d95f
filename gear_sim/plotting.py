"""Figures (PNG) of the analysis results (matplotlib with the Agg backend: :mod:`gear_sim.figure`)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gear_sim.figure import pyplot, save

BAND_COLOURS = ("#e8f1fb", "#fdf0e0", "#eaf6ea", "#fbe9ea", "#f1ecf8")


def _shade_bands(ax: Any, table: Any) -> None:
    if table is None or not getattr(table, "story", None):
        return
    for b in table.story:
        ax.axvspan(b.start, b.stop, color=BAND_COLOURS[(b.index - 1) % 5], zorder=0, lw=0)
        ax.text(0.5 * (b.start + b.stop), 1.0, f"band {b.index}", transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=8)


def section_image(ax: Any, values: np.ndarray, points: np.ndarray, *, colour: str = "k", alpha: float = 0.8,
                  columns: int = 1300, rows: int = 520) -> Any:
    """Section points (``points``: shape (n, m), m points at each of the n ``values``) drawn as one image:
    a pixel's opacity is that of its points drawn over each other with ``alpha`` each (1 - (1 - alpha)^count),
    so that a million points cost as little as a thousand; one column per value up to ``columns``."""
    from matplotlib.colors import LinearSegmentedColormap

    v = np.asarray(values, dtype=float)
    y = np.asarray(points, dtype=float)
    x = np.broadcast_to(v[:, None], y.shape)
    ok = np.isfinite(y)
    lo, hi = (float(y[ok].min()), float(y[ok].max())) if ok.any() else (0.0, 1.0)
    pad = 0.02 * (hi - lo) if hi > lo else 0.5
    half = 0.5 * (v[-1] - v[0]) / max(len(v) - 1, 1) if len(v) > 1 else 0.5
    xr = (min(v[0], v[-1]) - half, max(v[0], v[-1]) + half)
    yr = (lo - pad, hi + pad)
    count, _, _ = np.histogram2d(y[ok], x[ok], bins=(rows, min(len(v), columns)), range=(yr, xr))
    cmap = LinearSegmentedColormap.from_list("section", [(1, 1, 1, 0), colour])
    image = ax.imshow(1.0 - (1.0 - alpha) ** count, origin="lower", extent=(*xr, *yr), aspect="auto",
                      cmap=cmap, vmin=0.0, vmax=1.0, interpolation="nearest", zorder=1)
    ax.set_xlim(*xr)
    ax.set_ylim(*yr)
    return image


def plot_orbit_diagram(diagram: Any, path: str | Path, *, table: Any = None, coordinate: int = 0,
                       title: str | None = None, with_exponent: bool | None = None) -> Path:
    """Bifurcation diagram (section points against the parameter); λ1 below it if computed."""
    with_exponent = diagram.exponents is not None if with_exponent is None else with_exponent
    rows = 2 if with_exponent else 1
    fig, axes = pyplot().subplots(rows, 1, figsize=(10, 4.2 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    n = diagram.points.shape[0]
    section_image(ax, diagram.values, diagram.points[:, :, coordinate])
    names = {"gear_pair": ("u(nT)", "u'(nT)")}.get(diagram.system, ("x1(nT)", "x2(nT)"))
    ax.set_ylabel(names[coordinate])
    _shade_bands(ax, table)
    if table is not None:
        for e in table.edges:
            if e.event.startswith(("period doubling", "chaos", "period halving")):
                ax.axvline(e.at, color="tab:red", lw=0.5, alpha=0.5)
    ax.set_title(title or f"Bifurcation diagram of {diagram.system} over {diagram.param_name} "
                          f"({n} values, {diagram.settings.n_record} periods after {diagram.settings.n_transient})", pad=16)
    if with_exponent:
        ax2 = axes[1, 0]
        _plot_exponents(ax2, diagram, table)
    axes[-1, 0].set_xlabel(diagram.param_name)
    fig.tight_layout()
    return save(fig, path, dpi=150)


def _plot_exponents(ax: Any, diagram: Any, table: Any) -> None:
    ax.plot(diagram.values, diagram.exponents[:, 0], color="tab:blue", lw=0.9, label="λ1 (maximal)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("maximal Lyapunov exponent λ1")
    _shade_bands(ax, table)
    ax.legend(loc="lower left", fontsize=8)


def plot_lyapunov(diagram: Any, path: str | Path, *, table: Any = None, both: bool = True) -> Path:
    """Lyapunov exponents over the sweep (Fig. 3): λ1, and λ2 with the sum check."""
    fig, ax = pyplot().subplots(figsize=(10, 4.2))
    _plot_exponents(ax, diagram, table)
    if both:
        ax.plot(diagram.values, diagram.exponents[:, 1], color="tab:gray", lw=0.7, alpha=0.7, label="λ2")
        ax.plot(diagram.values, diagram.exponents.sum(axis=1), color="tab:green", lw=0.7, ls="--",
                label="λ1 + λ2")
        ax.legend(loc="lower left", fontsize=8)
    ax.set_xlabel(diagram.param_name)
    ax.set_title(f"Lyapunov exponents of {diagram.system} over {diagram.param_name} "
                 f"({diagram.settings.n_lyap} periods)")
    fig.tight_layout()
    return save(fig, path, dpi=150)


def _response_axes(axes: Sequence[Any], r: Any, show_periods: int = 12) -> None:
    N = (len(r.t) - 1) // max(len(r.section), 1)
    last = min(len(r.t), show_periods * N + 1)
    t, x = r.t[-last:], r.x[-last:]
    a0, a1, a2, a3 = axes
    a0.plot(t, x[:, 0], lw=0.8)
    a0.axhline(1.0, color="tab:red", lw=0.5, ls="--")
    a0.axhline(-1.0, color="tab:red", lw=0.5, ls=":")
    a0.set_xlabel("t")
    a0.set_ylabel("u")
    a1.plot(r.x[:, 0], r.x[:, 1], lw=0.3)
    a1.axvline(1.0, color="tab:red", lw=0.5, ls="--")
    a1.set_xlabel("u")
    a1.set_ylabel("u'")
    a2.plot(r.section[:, 0], r.section[:, 1], "o", ms=2.5, color="tab:red")
    a2.set_xlabel("u(nT)")
    a2.set_ylabel("u'(nT)")
    sel = r.order <= 4.0
    a3.plot(r.order[sel], r.amplitude[sel], lw=0.8)
    a3.set_xlabel("frequency / ω")
    a3.set_ylabel("amplitude of u")
    a0.set_title(f"ω = {r.omega:g}: {r.motion.label}, λ1 = {r.exponents[0]:+.4f}", fontsize=9, loc="left")


def plot_response(r: Any, path: str | Path) -> Path:
    """Time history, phase diagram, Poincaré section and spectrum at one ω (Figs. 4-8)."""
    fig, axes = pyplot().subplots(1, 4, figsize=(16, 3.6))
    _response_axes(axes, r)
    fig.tight_layout()
    return save(fig, path, dpi=130)


def plot_responses(responses: Sequence[Any], path: str | Path, *, each: Sequence[str | Path] = (),
                   dpi: int = 110) -> Path:
    """All responses in one figure, one row each (the panels of :func:`plot_response`).

    ``each``: one path per response, where its row is written as well, cut from the same image:
    the figure is drawn once for all the files (a figure per response cost as much again).
    """
    from PIL import Image

    from gear_sim.figure import PNG_COMPRESS_LEVEL

    plt = pyplot()
    fig, axes = plt.subplots(len(responses), 4, figsize=(16, 2.9 * len(responses)), squeeze=False)
    for row, r in zip(axes, responses):
        _response_axes(row, r)
    fig.tight_layout()
    try:
        fig.set_dpi(dpi)
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba())
        height = image.shape[0]
        renderer = fig.canvas.get_renderer()
        bands = []
        for row in axes:
            box = row[0].get_tightbbox(renderer)
            for ax in row[1:]:
                b = ax.get_tightbbox(renderer)
                box = type(box).union([box, b])
            bands.append((max(0, int(height - box.y1) - 4), min(height, int(height - box.y0) + 4)))
    finally:
        plt.close(fig)
    path = Path(path)
    Image.fromarray(image).save(path, format="png", compress_level=PNG_COMPRESS_LEVEL, dpi=(dpi, dpi))
    for target, (top, bottom) in zip(each, bands):
        Image.fromarray(image[top:bottom]).save(target, format="png", compress_level=PNG_COMPRESS_LEVEL,
                                                dpi=(dpi, dpi))
    return path


#: one colour per attractor id (cycled); diverged black, unresolved grey
#: tab10, then tab20's light shades: 20 attractors before a colour repeats
ATTRACTOR_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                     "#bcbd22", "#7f7f7f", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94",
                     "#f7b6d2", "#9edae5", "#dbdb8d", "#393b79")
DIVERGED_COLOUR = "#000000"
UNRESOLVED_COLOUR = "#bbbbbb"


def attractor_colour(k: int) -> str:
    """Colour of attractor id k (>= 0), of the diverged (-1) and of the unresolved (-2)."""
    if k == -1:
        return DIVERGED_COLOUR
    if k < 0:
        return UNRESOLVED_COLOUR
    return ATTRACTOR_COLOURS[k % len(ATTRACTOR_COLOURS)]


def plot_basins(b: Any, path: str | Path) -> Path:
    """Basin image over (x1(0), x2(0)) with each attractor's section points drawn on it; fractions in the legend."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    n = len(b.attractors)
    codes = np.asarray(b.labels) + 2  # -2 -> 0 (unresolved), -1 -> 1 (diverged), k -> k + 2
    cmap = ListedColormap([attractor_colour(-2), attractor_colour(-1)] + [attractor_colour(k) for k in range(n)])
    fig, ax = pyplot().subplots(figsize=(7.5, 6.5))
    ext = (b.box.lo[0], b.box.hi[0], b.box.lo[1], b.box.hi[1])
    ax.imshow(codes, origin="lower", extent=ext, aspect="auto", cmap=cmap, vmin=-0.5, vmax=n + 1.5,
              interpolation="nearest")
    handles = []
    for a in b.attractors:
        ax.plot(a.points[:, 0], a.points[:, 1], "o" if a.periodic else ".", ms=7 if a.periodic else 1.5,
                mfc=attractor_colour(a.id), mec="k", mew=1.0 if a.periodic else 0.0)
        f, se = b.fractions.fraction[a.id], b.fractions.stderr[a.id]
        handles.append(Patch(color=attractor_colour(a.id), label=f"{a.id}: {a.label} ({100 * f:.1f} ± {100 * se:.1f} %)"))
    if b.fractions.diverged:
        handles.append(Patch(color=attractor_colour(-1), label=f"diverged ({100 * b.fractions.diverged:.1f} %)"))
    if b.fractions.unresolved:
        handles.append(Patch(color=attractor_colour(-2), label=f"unresolved ({100 * b.fractions.unresolved:.1f} %)"))
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel(f"{b.state_names[0]}(0)")
    ax.set_ylabel(f"{b.state_names[1]}(0)")
    pars = ", ".join(f"{k}={v:g}" for k, v in zip(b.param_names, b.params))
    ax.set_title(f"Basins of attraction of {b.system} ({pars})", fontsize=9)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=2)
    fig.tight_layout()
    return save(fig, path, dpi=130)


def plot_continuation(result: Any, path: str | Path, *, coordinate: int = 0) -> Path:
    """Per direction: the attractors' section points over the parameter, one colour per attractor id,
    above the basin fractions (stacked, with ±1 standard error bars)."""
    dirs = list(result.runs)
    n_br = max((len(result.runs[d].branches) for d in dirs), default=1)
    legend_rows = -(-n_br // 2)
    fig, axes = pyplot().subplots(2, len(dirs), figsize=(8 * len(dirs), 7.5 + 0.16 * legend_rows), sharex=True,
                             squeeze=False, gridspec_kw=dict(height_ratios=(3, 2)), layout="constrained")
    v = result.values
    for col, d in enumerate(dirs):
        c = result.runs[d]
        top, bottom = axes[0, col], axes[1, col]
        base = np.zeros(len(v))
        for b in c.branches:
            colour = attractor_colour(b.id)
            xs, ys = [], []
            for i, a in b.members.items():
                pts = a.points[:, coordinate] if a.periodic else a.points[-200:, coordinate]
                xs.append(np.full(len(pts), v[i]))
                ys.append(pts)
            if xs:
                labels = b.labels()
                text = labels[0] if len(labels) == 1 else f"{labels[0]} -> {labels[-1]}" + (
                    f" ({len(labels) - 2} more)" if len(labels) > 2 else "")
                top.scatter(np.concatenate(xs), np.concatenate(ys), s=2, color=colour, lw=0,
                            label=f"#{b.id}: {text}")
            f = np.nan_to_num(b.fraction)
            bottom.fill_between(v, base, base + f, color=colour, alpha=0.8, step="mid", lw=0)
            base = base + f
        top.set_title(f"{result.system}: attractors sweeping {result.param_name} {d} "
                      f"({result.n_ics} fresh initial conditions per value)", fontsize=9)
        top.set_ylabel(("x1", "x2")[coordinate] + "(nT)")
        bottom.set_ylim(0, 1)
        bottom.set_ylabel("basin fraction")
        bottom.set_xlabel(result.param_name)
        # below the panels, so that it hides no attractor
        handles, names = top.get_legend_handles_labels()
        if handles:
            bottom.legend(handles, names, fontsize=6, markerscale=4, ncol=2, loc="upper center",
                          bbox_to_anchor=(0.5, -0.18), frameon=False)
    return save(fig, path, dpi=130)


def _motion_colour(label: str, k: int) -> str:
    if label.startswith("chaotic"):
        return ("#d62728", "#ff9896", "#8b0000")[k % 3]
    if label.startswith("quasi"):
        return ("#9467bd", "#c5b0d5")[k % 2]
    if label.startswith(("unresolved", "aperiodic")):
        return ("#7f7f7f", "#c7c7c7")[k % 2]
    from matplotlib.colors import to_hex

    cmap = pyplot().get_cmap("tab20")
    periodic = [i for i in range(20) if i not in (6, 7, 8, 9, 14, 15)]  # reds, purples, greys: the aperiodic
    return to_hex(cmap(periodic[k % len(periodic)]))


def plot_parameter_map(m: Any, path: str | Path, max_pixels: int = 512) -> Path:
    """Motion class (legend), maximal Lyapunov exponent and number of coexisting attractors over
    the two parameters; arrays are read with a stride so that at most max_pixels per axis are drawn."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    n2, n1 = len(m.values2), len(m.values1)
    s1, s2 = max(1, -(-n1 // max_pixels)), max(1, -(-n2 // max_pixels))
    motion = np.array(m.motion[::s2, ::s1])
    lam = np.array(m.max_exponent[::s2, ::s1])
    att = np.array(m.attractors[::s2, ::s1])
    ext = (m.values1[0], m.values1[-1], m.values2[0], m.values2[-1])
    fig, axes = pyplot().subplots(1, 3, figsize=(19, 6.2))
    colours = [_motion_colour(lab, k) for k, lab in enumerate(m.labels)]
    axes[0].imshow(motion, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                   cmap=ListedColormap(colours or ["#ffffff"]), vmin=-0.5, vmax=max(len(colours), 1) - 0.5)
    axes[0].set_title("motion class", fontsize=10)
    present = sorted(set(np.unique(motion).tolist()) - {-1})
    axes[0].legend(handles=[Patch(color=colours[k], label=m.labels[k]) for k in present], fontsize=6,
                   loc="upper left", bbox_to_anchor=(0.0, -0.1), ncol=2)
    vmax = max(float(np.nanmax(np.abs(lam))) if lam.size else 0.1, 1e-3)
    im = axes[1].imshow(lam, origin="lower", extent=ext, aspect="auto", interpolation="nearest", cmap="coolwarm",
                        vmin=-vmax, vmax=vmax)
    fig.colorbar(im, ax=axes[1], label="maximal Lyapunov exponent λ1")
    axes[1].set_title("maximal Lyapunov exponent", fontsize=10)
    top = max(int(att.max()) if att.size else 1, 1)
    im = axes[2].imshow(att, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                        cmap=pyplot().get_cmap("viridis", top + 1), vmin=-0.5, vmax=top + 0.5)
    fig.colorbar(im, ax=axes[2], label="coexisting attractors", ticks=range(top + 1))
    axes[2].set_title("number of coexisting attractors (from a few initial conditions)", fontsize=10)
    for ax in axes:
        ax.set_xlabel(m.names[0])
        ax.set_ylabel(m.names[1])
    fig.suptitle(f"{m.system}: {n1} x {n2} map over ({m.names[0]}, {m.names[1]})", fontsize=11)
    fig.tight_layout()
    return save(fig, path, dpi=120)
