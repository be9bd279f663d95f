"""One row per plant sample k: truth, measurement, estimates and controls of a recorded session.

:func:`assemble_samples` lays the plant_state, displacement, observer_state and control topics
out in the rows of :class:`gear_adrc.closed_loop.ClosedLoopResult`, so that
:func:`gear_adrc.metrics.compute_metrics` applies unchanged.  The estimates published after y_k
refer to t_{k+1} (docs/adrc.md; :func:`delayed` lines them up).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from gear_adrc.closed_loop import ClosedLoopResult
from gear_adrc.config import ControllerConfig
from gear_loop.errors import ReportError
from gear_loop.report.matching import controller_rows, displacement_samples, row_spacing, sample_numbers
from gear_loop.report.recording import RecordedSession
from gear_loop.scenario import scenario_h
from gear_sim.params import GearParams


@dataclass
class SessionSamples:
    """One row per plant sample k (arrays of shape (n,), NaN where a message is missing).

    Attributes
    ----------
    h : sample time (dimensionless).
    k : int64 sample numbers round(t_k / h).
    t, x1, x2, x3 : sample time and truth at t_k.
    v : the control applied over [t_k, t_k + h).
    y : the measured displacement y_k.
    v_cmd : the control v_k the controller published for sample k.
    z1, z2, z3 : the estimates after the observer's update with y_k (they refer to t_{k+1}).
    control_on_time : first t_k with the control law on (inf: never), from the scenario or
        the first non-zero v_cmd.
    control_on_source : where ``control_on_time`` came from.
    gaps : number of plant_state rows missing between the first and the last (on the grid of every
        ``state_every``-th sample).
    matched : messages matched to a sample, per topic.
    controller_match : how the controller's messages were matched (see :func:`controller_rows`).
    unseen : rows whose measurement the controller never processed (with ``state_every`` N > 1:
        of the samples on that grid).
    state_every : the plant's ``state_publish_every`` N (1: a state row every sample; else the truth
        and the estimates are there for every N-th sample, the other rows NaN).
    estimate_every : the spacing of the recorded observer_state rows (N as well, or 1).
    k_disp : the sample number of each displacement message, from the plant's sequence numbers
        (-1: unknown); None when those cannot tell (or there is no displacement).
    k_ctl : the sample number of each control message (-1: unknown, :func:`controller_rows`); None
        when there is none or it cannot be matched.
    """

    h: float
    k: np.ndarray
    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    v: np.ndarray
    y: np.ndarray
    v_cmd: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    control_on_time: float
    control_on_source: str
    gaps: int
    matched: dict[str, int] = field(default_factory=dict)
    controller_match: str = "t column"
    unseen: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    state_every: int = 1
    estimate_every: int = 1
    k_disp: Optional[np.ndarray] = None
    k_ctl: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def state_rows(self) -> int:
        """The plant_state rows recorded (one per sample, or per ``state_every``-th)."""
        return int(self.matched.get("plant_state", 0))

    def rows(self, start: float, stop: float) -> np.ndarray:
        """The rows with start <= t <= stop (to within 1e-9 h) that have the plant's truth, shape (n,) bool."""
        eps = 1e-9 * self.h
        return (self.t >= start - eps) & (self.t <= stop + eps) & np.isfinite(self.x1)

    def result(self, mask: np.ndarray, plant_params: GearParams, config: ControllerConfig,
               control_on_time: Optional[float] = None) -> ClosedLoopResult:
        """The rows in ``mask`` that have the plant's truth, as a :class:`ClosedLoopResult`
        (for :func:`compute_metrics`).

        Rows without truth (a lost ``plant_state``, or one not published with ``state_every`` > 1)
        are left out.  The one-row shift of :meth:`ClosedLoopResult.estimates` pairs the estimate in
        row i with the truth of row i + 1, so row i holds the estimate that refers to the sample of
        row i + 1 (made from the measurement just before it), NaN where that was not recorded: an
        estimate is never paired with the wrong sample.
        """
        have = np.isfinite(self.x1)
        rows = mask & have
        sl = {c: getattr(self, c)[rows].copy() for c in ("t", "y", "x1", "x2", "x3", "v", "v_cmd")}
        idx = np.flatnonzero(rows)
        made_before_next = np.append(idx[1:] - 1, -1)  # the row whose estimate refers to the next row's sample
        for c in ("z1", "z2", "z3"):
            z = getattr(self, c)
            sl[c] = np.where(made_before_next >= 0, z[made_before_next], np.nan) if len(idx) else z[idx]
        on = self.control_on_time if control_on_time is None else control_on_time
        return ClosedLoopResult(plant_params=plant_params, config=config, control_on_time=on,
                                meta={"source": "session"}, **sl)

    def save_npz(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        np.savez_compressed(path, h=self.h, control_on_time=self.control_on_time, unseen=self.unseen,
                            **{c: getattr(self, c) for c in SAMPLE_COLUMNS})
        return path


SAMPLE_COLUMNS = ("k", "t", "x1", "x2", "x3", "v", "y", "v_cmd", "z1", "z2", "z3")


def _scatter(n: int, index: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.full(n, np.nan)
    ok = (index >= 0) & (index < n)
    out[index[ok]] = values[ok]
    return out


def assemble_samples(session: RecordedSession, *, control_on_time: Optional[float] = None) -> SessionSamples:
    """The per-sample rows of a session (see :class:`SessionSamples`).

    ``/gear/plant_state`` gives the time grid (its t column; h from the
    scenario, else the median spacing; published for every N-th sample, its
    rows hold every N-th sample, :func:`~gear_loop.report.matching.row_spacing`).
    The displacement y_k is matched to sample k through the plant's publisher
    sequence numbers (:func:`~gear_loop.report.matching.displacement_samples`);
    the estimates through the t column of ``/gear/observer_state`` (the sample
    the controller processed); the published control through the controller's
    sequence numbers (:func:`~gear_loop.report.matching.controller_rows`).

    Raises ReportError if there is no plant_state.
    """
    ps = session.require("plant_state")
    t_raw, *cols = session.columns("plant_state", "t", "x1", "x2", "x3", "v")
    h = scenario_h(session.scenario)
    if h is None:
        d = np.diff(np.unique(t_raw))
        if not len(d):
            raise ReportError(f"{session.path}: a single plant sample; cannot work out the sample time h")
        h = float(np.median(d))
        if row_spacing(sample_numbers(t_raw, h)) != 1:  # the median is N h: one sample of N
            raise ReportError(f"{session.path}: cannot work out the sample time h of a plant_state published "
                              f"every few samples without the scenario; give the scenario (--scenario)")
    k_raw = sample_numbers(t_raw, h)
    # one row per sample number (a re-sent sample keeps its first copy)
    k_unique, first = np.unique(k_raw, return_index=True)
    k0, k1 = int(k_unique[0]), int(k_unique[-1])
    n = k1 - k0 + 1
    idx_ps = k_unique - k0
    rows = {name: _scatter(n, idx_ps, c[first]) for name, c in zip(("x1", "x2", "x3", "v"), cols)}
    k = np.arange(k0, k1 + 1, dtype=np.int64)
    t = k * h
    every = row_spacing(k_unique)
    gaps = (n - 1) // every + 1 - len(k_unique)
    matched = {"plant_state": len(k_unique)}

    y = np.full(n, np.nan)
    disp = session.get("displacement")
    k_disp = k_y = None  # k_y: what y is placed by (k_disp, or an assumption when the numbers cannot tell)
    if disp is not None:
        k_y = displacement_samples(ps.seq[first], ps.pub_ns[first], k_unique, disp, every)
        if np.any(k_y >= 0):
            k_disp = k_y
        elif every == 1:  # no sequence numbers: assume one per sample from the first plant sample
            k_y = k0 + np.arange(len(disp), dtype=np.int64)
        y = _scatter(n, k_y - k0, disp.values[:, 0])
        matched["displacement"] = int(np.count_nonzero(np.isfinite(y)))

    z = [np.full(n, np.nan) for _ in range(3)]
    v_cmd = np.full(n, np.nan)
    rows_c = controller_rows(session, h, k_y)
    obs, ctl = session.get("observer_state"), session.get("control")
    if obs is not None:
        *zc, vc = session.columns("observer_state", "z1", "z2", "z3", "v")
        z = [_scatter(n, rows_c.k_obs - k0, c) for c in zc]
        v_cmd = _scatter(n, rows_c.k_obs - k0, vc)
        matched["observer_state"] = int(np.count_nonzero(np.isfinite(z[0])))
    if ctl is not None and rows_c.k_ctl is not None:
        v_from_ctl = _scatter(n, rows_c.k_ctl - k0, ctl.values[:, 0])
        have = np.isfinite(v_from_ctl)
        v_cmd[have] = v_from_ctl[have]
        matched["control"] = int(np.count_nonzero(have))
    unseen = np.zeros(n, bool)
    u_idx = rows_c.unseen - k0
    unseen[u_idx[(u_idx >= 0) & (u_idx < n)]] = True

    if control_on_time is not None:
        on, src = float(control_on_time), "given"
    elif "control_on_time" in session.scenario:
        val = session.scenario["control_on_time"]
        on = math.inf if val is None or str(val).lower() in ("never", "inf") else float(val)
        src = "scenario"
    else:
        cfg = (session.scenario.get("controller") or {})
        if "enabled" in cfg or "enable_time" in cfg:
            on = float(cfg.get("enable_time", 0.0)) if cfg.get("enabled", True) else math.inf
            src = "scenario controller.enable_time"
        else:
            nz = np.flatnonzero(np.isfinite(v_cmd) & (v_cmd != 0.0))
            on, src = (float(t[nz[0]]), "first non-zero control") if len(nz) else (math.inf, "no control seen")
    return SessionSamples(h=float(h), k=k, t=t, y=y, v_cmd=v_cmd, z1=z[0], z2=z[1], z3=z[2],
                          control_on_time=on, control_on_source=src, gaps=gaps, matched=matched,
                          controller_match=rows_c.method, unseen=unseen, state_every=every,
                          estimate_every=rows_c.every, k_disp=k_disp, k_ctl=rows_c.k_ctl, **rows)
