"""Metrics of a session's two segments: uncontrolled (before the control switched on) and controlled.

Each over its metrics window (:func:`segment_windows`), with the reductions
controlled / uncontrolled (:func:`session_metrics`), and warnings when a window
cannot give settled numbers (:func:`window_warnings`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from gear_adrc.closed_loop import _json_safe
from gear_adrc.config import ControllerConfig
from gear_adrc.metrics import RunMetrics, compute_metrics, format_table
from gear_loop.errors import ReportError
from gear_loop.report.samples import SessionSamples
from gear_sim.params import GearParams


#: the settling time of the gear pair is this many time constants 1/xi (the free vibration decays as
#: exp(-xi t): to exp(-3) = 5 % after 3/xi, 50 time units at the paper's xi = 0.06; docs/session.md)
SETTLING_TIME_CONSTANTS = 3.0
#: a metrics window holding fewer forcing periods 2 pi / omega than this says little about the motion
MIN_FORCING_PERIODS = 5.0
#: what to do about a warning of :func:`window_warnings`
UNSETTLED_HINT = ("so these metrics are not settled: run the session longer (gear-session --duration), or choose "
                  "the windows (gear-sim report --settle)")


@dataclass
class SegmentWindow:
    """One segment of a session and the window its metrics are taken over (time units)."""

    name: str
    start: float
    stop: float
    window_start: float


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
    #: why the numbers may not be settled (:func:`window_warnings`); empty when they are
    warnings: list[str] = field(default_factory=list)

    def runs(self) -> list[RunMetrics]:
        return [m for m in (self.uncontrolled, self.controlled) if m is not None]

    def to_dict(self) -> dict[str, Any]:
        return _json_safe({
            "uncontrolled": None if self.uncontrolled is None else self.uncontrolled.to_dict(),
            "controlled": None if self.controlled is None else self.controlled.to_dict(),
            "windows": {k: vars(w) for k, w in self.windows.items()},
            "plant": self.plant_params.to_dict(),
            "controller": self.config.to_dict(),
            "warnings": list(self.warnings),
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


def settling_time(params: GearParams) -> float:
    """Time units a transient of the gear pair takes to decay to 5 %: 3/xi (inf without damping)."""
    return SETTLING_TIME_CONSTANTS / params.xi if params.xi > 0 else math.inf


def window_warnings(windows: dict[str, SegmentWindow], params: GearParams, h: float) -> list[str]:
    """Why a segment's metrics may not be settled, one sentence each (empty: they are).

    A window that starts less than :func:`settling_time` after its segment
    (the start, or the control's switch-on) still holds the transient; one
    shorter than :data:`MIN_FORCING_PERIODS` forcing periods holds too little
    of the motion.  ``h``: the sample time (the tolerance of the comparisons).
    """
    ts = settling_time(params)
    period = 2 * math.pi / params.omega
    out = []
    for name, w in windows.items():
        after = "the control switched on" if name == "controlled" else "the start"
        skipped = w.window_start - w.start
        if skipped < ts - 0.5 * h:
            out.append(f"the {name} window (t >= {w.window_start:g}) starts {skipped:g} time units after {after} "
                       f"(t = {w.start:g}), less than the settling time 3/xi = {ts:g}: its metrics still hold "
                       f"the transient")
        periods = (w.stop - w.window_start) / period
        if periods < MIN_FORCING_PERIODS:
            out.append(f"the {name} window (t = {w.window_start:g} .. {w.stop:g}) holds {periods:.1f} forcing "
                       f"periods (2 pi/omega = {period:.3g}), fewer than {MIN_FORCING_PERIODS:g}")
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
        on = math.inf if name == "uncontrolled" else samples.control_on_time
        r = samples.result(samples.rows(w.start, w.stop), plant_params, config, control_on_time=on)
        ms[name] = compute_metrics(r, w.window_start)
    c, u = ms.get("controlled"), ms.get("uncontrolled")
    if c is not None and u is not None:
        c.compare_with(u)
    return SessionMetrics(u, c, windows, plant_params, config,
                          window_warnings(windows, plant_params, samples.h))


def format_session_table(m: SessionMetrics) -> str:
    """The metrics table of :func:`gear_adrc.metrics.format_table`, one row per segment."""
    table = format_table(m.runs()).splitlines()
    names = [n for n in ("uncontrolled", "controlled") if getattr(m, n) is not None]
    width = max(len(n) for n in ("segment", *names))
    return "\n".join(n.ljust(width) + "  " + line for n, line in zip(("segment", "-" * width, *names), table))
