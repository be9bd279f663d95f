"""Per-topic completeness of a recording, from the publishers' sequence numbers."""
from __future__ import annotations

import yaml

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_loop.report import load_session, make_report
from gear_loop.report.completeness import completeness_line, topic_completeness
from gear_sim import contract as C
from gear_sim.params import GearParams

from offline_session import write_offline_session


def _session(tmp_path, drop=None):
    res = simulate(GearParams(omega=1.6), ControllerConfig(), 1500, control_on_time=5.0)
    path = write_offline_session(res, tmp_path / "session.mcap", drop=drop)
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({
        "scenario": "t", "control_on_time": 5.0, "plant": {"omega": 1.6, "h": 0.01, "max_samples": 1500},
        "controller": {"h": 0.01}}))
    return path


def test_a_complete_recording_says_so(tmp_path):
    items = topic_completeness(load_session(_session(tmp_path)))
    assert [c.topic for c in items][:5] == [C.DISPLACEMENT.resolve(), C.CONTROL.resolve(), C.PLANT_STATE.resolve(),
                                            C.OBSERVER_STATE.resolve(), C.CLOCK_TOPIC.resolve()]
    assert all(c.missing == 0 and c.gaps == () and c.published == c.recorded for c in items)
    assert completeness_line(items).startswith("recording complete")


def test_a_lost_start_and_a_gap_on_the_controller_topics_are_named(tmp_path):
    """As in a real-time session whose recorder found the controller late: the file starts at
    sequence 562 on /gear/control, and a stall lost three more in the middle."""
    lost = set(range(561)) | {900, 901, 902}
    path = _session(tmp_path, drop={"control": lost, "observer_state": set(range(561))})
    items = {c.topic: c for c in topic_completeness(load_session(path))}
    ctl = items[C.CONTROL.resolve()]
    assert (ctl.recorded, ctl.published, ctl.missing) == (1501 - 564, 1501, 564)
    assert ctl.gaps == ((1, 561), (901, 903))
    obs = items[C.OBSERVER_STATE.resolve()]
    assert obs.missing == 561 and obs.gaps == ((1, 561),)
    assert items[C.DISPLACEMENT.resolve()].missing == 0
    (tmp_path / "report").mkdir()
    rep = make_report(path, tmp_path / "report")
    line = rep.summary_lines()[1]
    assert line.startswith("recording INCOMPLETE: ")
    assert "/gear/control: 564 of 1501 missing (sequence 1-561, 901-903)" in line
    assert "/gear/observer_state: 561 of 1501 missing (sequence 1-561)" in line
    assert "/gear/displacement" not in line
    assert "recording INCOMPLETE" in (tmp_path / "report" / "report.md").read_text()
    doc = __import__("json").loads((tmp_path / "report" / "metrics.json").read_text())
    assert doc["completeness"][C.CONTROL.resolve()]["gaps"] == [[1, 561], [901, 903]]
