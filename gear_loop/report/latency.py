"""Loop latency per sample of a recorded session, and the last loop statistics of both nodes.

Loop latency: for every control message v_k, the source time of v_k minus the
source time of the displacement y_k it answers (both are wall-clock stamps
taken by the middleware on the same machine: plant publishes y_k -> DDS ->
controller -> v_k published).  The difference of the recorder's receive
times (MCAP log times) of the two messages is reported beside it.  Seconds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from gear_loop.report.recording import RecordedSession, TopicData
from gear_loop.report.samples import SessionSamples


@dataclass
class LatencyStats:
    """Loop latency per control message, s (see the module docstring for the definition).

    Attributes
    ----------
    k : sample numbers of the controls matched to their displacement, shape (m,).
    source_s : control source time - displacement source time.
    receive_s : the same with the recorder's receive times (MCAP log times).
    diagnostics : the last row of /gear/plant/diagnostics (label -> value), if recorded.
    controller_diagnostics : likewise for /gear/controller/diagnostics.
    """

    k: np.ndarray
    source_s: np.ndarray
    receive_s: np.ndarray
    diagnostics: dict[str, float]
    controller_diagnostics: dict[str, float]

    def stats(self, which: str = "source") -> dict[str, float]:
        a = self.source_s if which == "source" else self.receive_s
        a = a[np.isfinite(a)]
        if not len(a):
            return {"count": 0}
        p50, p95, p99 = np.percentile(a, (50, 95, 99))
        return {"count": int(len(a)), "mean_s": float(a.mean()), "p50_s": float(p50), "p95_s": float(p95),
                "p99_s": float(p99), "max_s": float(a.max()), "min_s": float(a.min())}


def _last_row(d: Optional[TopicData]) -> dict[str, float]:
    if d is None:
        return {}
    row = d.values[-1]
    return {lab: float(v) for lab, v in zip(d.labels, row) if np.isfinite(v)}


def loop_latency(session: RecordedSession, samples: SessionSamples) -> LatencyStats:
    """Latency of every control message that can be matched to its displacement: both matched to
    their sample numbers by :func:`assemble_samples` (``samples.k_ctl``, ``samples.k_disp``)."""
    diag = _last_row(session.get("plant_diagnostics"))
    cdiag = _last_row(session.get("controller_diagnostics"))
    k_disp, k_ctl = samples.k_disp, samples.k_ctl
    if k_disp is None or k_ctl is None or np.all(k_ctl < 0):
        return LatencyStats(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), diag, cdiag)
    disp, ctl = session.require("displacement"), session.require("control")
    # first displacement of each sample number
    kd, first = np.unique(k_disp, return_index=True)
    pos = np.clip(np.searchsorted(kd, k_ctl), 0, len(kd) - 1)
    ok = kd[pos] == k_ctl
    j = first[pos[ok]]
    src = (ctl.pub_ns[ok] - disp.pub_ns[j]) * 1e-9
    rcv = (ctl.log_ns[ok] - disp.log_ns[j]) * 1e-9
    return LatencyStats(k_ctl[ok], src, rcv, diag, cdiag)
