"""gear_loop.session.run: keeping the recording (a killed recorder's .part is recovered) and reporting it."""
from __future__ import annotations

import argparse

import numpy as np
import pytest
import yaml

from gear_loop.session.plan import plan_from_args
from gear_loop.session.run import keep_recording, report_lines
from gear_sim.cli.common import UsageError


def test_a_cut_off_recording_is_recovered_and_reported(tmp_path, scenario):
    """The recorder killed: its .part is turned into session.mcap, and the report reads it."""
    from gear_adrc.closed_loop import simulate
    from gear_adrc.config import ControllerConfig
    from gear_sim.params import GearParams
    from gear_sim.storage.writer import McapSessionWriter
    from offline_session import write_offline_session
    from gear_sim.storage.reader import iter_messages, read_summary

    res = simulate(GearParams(omega=1.6), ControllerConfig(), 2000, control_on_time=10.0)
    full = write_offline_session(res, tmp_path / "full.mcap")
    out = tmp_path / "sess"
    out.mkdir()
    # copy the messages into session.mcap.part and stop without a summary, as a killed recorder does
    summ = read_summary(full)
    w = McapSessionWriter(out / "session.mcap")
    ids = {t: w.add_channel(t, s.type_name) for t, s in summ.topics.items()}
    for m in iter_messages(full):
        w.write(ids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    w.abort()
    assert (out / "session.mcap.part").is_file() and not (out / "session.mcap").exists()
    args = argparse.Namespace(scenario=str(scenario), duration=20.0, control_on="10", lockstep=True,
                                realtime=False, rate=None, plant_sets=[], ctl_sets=[], domain_id=120, out=str(out),
                                timeout=None, stop_timeout=10.0, no_report=False)
    with pytest.raises(UsageError, match="already holds session.mcap.part"):
        plan_from_args(args)
    plan = plan_from_args(argparse.Namespace(**{**vars(args), "out": str(tmp_path / "other")}))
    plan.out = out
    (out / "scenario.yaml").write_text(yaml.safe_dump(plan.scenario_record()))
    said, problems = [], []
    mcap = keep_recording(plan, said.append, problems)
    assert mcap == out / "session.mcap" and problems == []
    assert any("recovering" in s for s in said)
    lines = report_lines(plan, mcap, said.append, problems)
    assert problems == [] and any("controlled" in s for s in lines)
    rep = np.load(out / "report" / "samples.npz")
    np.testing.assert_array_equal(rep["x1"], res.x1)
