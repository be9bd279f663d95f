"""A whole report: load a session, compute its metrics, write figures, numbers and ``report.md``."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from gear_adrc.closed_loop import _json_safe, band_of
from gear_adrc.metrics import save_csv
from gear_loop.errors import ReportError
from gear_loop.report.figures import (plot_latency, plot_observer, plot_phase, plot_poincare, plot_segments,
                                      plot_time_history)
from gear_loop.report.completeness import topic_completeness
from gear_loop.report.latency import loop_latency
from gear_loop.report.markdown import write_markdown
from gear_loop.report.result import Report
from gear_loop.report.metrics import session_metrics
from gear_loop.report.recording import load_session
from gear_loop.report.samples import assemble_samples
from gear_loop.scenario import scenario_controller_config, scenario_plant_params
from gear_sim.analysis.section import sampled_poincare_section
from gear_sim.analysis.table import Column, write_table


def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    """Columns under ``header``, floats to 10 significant digits."""
    return write_table(path, [Column(h, c, ".10g" if np.asarray(c).dtype.kind == "f" else "r")
                              for h, c in zip(header, columns)])


def make_report(mcap_path: str | os.PathLike, out_dir: str | os.PathLike, *, omega: Optional[float] = None,
                settle: Optional[float] = None, control_on_time: Optional[float] = None, namespace: str = "",
                scenario_path: Optional[str | os.PathLike] = None, span: float = 40.0,
                log: Callable[[str], None] = lambda s: None, figures: bool = True) -> Report:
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
    figures : write the PNG figures (False: the numbers and ``report.md`` only).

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
                                       start=w.window_start, stop=w.stop, h=samples.h * samples.state_every)
                for name, w in metrics.windows.items()}
    lat = loop_latency(session, samples)
    files: dict[str, Path] = {}
    if figures:
        log("writing figures")
        title = (f"session {session.path.name}: ω = {plant.omega:g} (band {band_of(plant.omega)}), observer "
                 f"{config.observer}")
        w = metrics.windows
        files["time history"] = plot_time_history(samples, w, out / "time_history.png", title)
        files["phase diagram"] = plot_phase(samples, w, out / "phase.png", sections)
        files["Poincaré section"] = plot_poincare(sections, out / "poincare.png")
        files["uncontrolled against controlled"] = plot_segments(samples, w, metrics, out / "segments.png", span=span)
        extended = None
        if config.observer == "plain":
            extended = samples.result(np.ones(len(samples), bool), plant, config).extended_state()
        files["observer estimates against truth"] = plot_observer(samples, w, out / "observer.png",
                                                                  span=min(span, 20.0), extended=extended)
        files["loop latency"] = plot_latency(lat, out / "latency.png")
    files["samples"] = samples.save_npz(out / "samples.npz")
    completeness = topic_completeness(session)
    doc = metrics.to_dict()
    doc["session"] = str(session.path)
    doc["completeness"] = {c.topic: {k: v for k, v in vars(c).items() if k != "topic"} for c in completeness}
    doc["scenario"] = session.scenario
    doc["scenario_source"] = session.scenario_source
    doc["samples"] = {"n": len(samples), "h": samples.h, "state_every": samples.state_every,
                      "state_rows": samples.state_rows, "gaps": samples.gaps, "matched": samples.matched,
                      "controller_match": samples.controller_match,
                      "controller_missed": int(np.count_nonzero(samples.unseen)),
                      "control_on_time": samples.control_on_time, "control_on_source": samples.control_on_source}
    doc["latency"] = {"definition": "source time of v_k minus source time of y_k (s); receive: the same with "
                                    "the recorder's receive times",
                      "source": lat.stats("source"), "receive": lat.stats("receive"),
                      "plant_diagnostics": lat.diagnostics, "controller_diagnostics": lat.controller_diagnostics}
    files["metrics (JSON)"] = out / "metrics.json"
    files["metrics (JSON)"].write_text(json.dumps(_json_safe(doc), indent=2, default=str) + "\n")
    files["metrics (CSV)"] = save_csv(metrics.runs(), out / "metrics.csv")
    secs = list(sections.values())  # one per metrics window: never empty
    files["Poincaré points"] = _write_csv(
        out / "poincare.csv", ("segment", "n", "t", "u", "du"),
        [np.concatenate([[name] * len(s.n) for name, s in sections.items()])]
        + [np.concatenate([getattr(s, c) for s in secs]) for c in ("n", "t", "u", "du")])
    files["latency per sample"] = _write_csv(out / "latency.csv", ("k", "source_s", "receive_s"),
                                             (lat.k, lat.source_s, lat.receive_s))
    rep = Report(session, samples, metrics, sections, lat, files, completeness)
    rep.files["summary"] = write_markdown(rep, out / "report.md")
    return rep
