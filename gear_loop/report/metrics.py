"""Metrics of a session's two segments: uncontrolled (before the control switched on) and controlled.

Each over its metrics window (:func:`segment_windows`), with the reductions
controlled / uncontrolled (:func:`session_metrics`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from gear_adrc.closed_loop import _json_safe
from gear_adrc.config import ControllerConfig
from gear_adrc.metrics import RunMetrics, compute_metrics, format_table
from gear_loop.errors import ReportError
from gear_loop.report.samples import SessionSamples
from gear_sim.params import GearParams


@dataclass
class SegmentWindow:
    """One segment of a session and the window its metrics are taken over (time units)."""

    name: str
    start: float
    stop: float
    window_start: float

    @property
    def length(self) -> float:
        return self.stop - self.start


@dataclass
class SessionMetrics:
    """Metrics of the two segments of a session.

    ``controlled`` carries the reductions against ``uncontrolled`` in its
    ``baseline_*`` / ``ptp_ratio`` / ``rms_vib_ratio`` fields (None when the
    session has only one segment).
    """

    uncontrolled: Optional[RunMetrics]
    controlled: Optional[RunMetrics]
    windows: dict[str, SegmentWindow]
    plant_params: GearParams
    config: ControllerConfig

    def runs(self) -> list[RunMetrics]:
        return [m for m in (self.uncontrolled, self.controlled) if m is not None]

    def to_dict(self) -> dict[str, Any]:
        return _json_safe({
            "uncontrolled": None if self.uncontrolled is None else self.uncontrolled.to_dict(),
            "controlled": None if self.controlled is None else self.controlled.to_dict(),
            "windows": {k: vars(w) for k, w in self.windows.items()},
            "plant": self.plant_params.to_dict(),
            "controller": self.config.to_dict(),
        })


def segment_windows(samples: SessionSamples, settle: Optional[float] = None) -> dict[str, SegmentWindow]:
    """The uncontrolled segment [t_0, t_on) and the controlled one [t_on, t_end] with their windows.

    ``settle``: time units skipped at the start of each segment before its metrics
    window; default: half of the segment.  A segment shorter than 2 samples is left out.
    Raises ReportError if ``settle`` leaves a segment empty.
    """
    t0, t1 = float(samples.t[0]), float(samples.t[-1])
    on = samples.control_on_time
    out: dict[str, SegmentWindow] = {}
    eps = 1e-9 * samples.h
    segs = []
    if on > t0 + eps:
        segs.append(("uncontrolled", t0, min(on - samples.h, t1)))
    if on <= t1 + eps:
        segs.append(("controlled", max(on, t0), t1))
    for name, a, b in segs:
        if b - a < samples.h - eps:
            continue
        if settle is None:
            w0 = a + 0.5 * (b - a)
        else:
            w0 = a + float(settle)
            if w0 > b - samples.h + eps:
                raise ReportError(f"--settle {settle:g} leaves nothing of the {name} segment "
                                  f"(t = {a:g} .. {b:g}, {b - a:g} time units)")
        out[name] = SegmentWindow(name, a, b, samples.t[np.searchsorted(samples.t, w0 - eps)])
    return out


def session_metrics(samples: SessionSamples, plant_params: GearParams, config: ControllerConfig, *,
                    settle: Optional[float] = None) -> SessionMetrics:
    """:func:`gear_adrc.metrics.compute_metrics` of each segment over its window, with the reductions.

    The reductions are those of :class:`RunMetrics`: ``ptp_ratio`` =
    peak-to-peak of u (controlled window) / peak-to-peak of u (uncontrolled
    window), likewise for the RMS of u about its mean.
    """
    windows = segment_windows(samples, settle)
    ms: dict[str, RunMetrics] = {}
    for name, w in windows.items():
        mask = (samples.t >= w.start - 1e-9 * samples.h) & (samples.t <= w.stop + 1e-9 * samples.h)
        on = math.inf if name == "uncontrolled" else samples.control_on_time
        r = samples.result(mask, plant_params, config, control_on_time=on)
        ms[name] = compute_metrics(r, w.window_start)
    c, u = ms.get("controlled"), ms.get("uncontrolled")
    if c is not None and u is not None:
        c.compare_with(u)
    return SessionMetrics(u, c, windows, plant_params, config)


def format_session_table(m: SessionMetrics) -> str:
    """The metrics table of :func:`gear_adrc.metrics.format_table`, one row per segment."""
    table = format_table(m.runs()).splitlines()
    names = [n for n in ("uncontrolled", "controlled") if getattr(m, n) is not None]
    width = max(len(n) for n in ("segment", *names))
    out = ["segment".ljust(width) + "  " + table[0], "-" * width + "  " + table[1]]
    for n, line in zip(names, table[2:]):
        out.append(n.ljust(width) + "  " + line)
    return "\n".join(out)
