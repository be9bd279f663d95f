"""One row per plant sample k: truth, measurement, estimates and controls of a recorded session.

:func:`assemble_samples` lays the plant_state, displacement, observer_state and control topics
out in the rows of :class:`gear_adrc.closed_loop.ClosedLoopResult`, so that
:func:`gear_adrc.metrics.compute_metrics` applies unchanged.  The estimates published after y_k
refer to t_{k+1} (docs/adrc.md; :func:`aligned_estimates` lines them up).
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
from gear_loop.report.matching import controller_rows, match_by_sequence, sample_numbers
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
    gaps : number of missing plant samples between the first and the last.
    matched : messages matched to a sample, per topic.
    controller_match : how the controller's messages were matched (see :func:`controller_rows`).
    unseen : rows whose measurement the controller never processed.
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

    def __len__(self) -> int:
        return len(self.t)

    def result(self, mask: np.ndarray, plant_params: GearParams, config: ControllerConfig,
               control_on_time: Optional[float] = None) -> ClosedLoopResult:
        """The rows in ``mask`` that have the plant's truth, as a :class:`ClosedLoopResult`
        (for :func:`compute_metrics`).

        Rows without truth (a lost ``plant_state``) are left out; an estimate whose
        target sample t_{k+1} is missing is set to NaN, so that the one-row shift of
        :meth:`ClosedLoopResult.estimates` never pairs an estimate with the wrong sample.
        """
        have = np.isfinite(self.x1)
        target_missing = np.ones(len(have), bool)
        target_missing[:-1] = ~have[1:]
        rows = mask & have
        sl = {c: getattr(self, c)[rows].copy() for c in ("t", "y", "x1", "x2", "x3", "v", "v_cmd")}
        for c in ("z1", "z2", "z3"):
            z = getattr(self, c).copy()
            z[target_missing] = np.nan
            sl[c] = z[rows]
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


def assemble_samples(session: RecordedSession, *, h: Optional[float] = None,
                     control_on_time: Optional[float] = None) -> SessionSamples:
    """The per-sample rows of a session (see :class:`SessionSamples`).

    ``/gear/plant_state`` gives the time grid (its t column; h from the
    scenario, else the median spacing).  The displacement y_k is matched to
    sample k through the plant's publisher sequence numbers (the plant
    publishes one displacement and one plant_state per sample), checked
    against x1 when there is no measurement noise; the estimates through the
    t column of ``/gear/observer_state`` (the sample the controller
    processed); the published control through the controller's sequence
    numbers (one control and one observer_state per sample).

    Raises ReportError if there is no plant_state.
    """
    ps = session.require("plant_state")
    try:
        t_raw = ps.column("t")
        cols = [ps.column(c) for c in ("x1", "x2", "x3", "v")]
    except KeyError as exc:
        raise ReportError(str(exc)) from None
    if h is None:
        h = scenario_h(session.scenario)
    if h is None:
        d = np.diff(np.unique(t_raw))
        if not len(d):
            raise ReportError(f"{session.path}: a single plant sample; cannot work out the sample time h")
        h = float(np.median(d))
    k_raw = sample_numbers(t_raw, h)
    # one row per sample number (a re-sent sample keeps its first copy)
    k_unique, first = np.unique(k_raw, return_index=True)
    k0, k1 = int(k_unique[0]), int(k_unique[-1])
    n = k1 - k0 + 1
    idx_ps = k_unique - k0
    rows = {name: _scatter(n, idx_ps, c[first]) for name, c in zip(("x1", "x2", "x3", "v"), cols)}
    k = np.arange(k0, k1 + 1, dtype=np.int64)
    t = k * h
    gaps = n - len(k_unique)
    matched = {"plant_state": len(k_unique)}

    y = np.full(n, np.nan)
    disp = session.get("displacement")
    k_disp = None
    if disp is not None:
        k_disp, _ = match_by_sequence(ps.seq[first], k_unique, disp.seq)
        if np.all(k_disp < 0):  # no sequence numbers: assume one per sample from the first plant sample
            k_disp = k0 + np.arange(len(disp), dtype=np.int64)
        y = _scatter(n, k_disp - k0, disp.values[:, 0])
        matched["displacement"] = int(np.count_nonzero(np.isfinite(y)))

    z = [np.full(n, np.nan) for _ in range(3)]
    v_cmd = np.full(n, np.nan)
    rows_c = controller_rows(session, h, k_disp)
    obs, ctl = session.get("observer_state"), session.get("control")
    if obs is not None:
        try:
            zc = [obs.column(c) for c in ("z1", "z2", "z3")]
            vc = obs.column("v")
        except KeyError as exc:
            raise ReportError(str(exc)) from None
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
                          controller_match=rows_c.method, unseen=unseen, **rows)


def aligned_estimates(samples: SessionSamples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Estimates shifted to the time they refer to: row k = estimate of x(t_k) made from y_{k-1}."""
    out = []
    for z in (samples.z1, samples.z2, samples.z3):
        a = np.full_like(z, np.nan)
        a[1:] = z[:-1]
        out.append(a)
    return out[0], out[1], out[2]
