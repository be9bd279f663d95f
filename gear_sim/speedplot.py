"""The figure of a run-up / run-down speed sweep (PNG, matplotlib Agg).

Four panels against speed, run-up and run-down overlaid: DTE RMS and peak-to-peak, the dynamic
factor, the fraction of time out of contact with the back-side impacts per period, and the motion
class.  Marked on every panel: the jumps of each direction (with their cause), the hysteresis band
between them (shaded) and the speeds where a mesh harmonic meets the natural frequency (dotted).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gear_sim.figure import pyplot, save

STYLE = {"up": dict(color="tab:blue", ls="-", label="run-up"), "down": dict(color="tab:red", ls="--", label="run-down")}
SHORT = {"fold": "F", "period doubling": "PD", "grazing": "G"}


@dataclass(frozen=True)
class SpeedAxes:
    """How the figure labels the sweep: the speed axis (label, map from the model's value), the
    response's unit scale (DTE per unit x1) and label, and an optional top axis (label, forward, inverse)."""

    speed_label: str = "ω = ω_h / ω0"
    speed: Callable[[np.ndarray], np.ndarray] = lambda w: w  # noqa: E731
    dte_scale: float = 1.0
    dte_label: str = "DTE u = x / b"
    top: tuple[str, Callable, Callable] | None = None


def plot_speed_sweep(r: Any, path: str | Path, axes_spec: SpeedAxes = SpeedAxes(), *, title: str | None = None,
                     overlay: Any = None, overlay_label: str = "controlled") -> Path:
    """Draw the sweep ``r`` (:class:`~gear_sim.analysis.speed_sweep.SpeedSweep`) to ``path``; ``overlay``: a
    further :class:`~gear_sim.analysis.speed_sweep.SpeedRun` over the same speeds (e.g. with the loop closed),
    drawn in green with the label ``overlay_label`` (its NaN quantities are left out)."""
    a = axes_spec
    fig, ax = pyplot().subplots(4, 1, figsize=(10, 11), sharex=True, gridspec_kw=dict(height_ratios=[3, 2, 2, 1.4]))
    runs = [(r.up, dict(STYLE["up"], lw=1.6)), (r.down, dict(STYLE["down"], lw=1.6))]
    if overlay is not None:
        runs.append((overlay, dict(color="tab:green", ls="-", lw=1.2, label=overlay_label)))
    motions: list[str] = []
    for run, st in runs:
        x = a.speed(run.values)
        ax[0].plot(x, run.dte_ptp * a.dte_scale, **st)
        ax[0].plot(x, run.dte_rms * a.dte_scale, **dict(st, lw=st["lw"] * 0.6, alpha=0.7, label=None))
        ax[1].plot(x, run.dynamic_factor, **st)
        ax[2].plot(x, run.out_of_contact, **st)
        ax[2].plot(x, run.back_impacts, **dict(st, marker=".", ms=3, lw=0.6, label=None))
        for lab in run.labels:
            if lab not in motions:
                motions.append(lab)
    for (run, st), off in zip(runs, (0.15, -0.15, 0.0)):
        code = np.array([motions.index(lab) for lab in run.labels]) + off
        ax[3].plot(a.speed(run.values), code, "|", ms=6, color=st["color"])
    ax[3].set_yticks(range(len(motions)), motions, fontsize=7)
    ax[3].set_ylim(-0.6, len(motions) - 0.4)
    ax[0].set_ylabel(f"{a.dte_label}\npeak-to-peak (thick), RMS (thin)")
    ax[1].set_ylabel("dynamic factor\nF_max / F_static")
    ax[2].set_ylabel("out of contact (line)\nback impacts / period (dots)")
    ax[3].set_ylabel("motion")
    ax[-1].set_xlabel(a.speed_label)
    for k, v in r.resonances:
        for axis in ax:
            axis.axvline(a.speed(np.array(v)), color="0.5", ls=":", lw=1)
        ax[0].annotate(f"{k}× mesh = f_n" if k > 1 else "mesh = f_n", (a.speed(np.array(v)), 0.97),
                       xycoords=("data", "axes fraction"), fontsize=7, rotation=90, va="top", ha="right", color="0.4")
    if r.band is not None:
        for axis in ax:
            axis.axvspan(*a.speed(np.array(r.band)), color="gold", alpha=0.18, lw=0)
    for j in r.jumps:
        x = float(a.speed(np.array(j.before)))
        colour = STYLE[j.direction]["color"]
        for axis in ax:
            axis.axvline(x, color=colour, lw=0.8, alpha=0.6)
        y0, y1 = j.ptp_before * a.dte_scale, j.ptp_after * a.dte_scale
        ax[0].annotate("", (float(a.speed(np.array(j.after))), y1), (x, y0),
                       arrowprops=dict(arrowstyle="->", color=colour, lw=1.2))
        why = (f"{SHORT.get(j.cause, j.cause)} {float(a.speed(np.array(j.cause_value))):.5g}"
               if j.cause else "cause ?")
        ax[0].annotate(f"jump {j.direction}\n{why}", (x, 0.5 * (y0 + y1)), fontsize=7, color=colour,
                       ha="right" if j.direction == "up" else "left", xytext=(-4 if j.direction == "up" else 4, 0),
                       textcoords="offset points")
    if a.top is not None:
        label, fwd, inv = a.top
        top = ax[0].secondary_xaxis("top", functions=(fwd, inv))
        top.set_xlabel(label)
    for axis in ax[:3]:
        axis.grid(alpha=0.3)
    ax[0].legend(fontsize=8, loc="best")
    band = "" if r.band is None else \
        f"; hysteresis {a.speed(np.array(r.band[0])):.5g} - {a.speed(np.array(r.band[1])):.5g}"
    fig.suptitle(title or f"{r.system}: run-up / run-down over {r.values.size} speeds{band}", fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=110)
