"""Figures of the ADRC runs (PNG, matplotlib Agg): Fig. 9 observer, Fig. 10 control effect."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gear_adrc.closed_loop import band_of
from gear_sim.figure import pyplot, save

BAND_NAMES = {1: "period-1 meshing", 2: "single-sided impact", 3: "period doubling", 4: "chaos",
              5: "anti period doubling"}
TRUE_COLOUR = "k"
EST_COLOUR = "tab:orange"
UC_COLOUR = "0.55"
C_COLOUR = "tab:blue"


def _save(fig: Any, path: str | Path, suptitle: str, *, top: float, dpi: int) -> Path:
    """Title the figure, lay it out below the title (``top``: fraction of the height), write it, close it."""
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, top))
    return save(fig, path, dpi=dpi)


def _window(t: np.ndarray, start: float, stop: float) -> np.ndarray:
    return (t >= start - 1e-9) & (t <= stop + 1e-9)


def _backlash_lines(ax: Any, u_min: float = -np.inf) -> None:
    """Mark u = 1 (contact, drive side) and, if the motion gets near it, u = -1 (back side)."""
    ax.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    if u_min < -0.5:
        ax.axhline(-1.0, color="tab:red", lw=0.6, ls=":")


def plot_observer_figure(runs: Sequence[Any], path: str | Path, *, window: float = 40.0,
                         title: str | None = None) -> Path:
    """Fig. 9: the estimates z1, z2, z3 (aligned to the time they estimate) against x1, x2, x3.

    ``runs``: :class:`gear_adrc.closed_loop.ClosedLoopResult` objects, one column each; the
    last ``window`` time units of each run are shown, one row per state, with the maximum
    error over the shown window in each panel.
    """
    n = len(runs)
    fig, axes = pyplot().subplots(3, n, figsize=(3.6 * n, 7.6), squeeze=False, sharex="col")
    names = (("x1 = u", "z1"), ("x2 = u'", "z2"), ("x3 (disturbance)", "z3"))
    for j, r in enumerate(runs):
        t_end = float(r.t[-1])
        w = _window(r.t, t_end - window, t_end)
        est = r.estimates()
        truth = (r.x1, r.x2, r.extended_state())
        for i in range(3):
            ax = axes[i, j]
            ax.plot(r.t[w], truth[i][w], color=TRUE_COLOUR, lw=1.6, label=f"true {names[i][0]}")
            ax.plot(r.t[w], est[i][w], color=EST_COLOUR, lw=0.9, ls="--", label=f"estimate {names[i][1]}")
            err = np.nanmax(np.abs(est[i][w] - truth[i][w]))
            ax.text(0.02, 0.04, f"max |{names[i][1]} - x{i + 1}| = {err:.2g}", transform=ax.transAxes,
                    fontsize=7.5, bbox=dict(facecolor="white", alpha=0.8, lw=0, pad=1.5))
            if i == 0:
                _backlash_lines(ax, float(np.min(r.x1[w])))
                om = r.plant_params.omega
                b = band_of(om)
                state = "controlled" if np.isfinite(r.control_on_time) and r.control_on_time <= t_end - window \
                    else "uncontrolled"
                ax.set_title(f"band {b} ({BAND_NAMES[b]})\nω = {om:g}, {state}", fontsize=9)
            if j == 0:
                ax.set_ylabel(names[i][0])
                if i == 0:
                    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
            if i == 2:
                ax.set_xlabel("t (dimensionless)")
            ax.grid(alpha=0.25, lw=0.5)
    cfg = runs[0].config
    return _save(fig, path, title or (f"Fig. 9 - observer '{cfg.observer}' estimates against the truth "
                                      f"(h = {cfg.h:g}, β = {cfg.gains[0]:g}, {cfg.gains[1]:g}, {cfg.gains[2]:g}; "
                                      f"α = {cfg.alpha1:g}/{cfg.alpha2:g}, δ = {cfg.delta1:g}/{cfg.delta2:g})"),
                 top=0.96, dpi=120)


def plot_control_figure(band_runs: Sequence[Any], path: str | Path, *, window: float = 40.0,
                        title: str | None = None) -> Path:
    """Fig. 10: controlled against uncontrolled response, one row per band.

    ``band_runs``: :class:`gear_adrc.metrics.BandRun` objects.  Columns: the whole run
    (uncontrolled in grey, controlled in blue, the switch-on time marked); the last
    ``window`` time units; the control v over that window.
    """
    n = len(band_runs)
    fig, axes = pyplot().subplots(n, 3, figsize=(15, 2.5 * n + 0.8), squeeze=False,
                             gridspec_kw=dict(width_ratios=(2.2, 1.3, 1.0)))
    for i, br in enumerate(band_runs):
        c, b, m = br.controlled, br.baseline, br.metrics
        a0, a1, a2 = axes[i]
        a0.plot(b.t, b.x1, color=UC_COLOUR, lw=0.5, label="uncontrolled (uc)")
        on = c.control_on_time
        shown = c.t >= on - 1e-9 if np.isfinite(on) else np.zeros_like(c.t, dtype=bool)
        a0.plot(c.t[shown], c.x1[shown], color=C_COLOUR, lw=0.6, label="controlled (c)")
        if np.isfinite(c.control_on_time) and c.control_on_time > 0:
            a0.axvline(c.control_on_time, color="tab:green", lw=1.0, ls="-.")
            a0.text(c.control_on_time, 1.0, " control on", transform=a0.get_xaxis_transform(), color="tab:green",
                    fontsize=7.5, va="top")
        a0.axvspan(m.settle_time, c.t[-1], color="tab:blue", alpha=0.06, lw=0)
        _backlash_lines(a0, float(min(np.min(b.x1), np.min(c.x1))))
        a0.set_ylabel("u")
        a0.set_title(f"band {m.band} ({BAND_NAMES[m.band]}), ω = {br.omega:g}: peak-to-peak "
                     f"{m.baseline_u_ptp:.3g} (uc) -> {m.u_ptp:.3g} (c), {100 * m.ptp_reduction:.1f} % smaller; "
                     f"in mesh {100 * m.baseline_mesh_fraction:.0f} % -> {100 * m.mesh_fraction:.0f} %",
                     fontsize=8.5, loc="left")
        t_end = float(c.t[-1])
        w = _window(c.t, t_end - window, t_end)
        a1.plot(b.t[w], b.x1[w], color=UC_COLOUR, lw=1.0)
        a1.plot(c.t[w], c.x1[w], color=C_COLOUR, lw=1.2)
        _backlash_lines(a1, float(np.min(b.x1[w])))
        a1.set_title(f"last {window:g} time units: u_c in [{m.u_min:.3f}, {m.u_max:.3f}]", fontsize=8.5)
        a2.plot(c.t[w], c.v[w], color="tab:purple", lw=0.9)
        a2.plot(c.t[w], -c.x3[w], color="k", lw=0.6, ls=":", label="-x3 (ideal cancellation)")
        a2.set_title(f"control v (rms {m.v_rms:.3g})", fontsize=8.5)
        if i == 0:
            a0.legend(loc="lower right", fontsize=7, ncol=2, framealpha=0.85)
            a2.legend(loc="upper right", fontsize=7, framealpha=0.85)
        for ax in (a0, a1, a2):
            ax.grid(alpha=0.25, lw=0.5)
        if i == n - 1:
            for ax in (a0, a1, a2):
                ax.set_xlabel("t (dimensionless)")
    cfg = band_runs[0].controlled.config
    return _save(fig, path, title or (f"Fig. 10 - controlled (c) against uncontrolled (uc), observer "
                                      f"'{cfg.observer}', same gains in all bands (h = {cfg.h:g}, β = {cfg.gains[0]:g}, "
                                      f"{cfg.gains[1]:g}, {cfg.gains[2]:g}); shaded: metrics window; dashed red: "
                                      f"u = 1 (mesh), dotted: u = -1"), top=0.975, dpi=110)


def cell_edges(centres: np.ndarray, log: bool = False) -> np.ndarray:
    """The edges of the cells around ``centres`` (shape (n,) -> (n + 1,)): midpoints between
    neighbours (geometric on a log axis), the outer edges half a spacing beyond the first and
    last centre; a single centre gets a cell of ±50 % (±a factor 1.5 on a log axis)."""
    c = np.asarray(centres, dtype=float)
    if log:
        return np.exp(cell_edges(np.log(c)) if len(c) > 1 else np.log(c[0]) + np.log(1.5) * np.array([-1.0, 1.0]))
    if len(c) == 1:
        half = 0.5 * abs(c[0]) if c[0] != 0 else 0.5
        return np.array([c[0] - half, c[0] + half])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def region_outline(mask: np.ndarray, x_edges: np.ndarray, y_edges: np.ndarray) -> list[np.ndarray]:
    """The outline of the cells where ``mask`` (shape (ny, nx)) is True, along the cell edges:
    closed loops (arrays (m, 2) of (x, y) vertices, the last equal to the first), each with the
    region on its left; the grid's border closes the loops of the cells that touch it."""
    m = np.asarray(mask, dtype=bool)
    ny, nx = m.shape
    inside = np.zeros((ny + 2, nx + 2), dtype=bool)
    inside[1:-1, 1:-1] = m
    nxt: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for iy, ix in zip(*np.nonzero(m)):
        p, q = iy + 1, ix + 1
        # the cell's four sides, counter-clockwise, where the neighbour is outside the region
        for (dy, dx), a, b in (((-1, 0), (ix, iy), (ix + 1, iy)), ((0, 1), (ix + 1, iy), (ix + 1, iy + 1)),
                               ((1, 0), (ix + 1, iy + 1), (ix, iy + 1)), ((0, -1), (ix, iy + 1), (ix, iy))):
            if not inside[p + dy, q + dx]:
                nxt.setdefault(a, []).append(b)
    loops = []
    while nxt:
        start = next(iter(nxt))
        loop, v = [start], start
        while True:
            outs = nxt[v]
            w = outs.pop()
            if not outs:
                del nxt[v]
            loop.append(w)
            v = w
            if v == start:
                break
        loops.append(np.array([(x_edges[i], y_edges[j]) for i, j in loop]))
    return loops


