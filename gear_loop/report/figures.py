"""The report's figures (PNG, matplotlib with the Agg backend, imported on first use)."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from gear_adrc.closed_loop import delayed
from gear_loop.report.latency import LatencyStats
from gear_loop.report.metrics import SegmentWindow, SessionMetrics
from gear_loop.report.samples import SessionSamples
from gear_sim.analysis.section import PoincareSection
from gear_sim.figure import pyplot, save


def _mesh_lines(ax: Any, u_min: float, *, vertical: bool = False) -> None:
    """u = 1 (contact) dashed, and u = -1 (back-side contact) dotted if the motion comes near it."""
    line = ax.axvline if vertical else ax.axhline
    line(1.0, color="tab:red", lw=0.6, ls="--")
    if u_min < -0.5:
        line(-1.0, color="tab:red", lw=0.6, ls=":")


_UC, _C, _TRUE, _EST = "0.45", "tab:blue", "k", "tab:orange"


def _colour(segment: str) -> str:
    return _UC if segment == "uncontrolled" else _C


def save_figure(fig: Any, path: str | os.PathLike, suptitle: str = "", top: float = 1.0) -> Path:
    """A grid on every panel, ``suptitle`` above them (``top``: the panels' fraction of the height),
    written at 120 dpi and closed."""
    for ax in fig.axes:
        ax.grid(alpha=0.25, lw=0.5)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, top))
    return save(fig, path, dpi=120)


def _last_span(samples: SessionSamples, start: float, stop: float, span: float) -> tuple[float, np.ndarray]:
    """The start of the last ``span`` time units of [start, stop], and the mask of its rows with the truth
    (every row, or every ``state_every``-th: lines drawn through them, not broken at the rows between)."""
    a = max(start, stop - span)
    return a, (samples.t >= a - 1e-9) & (samples.t <= stop + 1e-9) & np.isfinite(samples.x1)


def plot_time_history(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
                      title: str = "") -> Path:
    """u(t) and the applied v(t) over the whole session; switch-on and metrics windows marked."""
    fig, (a1, a2) = pyplot().subplots(2, 1, figsize=(10, 5.6), sharex=True)
    for name, w in windows.items():
        m = samples.rows(w.start, w.stop)
        col = _colour(name)
        a1.plot(samples.t[m], samples.x1[m], color=col, lw=0.7, label=f"u, {name}")
        a2.plot(samples.t[m], samples.v[m], color=col, lw=0.7)
        for ax in (a1, a2):
            ax.axvspan(w.window_start, w.stop, color=col, alpha=0.07, lw=0)
    if math.isfinite(samples.control_on_time):
        for ax in (a1, a2):
            ax.axvline(samples.control_on_time, color="tab:green", lw=1.0, ls="-.")
        a1.text(samples.control_on_time, 1.0, " control on", transform=a1.get_xaxis_transform(),
                va="top", fontsize=8, color="tab:green")
    _mesh_lines(a1, float(np.nanmin(samples.x1)))
    a1.set_ylabel("u (true)")
    a2.set_ylabel("v applied")
    a2.set_xlabel("t (dimensionless)")
    a1.legend(loc="upper right", fontsize=8)
    a1.set_title(title or "time history (shaded: metrics windows)", fontsize=10)
    return save_figure(fig, path)


def plot_phase(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
               sections: Mapping[str, PoincareSection] | None = None) -> Path:
    """Phase diagram (u, u') of each segment's metrics window, Poincaré points on top."""
    fig, ax = pyplot().subplots(figsize=(6.4, 5.2))
    for name, w in windows.items():
        m = samples.rows(w.window_start, w.stop)
        ax.plot(samples.x1[m], samples.x2[m], color=_colour(name), lw=0.6, label=name)
        if sections and name in sections and len(sections[name].u):
            s = sections[name]
            ax.plot(s.u, s.du, "o", ms=3.5, color="tab:red" if name == "uncontrolled" else "tab:purple",
                    label=f"u(nT), {name}")
    _mesh_lines(ax, float(np.nanmin(samples.x1)), vertical=True)
    ax.set_xlabel("u")
    ax.set_ylabel("u'")
    ax.set_title("phase diagram over the metrics windows", fontsize=10)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_poincare(sections: Mapping[str, PoincareSection], path: str | os.PathLike) -> Path:
    """Poincaré section: (u(nT), u'(nT)) per segment and u(nT) against n."""
    fig, (a1, a2) = pyplot().subplots(1, 2, figsize=(10, 4.2))
    for name, s in sections.items():
        col = _colour(name)
        a1.plot(s.u, s.du, "o", ms=3.5, color=col, label=f"{name} ({len(s.u)} points)")
        a2.plot(s.n, s.u, "o", ms=3.0, color=col, label=name)
    omega = next(iter(sections.values())).omega if sections else float("nan")
    a1.set_xlabel("u(nT)")
    a1.set_ylabel("u'(nT)")
    a1.set_title(f"Poincaré section, T = 2π/ω, ω = {omega:g}", fontsize=10)
    a2.set_xlabel("n (periods)")
    a2.set_ylabel("u(nT)")
    a2.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    a2.set_title("stroboscopic samples over time", fontsize=10)
    for ax in (a1, a2):
        ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_segments(samples: SessionSamples, windows: Mapping[str, SegmentWindow], metrics: SessionMetrics,
                  path: str | os.PathLike, span: float = 40.0) -> Path:
    """Uncontrolled against controlled: the last ``span`` time units of each segment on one time axis."""
    fig, (a1, a2) = pyplot().subplots(2, 1, figsize=(9, 5.6), sharex=True)
    for name, w in windows.items():
        a, m = _last_span(samples, w.window_start, w.stop, span)
        col = _colour(name)
        mm = getattr(metrics, name)
        label = f"{name}: t = {a:.0f}..{w.stop:.0f}"
        if mm is not None:
            label += f", ptp {mm.u_ptp:.3g}, mesh {100 * mm.mesh_fraction:.0f} %"
        a1.plot(samples.t[m] - a, samples.x1[m], color=col, lw=1.0, label=label)
        a2.plot(samples.t[m] - a, samples.v[m], color=col, lw=0.8)
    _mesh_lines(a1, float(np.nanmin(samples.x1)))
    c = metrics.controlled
    if c is not None and c.ptp_reduction is not None:
        a1.set_title(f"uncontrolled against controlled: peak-to-peak {100 * c.ptp_reduction:.1f} % smaller, "
                     f"RMS about the mean {100 * c.rms_vib_reduction:.1f} % smaller", fontsize=10)
    else:
        a1.set_title("segments of the session", fontsize=10)
    a1.set_ylabel("u")
    a2.set_ylabel("v applied")
    a2.set_xlabel("time since the start of the shown span")
    a1.legend(fontsize=8, loc="upper right")
    return save_figure(fig, path)


def plot_observer(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
                  span: float = 20.0, extended: Optional[np.ndarray] = None) -> Path:
    """Estimates z1, z2, z3 (aligned to the time they refer to) against the truth x1, x2, x3.

    One column per segment, its last ``span`` time units; ``extended`` replaces x3 as the
    truth of z3 (for the 'plain' observer: the whole right-hand side).
    """
    names = list(windows)
    fig, axes = pyplot().subplots(3, max(len(names), 1), figsize=(5.0 * max(len(names), 1), 7.2), squeeze=False)
    est = [delayed(z) for z in (samples.z1, samples.z2, samples.z3)]
    truth = (samples.x1, samples.x2, samples.x3 if extended is None else extended)
    labels = (("x1 = u", "z1"), ("x2 = u'", "z2"), ("x3", "z3"))
    for j, name in enumerate(names):
        w = windows[name]
        _, m = _last_span(samples, w.start, w.stop, span)
        for i in range(3):
            ax = axes[i, j]
            ax.plot(samples.t[m], truth[i][m], color=_TRUE, lw=1.5, label=f"true {labels[i][0]}")
            ax.plot(samples.t[m], est[i][m], color=_EST, lw=0.9, ls="--", label=f"estimate {labels[i][1]}")
            e = est[i][m] - truth[i][m]
            if np.any(np.isfinite(e)):
                ax.text(0.02, 0.04, f"max |{labels[i][1]} - x{i + 1}| = {np.nanmax(np.abs(e)):.2g}",
                        transform=ax.transAxes, fontsize=7.5,
                        bbox=dict(facecolor="white", alpha=0.8, lw=0, pad=1.5))
            if i == 0:
                ax.set_title(f"{name} segment", fontsize=10)
                ax.legend(fontsize=7, loc="upper right")
            if j == 0:
                ax.set_ylabel(labels[i][0])
        axes[2, j].set_xlabel("t (dimensionless)")
    return save_figure(fig, path, "observer estimates against the plant's truth (recorded)", top=0.96)


def plot_latency(lat: LatencyStats, path: str | os.PathLike) -> Path:
    """Histograms of the loop latency, microseconds: from the source times (left; the loop's own
    latency) and from the recorder's receive times (right; includes the recorder's queueing)."""
    fig, axes = pyplot().subplots(1, 2, figsize=(11, 4.2))
    panels = ((lat.source_s, "tab:blue", "source times: y_k published -> v_k published"),
              (lat.receive_s, "tab:orange", "recorder receive times of y_k and v_k"))
    for ax, (arr, col, name) in zip(axes, panels):
        a = arr[np.isfinite(arr)] * 1e6
        if len(a):
            hi = max(float(np.percentile(a, 99.5)), 1.0)
            lo = min(0.0, float(a.min()))
            ax.hist(np.clip(a, lo, hi), bins=80, range=(lo, hi), color=col, alpha=0.8)
            for q, ls in ((50, "-"), (99, "--")):
                ax.axvline(np.percentile(a, q), color="k", lw=0.8, ls=ls)
            ax.set_title(f"{name}\nmedian {np.median(a):.0f} µs (—), p99 {np.percentile(a, 99):.0f} µs (- -), "
                         f"max {a.max():.0f} µs", fontsize=9)
        else:
            ax.set_title(f"{name}: no matched samples", fontsize=9)
        ax.set_xlabel("µs (values above the 99.5th percentile in the last bin)")
    axes[0].set_ylabel("samples")
    return save_figure(fig, path, f"loop latency per sample ({len(lat.k)} controls matched to their measurement)",
                       top=0.95)
