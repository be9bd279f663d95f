"""A whole report: load a session, compute its metrics, write figures, numbers and ``report.md``."""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from gear_adrc.closed_loop import _json_safe, band_of
from gear_adrc.metrics import save_csv
from gear_loop.errors import ReportError
from gear_loop.report.figures import (plot_latency, plot_observer, plot_phase, plot_poincare, plot_segments,
                                      plot_time_history)
from gear_loop.report.latency import LatencyStats, loop_latency
from gear_loop.report.markdown import write_markdown
from gear_loop.report.metrics import SessionMetrics, format_session_table, session_metrics
from gear_loop.report.recording import RecordedSession, load_session
from gear_loop.report.samples import SessionSamples, assemble_samples
from gear_loop.scenario import scenario_controller_config, scenario_plant_params
from gear_sim import contract as C
from gear_sim.analysis.section import PoincareSection, sampled_poincare_section


@dataclass
class Report:
    """What :func:`make_report` computed and wrote."""

    session: RecordedSession
    samples: SessionSamples
    metrics: SessionMetrics
    sections: dict[str, PoincareSection]
    latency: LatencyStats
    files: dict[str, Path]

    @property
    def expected_samples(self) -> Optional[int]:
        """The plant samples the session ran (its ``max_samples``), None if the scenario does not say."""
        v = (self.session.scenario.get("plant") or {}).get("max_samples")
        return int(v) if isinstance(v, (int, float)) and v > 0 else None

    def count_text(self) -> str:
        """'N of M plant samples recorded (K missing)', or 'N samples, K missing' without a known M."""
        s = self.samples
        recorded = len(s) - s.gaps
        exp = self.expected_samples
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
                 f"controller: observer {c.observer}, beta = {c.gains[0]:g}/{c.gains[1]:g}/{c.gains[2]:g}; "
                 + ", ".join(f"{n} window t >= {w.window_start:g}" for n, w in m.windows.items()),
                 format_session_table(m)]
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


def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{x:.10g}" if isinstance(x, (float, np.floating)) else x for x in row])
    return path


def make_report(mcap_path: str | os.PathLike, out_dir: str | os.PathLike, *, omega: Optional[float] = None,
                settle: Optional[float] = None, control_on_time: Optional[float] = None, namespace: str = "",
                scenario_path: Optional[str | os.PathLike] = None, span: float = 40.0,
                log: Callable[[str], None] = lambda s: None) -> Report:
    """Load a session, compute its metrics, write figures, numbers and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    mcap_path : the recorded session.
    out_dir : an existing, writable folder.
    omega : mesh frequency (default: the scenario's).
    settle : time units skipped at the start of each segment (default: half of it).
    control_on_time : time the control switched on (default: the scenario's, else the first non-zero control).
    namespace : the loop's namespace.
    scenario_path : a scenario YAML instead of the one found beside / in the recording.
    span : time units shown in the zoomed figures.
    log : where progress lines go.

    Files written: ``time_history.png``, ``phase.png``, ``poincare.png``,
    ``segments.png``, ``observer.png``, ``latency.png``; ``samples.npz`` (every
    per-sample array), ``metrics.json``, ``metrics.csv``, ``poincare.csv``,
    ``latency.csv``; ``report.md``.
    """
    out = Path(out_dir)
    log(f"reading {mcap_path}")
    session = load_session(mcap_path, namespace=namespace, scenario_path=scenario_path)
    plant = scenario_plant_params(session.scenario, omega)
    config = scenario_controller_config(session.scenario)
    samples = assemble_samples(session, control_on_time=control_on_time)
    if len(samples) < 4:
        raise ReportError(f"{session.path}: only {len(samples)} plant sample(s) recorded")
    log(f"{len(samples)} samples; computing metrics")
    metrics = session_metrics(samples, plant, config, settle=settle)
    if not metrics.windows:
        raise ReportError(f"{session.path}: no segment of 2 samples or more")
    sections = {name: sampled_poincare_section(samples.t, samples.x1, samples.x2, plant.omega,
                                       start=w.window_start, stop=w.stop, h=samples.h)
                for name, w in metrics.windows.items()}
    lat = loop_latency(session, samples)
    files: dict[str, Path] = {}
    log("writing figures")
    title = (f"session {session.path.name}: ω = {plant.omega:g} (band {band_of(plant.omega)}), observer "
             f"{config.observer}")
    files["time history"] = plot_time_history(samples, metrics.windows, out / "time_history.png", title)
    files["phase diagram"] = plot_phase(samples, metrics.windows, out / "phase.png", sections)
    files["Poincaré section"] = plot_poincare(sections, out / "poincare.png")
    files["uncontrolled against controlled"] = plot_segments(samples, metrics.windows, metrics,
                                                             out / "segments.png", span=span)
    extended = None
    if config.observer == "plain":
        extended = samples.result(np.ones(len(samples), bool), plant, config).extended_state()
    files["observer estimates against truth"] = plot_observer(samples, metrics.windows, out / "observer.png",
                                                              span=min(span, 20.0), extended=extended)
    files["loop latency"] = plot_latency(lat, out / "latency.png")
    files["samples"] = samples.save_npz(out / "samples.npz")
    doc = metrics.to_dict()
    doc["session"] = str(session.path)
    doc["scenario"] = session.scenario
    doc["scenario_source"] = session.scenario_source
    doc["samples"] = {"n": len(samples), "h": samples.h, "gaps": samples.gaps, "matched": samples.matched,
                      "controller_match": samples.controller_match,
                      "controller_missed": int(np.count_nonzero(samples.unseen)),
                      "control_on_time": samples.control_on_time, "control_on_source": samples.control_on_source}
    doc["latency"] = {"definition": "source time of v_k minus source time of y_k (s); receive: the same with "
                                    "the recorder's receive times",
                      "source": lat.stats("source"), "receive": lat.stats("receive"),
                      "plant_diagnostics": lat.diagnostics, "controller_diagnostics": lat.controller_diagnostics}
    files["metrics (JSON)"] = out / "metrics.json"
    files["metrics (JSON)"].write_text(json.dumps(_json_safe(doc), indent=2, default=str) + "\n")
    runs = metrics.runs()
    files["metrics (CSV)"] = save_csv(runs, out / "metrics.csv")
    pc_rows = [(name, s) for name, s in sections.items()]
    files["Poincaré points"] = _write_csv(
        out / "poincare.csv", ("segment", "n", "t", "u", "du"),
        (np.concatenate([[name] * len(s.n) for name, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.n for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.t for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.u for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.du for _, s in pc_rows]) if pc_rows else []))
    files["latency per sample"] = _write_csv(out / "latency.csv", ("k", "source_s", "receive_s"),
                                             (lat.k, lat.source_s, lat.receive_s))
    rep = Report(session, samples, metrics, sections, lat, files)
    rep.files["summary"] = write_markdown(rep, out / "report.md")
    return rep
