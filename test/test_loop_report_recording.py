"""gear_loop.report.recording: reading a recorded session's topics into arrays."""
from __future__ import annotations

import numpy as np
import pytest

from gear_loop.report import ReportError, load_session
from report_sessions import N, ONE_WORKER

pytestmark = ONE_WORKER  # report_sessions' fixtures: built once, by one worker


def test_independent_reader_sees_the_same_messages(offline):
    """rosbags (not our reader) decodes the file; the plant_state values agree with ours."""
    from rosbags.highlevel import AnyReader

    d, path, res = offline
    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == "/gear/plant_state"]
        rows = [r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages(connections=conns)]
    assert len(rows) == N + 1
    np.testing.assert_array_equal(np.array(rows)[:, 1], res.x1)


def test_not_an_mcap_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_text("hello")
    with pytest.raises(ReportError, match="x.mcap"):
        load_session(bad)
