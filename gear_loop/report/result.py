"""What a report holds: the session, its samples, metrics, sections, latency and files, and the summary it prints."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from gear_adrc.closed_loop import band_of
from gear_loop.report.completeness import TopicCompleteness, completeness_line
from gear_loop.report.latency import LatencyStats
from gear_loop.report.metrics import UNSETTLED_HINT, SessionMetrics, format_session_table
from gear_loop.report.recording import RecordedSession
from gear_loop.report.samples import SessionSamples
from gear_sim import contract as C
from gear_sim.analysis.section import PoincareSection


@dataclass
class Report:
    """What :func:`make_report` computed and wrote."""

    session: RecordedSession
    samples: SessionSamples
    metrics: SessionMetrics
    sections: dict[str, PoincareSection]
    latency: LatencyStats
    files: dict[str, Path]
    #: per recorded topic, whether every published message is in the file
    completeness: list[TopicCompleteness] = field(default_factory=list)

    @property
    def expected_samples(self) -> Optional[int]:
        """The plant samples the session ran (its ``max_samples``), None if the scenario does not say."""
        v = (self.session.scenario.get("plant") or {}).get("max_samples")
        return int(v) if isinstance(v, (int, float)) and v > 0 else None

    def count_text(self) -> str:
        """'N of M plant samples recorded (K missing)', or 'N samples, K missing' without a known M."""
        s = self.samples
        exp = self.expected_samples
        if s.state_every > 1:  # rows of every N-th sample: count those
            n = s.state_every
            of = "" if exp is None else f" of {(exp - 1) // n + 1}"
            return f"{s.state_rows}{of} plant state rows recorded (every {n}th sample of {len(s)}; {s.gaps} missing)"
        recorded = len(s) - s.gaps
        if exp is not None:
            return f"{recorded} of {exp} plant samples recorded ({max(exp - recorded, 0)} missing)"
        return f"{len(s)} samples, {s.gaps} missing"

    def summary_lines(self) -> list[str]:
        """The lines printed by ``gear-sim report``: settings, the metrics table, key figures."""
        s, m, lat = self.samples, self.metrics, self.latency
        p = m.plant_params
        c = m.config
        on = "never" if math.isinf(s.control_on_time) else f"{s.control_on_time:g}"
        missed = int(np.count_nonzero(s.unseen))
        lines = [f"session {self.session.path}: {self.count_text()} (h = {s.h:g}, t = {s.t[0]:g} .. {s.t[-1]:g}); "
                 f"omega = {p.omega:g} (band {band_of(p.omega)}); control on at t = {on} "
                 f"({s.control_on_source})"
                 + (f"; the controller missed {missed} measurement(s)" if missed else ""),
                 completeness_line(self.completeness),
                 f"controller: observer {c.observer}, beta = {c.gains[0]:g}/{c.gains[1]:g}/{c.gains[2]:g}; "
                 + ", ".join(f"{n} window t >= {w.window_start:g}" for n, w in m.windows.items()),
                 format_session_table(m)]
        lines += [f"warning: {w}" for w in m.warnings]
        if m.warnings:
            lines.append(f"warning: {UNSETTLED_HINT}")
        cm = m.controlled
        if cm is not None and cm.ptp_reduction is not None:
            lines.append(f"reduction (controlled vs uncontrolled segment): peak-to-peak {100 * cm.ptp_reduction:.1f} %, "
                         f"RMS about the mean {100 * cm.rms_vib_reduction:.1f} %; in mesh "
                         f"{100 * cm.baseline_mesh_fraction:.1f} % -> {100 * cm.mesh_fraction:.1f} %")
        st = lat.stats("source")
        if st.get("count"):
            rt = lat.stats("receive")
            lines.append(f"loop latency (y_k published -> v_k published, {st['count']} samples): median "
                         f"{st['p50_s'] * 1e6:.0f} us, p99 {st['p99_s'] * 1e6:.0f} us, max {st['max_s'] * 1e6:.0f} us; "
                         f"at the recorder: median {rt['p50_s'] * 1e6:.0f} us")
        d = lat.diagnostics
        if d:
            parts = []
            if "rate_hz_achieved" in d:
                parts.append(f"{d['rate_hz_achieved']:.0f} samples/s")
            if "rtt_p50_us" in d:
                parts.append(f"round trip p50 {d['rtt_p50_us']:.0f} us, p99 {d.get('rtt_p99_us', float('nan')):.0f} us")
            for key, label in (("deadline_misses", "deadline misses"), ("failsafe_samples", "fail-safe samples"),
                               ("controls_clamped", "clamped controls"), ("lost_answers", "lost answers")):
                if key in d:
                    parts.append(f"{label} {d[key]:.0f}")
            lines.append(f"plant's loop statistics (last {C.PLANT_DIAGNOSTICS.resolve()}): " + ", ".join(parts))
        return lines
