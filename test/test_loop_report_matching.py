"""gear_loop.report.matching: a controller that missed measurements is matched to its samples by time stamps."""
from __future__ import annotations

import numpy as np
import yaml

from gear_adrc.config import ControllerConfig
from gear_loop.report import assemble_samples, load_session, loop_latency
from gear_sim.params import GearParams
from gear_sim.storage.writer import McapSessionWriter
from report_sessions import OMEGA


def _write_missed_measurements_session(path, missed, n=4000, lat_ns=300_000, dt_ns=2_500_000, lagging=True):
    """A real-time-like session in which the controller never received the measurements of the
    samples in ``missed``, written message by message.  ``lagging``: as controllers before the
    observer's time followed the plant's sample numbers did (they skipped the sample: their clock
    then lags the plant's); else as the node does now (it predicts over the sample)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    from gear_adrc.controller import Controller
    from gear_sim.plant import GearPlant

    def arr(label, vals):
        m = Float64MultiArray(data=[float(v) for v in vals])
        m.layout.dim = [MultiArrayDimension(label=label, size=5, stride=5)]
        return serialize_message(m)

    plant = GearPlant(GearParams(omega=OMEGA))
    ctl = Controller(ControllerConfig(enable_time=10.0))
    w = McapSessionWriter(path)
    ids = {name: w.add_channel(topic, typ) for name, topic, typ in (
        ("d", "/gear/displacement", "std_msgs/msg/Float64"), ("c", "/gear/control", "std_msgs/msg/Float64"),
        ("p", "/gear/plant_state", "std_msgs/msg/Float64MultiArray"),
        ("o", "/gear/observer_state", "std_msgs/msg/Float64MultiArray"))}
    seq = {k: 0 for k in ids}

    def put(name, data, pub):
        seq[name] += 1
        w.write(ids[name], data, pub + 20_000, pub, seq[name])

    truth = []
    for k in range(n + 1):
        base = 1_700_000_000_000_000_000 + k * dt_ns
        y = plant.measure()
        put("d", serialize_message(Float64(data=y)), base)
        if k in missed:
            if not lagging:
                ctl.predict()
        else:
            v = ctl.step(y)
            put("c", serialize_message(Float64(data=v)), base + lat_ns)
            put("o", arr("t,z1,z2,z3,v", (ctl.t_last, *ctl.z, v)), base + lat_ns + 5_000)
        v_app = ctl.v                      # real time: the plant holds the newest control it has
        put("p", arr("t,x1,x2,x3,v", (plant.t, plant.x1, plant.x2, plant.disturbance(), v_app)), base + 2_000_000)
        truth.append((plant.t, plant.x1))
        plant.step(v_app)
    w.close()
    return np.array(truth)


def test_a_controller_that_missed_measurements_is_matched_by_time_stamps(tmp_path):
    from gear_loop.evaluate import evaluate_recording

    missed = {700, 701, 2300}
    path = tmp_path / "missed.mcap"
    _write_missed_measurements_session(path, missed)
    scn = tmp_path / "scenario.yaml"
    scn.write_text(yaml.safe_dump({"plant": {"omega": OMEGA, "h": 0.01}, "controller": {"enable_time": 10.0},
                                   "control_on_time": 10.0}))
    session = load_session(path)
    s = assemble_samples(session)
    assert sorted(np.flatnonzero(s.unseen)) == sorted(missed)
    assert "corrected by the time stamps" in s.controller_match
    assert np.all(np.isnan(s.z1[sorted(missed)])) and np.isfinite(s.z1).sum() == len(s) - len(missed)
    # estimates after the misses are on their true samples: z1 (predicting x1 at t_{k+1}) is within
    # 1e-4 of it once the observer has recovered (a shift by one sample would be ~ h |u'| ~ 1e-2)
    after = np.arange(len(s) - 1) > 2600
    assert np.max(np.abs(s.z1[:-1][after] - s.x1[1:][after])) < 1e-4
    lat = loop_latency(session, s)
    np.testing.assert_allclose(lat.source_s, 3e-4, atol=1e-9)
    assert len(lat.k) == len(s) - len(missed)
    # the re-run predicts over what the recorded controller never saw (as today's node does); that
    # lagging controller skipped those samples instead, so only the estimates before them agree
    ev = evaluate_recording(path, {}, feed="commanded")
    assert ev.meta["controller_missed"] == 3


def test_a_controller_that_predicted_over_missed_measurements_is_reproduced_exactly(tmp_path):
    from gear_loop.evaluate import evaluate_recording

    missed = {700, 701, 2300}
    path = tmp_path / "missed.mcap"
    _write_missed_measurements_session(path, missed, lagging=False)
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({"plant": {"omega": OMEGA, "h": 0.01},
                                                            "controller": {"enable_time": 10.0},
                                                            "control_on_time": 10.0}))
    s = assemble_samples(load_session(path))
    assert s.controller_match == "t column"  # its times are the plant's: nothing to correct
    assert sorted(np.flatnonzero(s.unseen)) == sorted(missed)
    ev = evaluate_recording(path, {}, feed="commanded")
    assert ev.meta["controller_missed"] == 3
    assert ev.reproduction_max_abs == (0.0, 0.0, 0.0)


def test_a_controller_behind_the_plant_that_predicted_over_missed_measurements_keeps_its_rows(tmp_path):
    """The controller missed measurements and answers two samples late (a backlog, as after a stall):
    its observer_state rows are published after the plant's next displacements, so matching them by time
    stamps would put each two samples late.  Its t column follows the plant's sample numbers (the missed
    samples are jumps in it): the rows stay where their t says (shifted rows would make the re-run of
    the observer disagree with every row after the first missed measurement)."""
    from gear_loop.evaluate import evaluate_recording

    missed = {700, 701, 2300}
    path = tmp_path / "missed.mcap"
    dt_ns = 2_500_000
    _write_missed_measurements_session(path, missed, lat_ns=2 * dt_ns + 300_000, dt_ns=dt_ns, lagging=False)
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({"plant": {"omega": OMEGA, "h": 0.01},
                                                            "controller": {"enable_time": 10.0},
                                                            "control_on_time": 10.0}))
    s = assemble_samples(load_session(path))
    assert s.controller_match == "t column", s.controller_match
    assert sorted(np.flatnonzero(s.unseen)) == sorted(missed)
    after = np.arange(len(s) - 1) > 2600
    assert np.max(np.abs(s.z1[:-1][after] - s.x1[1:][after])) < 1e-4
    ev = evaluate_recording(path, {}, feed="commanded")
    assert ev.reproduction_max_abs == (0.0, 0.0, 0.0)