def _plain_log_axis(ax: Any, axis: Any) -> None:
    """A log scale on ``axis`` with tick labels in plain text (``2e+04``): matplotlib's default
    labels are mathtext, whose parser took about a quarter of the time of a map figure."""
    from matplotlib.ticker import LogFormatter

    (ax.set_xscale if axis is ax.xaxis else ax.set_yscale)("log")
    axis.set_major_formatter(LogFormatter(labelOnlyBase=False))
    axis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))


def map_axes(gm: Any, metric: str, label: str, *, log_x: bool = False, log_y: bool = False,
             title: str | None = None) -> tuple[Any, Any]:
    """The figure and axes of :func:`plot_map` (not saved); the outline's lines have gid ``stable-outline``."""
    from gear_adrc.gainmap import PERCENT_METRICS
    z = np.ma.masked_invalid(gm.metrics[metric])
    if metric in PERCENT_METRICS:
        z, label = 100.0 * z, f"{label} (%)"
    fig, ax = pyplot().subplots(figsize=(6.4, 5.0))
    xe, ye = cell_edges(gm.x, log_x), cell_edges(gm.y, log_y)
    mesh = ax.pcolormesh(xe, ye, z, shading="flat", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=label)
    if (~gm.valid).any():
        ax.pcolor(xe, ye, np.ma.masked_where(gm.valid, np.ones(gm.valid.shape)), shading="flat",
                  cmap="Greys", vmin=0, vmax=3, hatch="//", alpha=0.6)
    if not gm.stable.all():
        for loop in region_outline(gm.stable, xe, ye):
            ax.plot(loop[:, 0], loop[:, 1], color="k", linewidth=1.6, gid="stable-outline", clip_on=False)
    for axis, log in ((ax.xaxis, log_x), (ax.yaxis, log_y)):
        if log:
            _plain_log_axis(ax, axis)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(gm.x_name)
    ax.set_ylabel(gm.y_name)
    frac = gm.stable.mean()
    ax.set_title(title or f"{label}\nblack line: edge of the stable region ({100 * frac:.0f} % of cells stable)",
                 fontsize=9)
    fig.tight_layout()
    return fig, ax


