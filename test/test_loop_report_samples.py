"""gear_loop.report.samples: one row per plant sample, on the right sample even when messages are lost."""
from __future__ import annotations

import numpy as np

from gear_loop.report import assemble_samples, load_session
from gear_sim.storage.reader import iter_messages, read_summary
from gear_sim.storage.writer import McapSessionWriter
from report_sessions import N, ON, ONE_WORKER

pytestmark = ONE_WORKER  # report_sessions' fixtures: built once, by one worker


def test_loaded_arrays_are_the_simulated_ones(offline, loaded):
    d, path, res = offline
    s = loaded[1]
    assert len(s) == N + 1 and s.gaps == 0
    for name in ("x1", "x2", "x3", "v", "y", "v_cmd", "z1", "z2", "z3"):
        np.testing.assert_array_equal(getattr(s, name), getattr(res, name), err_msg=name)
    np.testing.assert_allclose(s.t, res.t, rtol=0, atol=1e-12)
    assert s.control_on_time == ON and s.control_on_source == "scenario"
    # measurement noise: y differs from x1, so y really came from /gear/displacement
    assert np.max(np.abs(s.y - s.x1)) > 1e-5


def _copy_without(src, dst, drop):
    """Copy a recording message by message (raw CDR, times, sequence numbers), leaving out some."""
    summ = read_summary(src)
    w = McapSessionWriter(dst)
    ids = {t: w.add_channel(t, s.type_name, offered_qos_profiles=s.offered_qos_text) for t, s in summ.topics.items()}
    count = {t: 0 for t in ids}
    for m in iter_messages(src):
        count[m.topic] += 1
        if drop(m.topic, count[m.topic] - 1):
            continue
        w.write(ids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    return w.close()


def test_dropped_messages_leave_gaps_not_misalignment(small, tmp_path):
    d, path, res = small
    lost_ps = set(range(1000, 1010))
    lost_disp = set(range(2000, 2003))
    out = _copy_without(path, tmp_path / "lossy.mcap",
                        lambda topic, i: (topic == "/gear/plant_state" and i in lost_ps)
                        or (topic == "/gear/displacement" and i in lost_disp)
                        or (topic == "/gear/control" and i == 2500))
    s = assemble_samples(load_session(out, scenario_path=d / "scenario.yaml"))
    assert len(s) == len(res.t) and s.gaps == len(lost_ps)
    ok = np.isfinite(s.x1)
    np.testing.assert_array_equal(s.x1[ok], res.x1[ok])
    assert np.all(np.isnan(s.x1[sorted(lost_ps)]))
    assert np.all(np.isnan(s.y[sorted(lost_disp)]))
    have_y = np.isfinite(s.y)
    np.testing.assert_array_equal(s.y[have_y], res.y[have_y])   # y still on the right sample after the losses
    # v_cmd of sample 2500 still comes from the observer_state (same controller, same sample)
    np.testing.assert_array_equal(s.v_cmd[2400:2700], res.v_cmd[2400:2700])
