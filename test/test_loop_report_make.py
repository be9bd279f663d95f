"""gear_loop.report.make: the whole report of a recorded session, its metrics, figures and numbers.

The file is written with the recording package's writer from
gear_adrc.closed_loop.simulate (report_sessions.py), so every number in it is
known: the report's metrics must equal gear_adrc.metrics.compute_metrics on
the same arrays.  The real ROS session is covered by test_loop_session.py.
"""
from __future__ import annotations

import json

import numpy as np

from gear_adrc.metrics import compute_metrics
from report_sessions import N, ON, ONE_WORKER

pytestmark = ONE_WORKER  # report_sessions' fixtures: built once, by one worker


def _segment(res, mask):
    from gear_adrc.closed_loop import ClosedLoopResult, COLUMNS
    return ClosedLoopResult(plant_params=res.plant_params, config=res.config, control_on_time=res.control_on_time,
                            **{c: getattr(res, c)[mask] for c in COLUMNS})


def test_report_metrics_equal_those_from_the_arrays(offline, report):
    d, path, res = offline
    tmp_path, rep = report
    m = rep.metrics
    # the same computation by hand on the simulated arrays: segments, windows = second half
    uc_mask = res.t < ON - 1e-9
    c_mask = ~uc_mask
    uc = compute_metrics(_segment(res, uc_mask), ON / 2)
    c = compute_metrics(_segment(res, c_mask), ON + (res.t[-1] - ON) / 2)
    for field in ("u_mean", "u_rms", "u_rms_vib", "u_min", "u_max", "u_ptp", "mesh_fraction", "separations",
                  "backside_impacts", "v_rms", "v_max_abs", "err_max", "err_rms", "n_window"):
        assert getattr(m.uncontrolled, field) == getattr(uc, field), field
        assert getattr(m.controlled, field) == getattr(c, field), field
    assert m.controlled.ptp_ratio == c.u_ptp / uc.u_ptp
    assert m.controlled.rms_vib_ratio == c.u_rms_vib / uc.u_rms_vib
    # band 4 without control separates; with control the teeth stay in mesh
    assert m.uncontrolled.separations > 0 and m.uncontrolled.mesh_fraction < 0.9
    assert m.controlled.mesh_fraction == 1.0 and m.controlled.ptp_reduction > 0.9
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["controlled"]["u_ptp"] == c.u_ptp
    assert doc["samples"]["n"] == N + 1


def test_report_writes_every_figure_and_number(offline, report):
    d, path, res = offline
    tmp_path, rep = report
    for name in ("time_history", "phase", "poincare", "segments", "observer", "latency"):
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000, name
    z = np.load(tmp_path / "samples.npz")
    np.testing.assert_array_equal(z["x1"], res.x1)
    md = (tmp_path / "report.md").read_text()
    assert f"{rep.metrics.controlled.u_ptp:.4f}" in md and "![loop latency](latency.png)" in md
    pc = np.genfromtxt(tmp_path / "poincare.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert len(pc) == sum(len(s.n) for s in rep.sections.values()) > 0
