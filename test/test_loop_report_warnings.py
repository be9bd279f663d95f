"""A report warns, and marks report.md and metrics.json, when its windows cannot give settled numbers.

Settled: each metrics window starts at least the settling time 3/xi after its
segment begins (the start, or the switch-on) and holds at least 5 forcing
periods.  The recorded sessions are those of report_sessions.py.
"""
from __future__ import annotations

import json
import math

import pytest

from gear_loop.report import make_report
from gear_loop.report.metrics import (MIN_FORCING_PERIODS, UNSETTLED_HINT, SegmentWindow, settling_time,
                                      window_warnings)
from gear_sim.params import GearParams
from report_sessions import ONE_WORKER

pytestmark = ONE_WORKER

H = 0.01


def test_the_main_jobs_windows_are_settled():
    """band 4, 300 time units, control on at 100: windows from t = 50 and t = 200 (the session's defaults)."""
    p = GearParams(omega=1.6)
    assert settling_time(p) == pytest.approx(50.0)
    windows = {"uncontrolled": SegmentWindow("uncontrolled", 0.0, 100.0 - H, 50.0),
               "controlled": SegmentWindow("controlled", 100.0, 300.0, 200.0)}
    assert window_warnings(windows, p, H) == []


def test_a_window_too_early_or_too_short_is_named():
    p = GearParams(omega=1.6)
    # the controlled window begins 49 after the switch-on: the transient is still in it
    w = {"controlled": SegmentWindow("controlled", 100.0, 300.0, 149.0)}
    (msg,) = window_warnings(w, p, H)
    assert msg.startswith("the controlled window (t >= 149) starts 49 time units after the control switched on")
    assert "settling time 3/xi = 50" in msg
    # settled, but only 4 forcing periods long
    period = 2 * math.pi / 1.6
    w = {"uncontrolled": SegmentWindow("uncontrolled", 0.0, 60.0 + 4 * period, 60.0)}
    (msg,) = window_warnings(w, p, H)
    assert "holds 4.0 forcing periods" in msg and f"fewer than {MIN_FORCING_PERIODS:g}" in msg
    assert window_warnings({"x": SegmentWindow("x", 0.0, 500.0, 400.0)}, GearParams(xi=0.0), H)  # never settles


def test_a_short_session_report_is_marked(small, tmp_path):
    """30 time units, control on at 15 (report_sessions.small): both windows 7.5 long, from 7.5 after their start."""
    _, path, _ = small
    rep = make_report(path, tmp_path)
    warnings = rep.metrics.warnings
    assert len(warnings) == 4, warnings  # each window: too early and too short
    printed = [line for line in rep.summary_lines() if line.startswith("warning: ")]
    assert printed == [f"warning: {w}" for w in warnings] + [f"warning: {UNSETTLED_HINT}"]
    md = (tmp_path / "report.md").read_text()
    assert "## Warning: the metrics are not settled" in md
    assert md.index("## Warning") < md.index("## Metrics")
    assert all(f"- {w}." in md for w in warnings)
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["warnings"] == warnings


def test_only_the_unsettled_window_is_named(offline, tmp_path):
    """200 time units, control on at 50: the controlled window (from 125) is settled, the uncontrolled one
    (from 25) is not."""
    _, path, _ = offline
    rep = make_report(path, tmp_path)
    assert [w for w in rep.metrics.warnings if w.startswith("the controlled")] == []
    uncontrolled = [w for w in rep.metrics.warnings if w.startswith("the uncontrolled")]
    assert uncontrolled == ["the uncontrolled window (t >= 25) starts 25 time units after the start (t = 0), less "
                            "than the settling time 3/xi = 50: its metrics still hold the transient"]
    assert "## Warning" in (tmp_path / "report.md").read_text()