def plot_map(gm: Any, metric: str, label: str, path: str | Path, *, log_x: bool = False, log_y: bool = False,
             title: str | None = None) -> Path:
    """A gain map (:class:`gear_adrc.gainmap.GainMap`) of one metric, one cell per grid point, the stable
    region (neither diverged nor out of mesh) outlined in black along the cell edges; invalid cells (no
    valid controller) grey, hatched; fractions (:data:`gear_adrc.gainmap.PERCENT_METRICS`) in percent."""
    fig, _ = map_axes(gm, metric, label, log_x=log_x, log_y=log_y, title=title)
    return save(fig, path, dpi=110)


def plot_histograms(samples: dict[str, np.ndarray], path: str | Path, *, title: str = "",
                    labels: dict[str, str] | None = None, bands: Sequence[int] | None = None,
                    band_index: np.ndarray | None = None) -> Path:
    """Histograms of Monte Carlo metrics, one panel per metric, one colour per band."""
    names = list(samples)
    ncol = min(3, len(names))
    nrow = (len(names) + ncol - 1) // ncol
    fig, axes = pyplot().subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    for ax, name in zip(axes.flat, names):
        vals = np.asarray(samples[name], dtype=float)
        fin = np.isfinite(vals)
        groups = [(f"band {b}", band_index == b) for b in bands] if bands is not None else [("", np.ones_like(fin))]
        lo, hi = (np.min(vals[fin]), np.max(vals[fin])) if fin.any() else (0.0, 1.0)
        edges = np.linspace(lo, hi if hi > lo else lo + 1e-12, 31)
        for lab, sel in groups:
            v = vals[sel & fin]
            if v.size:
                ax.hist(v, bins=edges, histtype="step", lw=1.3, label=lab)
        ax.set_xlabel((labels or {}).get(name, name), fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    if bands is not None:
        axes.flat[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save(fig, path, dpi=110)


def plot_tradeoff(noise_amp: np.ndarray, reduction: np.ndarray, path: str | Path, *, feasible: np.ndarray,
                  best: tuple[float, float] | None, noise_bound: float, reduction_target: float,
                  title: str = "") -> Path:
    """The tuner's trade-off: worst-band peak-to-peak reduction against noise amplification of every
    evaluated gain set, the non-dominated front joined, the targets dashed, the winner starred."""
    fig, ax = pyplot().subplots(figsize=(6.4, 4.8))
    na = np.asarray(noise_amp, dtype=float)
    rd = np.asarray(reduction, dtype=float)
    ok = np.isfinite(na) & np.isfinite(rd)
    ax.scatter(na[ok & ~feasible], 100 * rd[ok & ~feasible], s=6, c="0.7", label="evaluated")
    ax.scatter(na[ok & feasible], 100 * rd[ok & feasible], s=8, c="tab:green", label="meets the other targets")
    order = np.argsort(na[ok])
    xs, ys = na[ok][order], rd[ok][order]
    front = ys > np.maximum.accumulate(np.concatenate(([-np.inf], ys)))[:-1]   # above every point before it
    ax.plot(xs[front], 100 * ys[front], "k-", lw=1.2, label="trade-off (non-dominated)")
    ax.axhline(100 * reduction_target, color="tab:red", ls="--", lw=0.8)
    ax.axvline(noise_bound, color="tab:red", ls="--", lw=0.8)
    if best is not None:
        ax.plot([best[0]], [100 * best[1]], "*", ms=14, color="tab:orange", label="tuned")
    ax.set_xlabel("noise amplification: v RMS per unit noise std (worst band)")
    ax.set_ylabel("peak-to-peak reduction, worst band (%)")
    lo = np.nanmin(100 * rd[ok]) if ok.any() else 0
    ax.set_ylim(max(lo, 50.0) - 2, 100.5)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return save(fig, path, dpi=110)
