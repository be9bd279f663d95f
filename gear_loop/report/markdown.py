"""``report.md``: a short Markdown summary of a report."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from gear_adrc.closed_loop import band_of
from gear_loop.report.completeness import completeness_line
from gear_loop.report.metrics import UNSETTLED_HINT
from gear_adrc.metrics import RunMetrics
from gear_sim import contract as C

if TYPE_CHECKING:
    from gear_loop.report.result import Report


def write_markdown(report: Report, path: str | os.PathLike) -> Path:
    """A short Markdown summary: the session, the metrics of both segments, latency, the figures."""
    s, m, lat = report.samples, report.metrics, report.latency
    scn = report.session.scenario
    p = m.plant_params
    lines = [f"# Session report: {report.session.path.name}", ""]
    lines.append(f"- scenario: {scn.get('scenario', '-')} ({report.session.scenario_source or 'no scenario record'})")
    if scn.get("mode"):
        realtime = scn.get("mode") == "realtime" and isinstance(scn.get("rate_hz"), (int, float))
        lines.append(f"- mode: {scn.get('mode')}" + (f", {scn['rate_hz']:g} samples per second" if realtime else ""))
    lines.append(f"- plant: omega = {p.omega:g} (band {band_of(p.omega)}), xi = {p.xi:g}, k1 = {p.k1:g}, "
                 f"fe = {p.fe:g}, fav = {p.fav:g}")
    c = m.config
    lines.append(f"- controller: observer `{c.observer}`, h = {c.h:g}, beta = {c.gains[0]:g} / {c.gains[1]:g} / "
                 f"{c.gains[2]:g}")
    on = "never" if math.isinf(s.control_on_time) else f"t = {s.control_on_time:g}"
    lines.append(f"- {report.count_text()}, t = {s.t[0]:g} .. {s.t[-1]:g}; control on at {on} "
                 f"({s.control_on_source})")
    lines.append(f"- {completeness_line(report.completeness)}")
    lines.append("- messages matched per sample: " + ", ".join(f"{k} {v}" for k, v in s.matched.items())
                 + f"; controller messages matched by the {s.controller_match}")
    if np.any(s.unseen):
        lines.append(f"- the controller never received {int(np.count_nonzero(s.unseen))} measurement(s) "
                     f"(it fell behind the loop topic's history)")
    if m.warnings:
        lines += ["", "## Warning: the metrics are not settled", ""] + [f"- {w}." for w in m.warnings]
        lines += ["", f"{UNSETTLED_HINT[0].upper()}{UNSETTLED_HINT[1:]}."]
    lines += ["", "## Metrics", "",
              "| | " + " | ".join(n for n in m.windows) + " |",
              "|---|" + "---|" * len(m.windows)]

    def row(label: str, fn: Callable[[RunMetrics], str]) -> str:
        return f"| {label} | " + " | ".join(fn(getattr(m, n)) for n in m.windows) + " |"

    lines += [
        row("metrics window", lambda r: f"t = {r.settle_time:g} .. {r.duration:g} ({r.n_window} samples)"),
        row("u mean", lambda r: f"{r.u_mean:.4f}"),
        row("u min / max", lambda r: f"{r.u_min:.4f} / {r.u_max:.4f}"),
        row("u peak-to-peak", lambda r: f"{r.u_ptp:.4f}"),
        row("u RMS (about the mean)", lambda r: f"{r.u_rms:.4f} ({r.u_rms_vib:.5f})"),
        row("time in mesh (u > 1)", lambda r: f"{100 * r.mesh_fraction:.1f} %"),
        row("tooth separations", lambda r: f"{r.separations}"),
        row("back-side impacts", lambda r: f"{r.backside_impacts}"),
        row("v RMS / max", lambda r: f"{r.v_rms:.4f} / {r.v_max_abs:.4f}"),
        row("max \\|z1-x1\\|, \\|z2-x2\\|, \\|z3-x3\\|",
            lambda r: ", ".join(f"{e:.2e}" for e in r.err_max)),
        row("RMS \\|z_i-x_i\\|", lambda r: ", ".join(f"{e:.2e}" for e in r.err_rms)),
    ]
    cm = m.controlled
    if cm is not None and cm.ptp_reduction is not None:
        lines += ["", f"Controlled against uncontrolled segment: peak-to-peak {100 * cm.ptp_reduction:.1f} % smaller, "
                      f"RMS about the mean {100 * cm.rms_vib_reduction:.1f} % smaller."]
    st = lat.stats("source")
    lines += ["", "## Loop latency", ""]
    if st.get("count"):
        rt = lat.stats("receive")
        lines += [f"Per sample, the source time of v_k minus that of y_k (plant publishes y_k -> DDS -> "
                  f"controller -> v_k published), {st['count']} samples: median {st['p50_s'] * 1e6:.0f} µs, "
                  f"p95 {st['p95_s'] * 1e6:.0f} µs, p99 {st['p99_s'] * 1e6:.0f} µs, max {st['max_s'] * 1e6:.0f} µs. "
                  f"The same from the recorder's receive times: median {rt['p50_s'] * 1e6:.0f} µs, "
                  f"p99 {rt['p99_s'] * 1e6:.0f} µs."]
    else:
        lines.append("No control message could be matched to its displacement.")
    if lat.diagnostics:
        lines += ["", f"Last plant diagnostics ({C.PLANT_DIAGNOSTICS.resolve()}): "
                  + ", ".join(f"{k} = {v:g}" for k, v in lat.diagnostics.items())]
    if lat.controller_diagnostics:
        lines += ["", "Last controller diagnostics: "
                  + ", ".join(f"{k} = {v:g}" for k, v in lat.controller_diagnostics.items())]
    lines += ["", "## Figures", ""]
    for key, f in report.files.items():
        if f.suffix == ".png":
            lines.append(f"- {key}: ![{key}]({f.name})")
    lines += ["", "Numbers beside the figures: " + ", ".join(f"`{f.name}`" for f in report.files.values()
                                                           if f.suffix != ".png") + "."]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
