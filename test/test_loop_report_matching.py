"""gear_loop.report.matching: a controller that missed measurements is matched to its samples by time stamps."""
from __future__ import annotations

import numpy as np
import yaml

from gear_adrc.config import ControllerConfig
from gear_loop.report import assemble_samples, load_session, loop_latency
from gear_sim.params import GearParams
from gear_sim.storage.writer import McapSessionWriter
from report_sessions import OMEGA


def _write_missed_measurements_session(path, missed, n=4000, lat_ns=300_000, dt_ns=2_500_000, lagging=True,
                                       state_every=1, controls=None):
    """A real-time-like session in which the controller never received the measurements of the
    samples in ``missed``, written message by message.  ``lagging``: as controllers before the
    observer's time followed the plant's sample numbers did (they skipped the sample: their clock
    then lags the plant's); else as the node does now (it predicts over the sample).
    ``state_every`` N > 1: as the nodes with ``state_publish_every`` N (plant_state of the samples
    k % N == 0, after y_{k+1}; observer_state where (k + 1) % N == 0).  ``controls``: a dict that
    gets sample -> control published."""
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
    pending = []  # a state row waiting for the next displacement
    for k in range(n + 1):
        base = 1_700_000_000_000_000_000 + k * dt_ns
        y = plant.measure()
        put("d", serialize_message(Float64(data=y)), base)
        for row, pub in pending:
            put("p", row, pub)
        pending.clear()
        if k in missed:
            if not lagging:
                ctl.predict()
        else:
            v = ctl.step(y)
            put("c", serialize_message(Float64(data=v)), base + lat_ns)
            if controls is not None:
                controls[k] = v
            if state_every == 1 or (k + 1) % state_every == 0:
                put("o", arr("t,z1,z2,z3,v", (ctl.t_last, *ctl.z, v)), base + lat_ns + 5_000)
        v_app = ctl.v                      # real time: the plant holds the newest control it has
        row = arr("t,x1,x2,x3,v", (plant.t, plant.x1, plant.x2, plant.disturbance(), v_app))
        if state_every == 1:
            put("p", row, base + 2_000_000)
        elif k % state_every == 0:  # after y_{k+1}, which the next sample writes at base + dt_ns
            pending.append((row, base + dt_ns + 1_000))
        truth.append((plant.t, plant.x1))
        plant.step(v_app)
    for row, pub in pending:
        put("p", row, pub)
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


def test_row_spacing_is_the_step_of_a_topic_published_every_nth_sample():
    from gear_loop.report.matching import row_spacing

    assert row_spacing(np.arange(0, 100, 10)) == 10
    assert row_spacing(np.array([0, 10, 30, 40, 70])) == 10  # rows lost on the way
    assert row_spacing(np.array([3, 4, 6, 9])) == 1 and row_spacing(np.array([5])) == 1
    assert row_spacing(np.array([9, 19, 19, 29])) == 10  # a re-sent row


def test_state_every_nth_sample_with_missed_measurements_matches_what_can_be_told(tmp_path):
    """The nodes with state_publish_every 10, a controller that predicted over measurements it never
    got: every displacement on its sample, each recorded estimate on its sample, the controls on theirs
    where the anchors (the observer_state after each control) tell it, none on a wrong one, and the
    skipped samples on the estimates' grid counted unseen."""
    from gear_loop.evaluate import evaluate_recording

    missed, every, n = {700, 701, 1009, 2300}, 10, 4000
    path = tmp_path / "thin.mcap"
    controls: dict = {}
    truth = _write_missed_measurements_session(path, missed, n=n, lagging=False, state_every=every,
                                               controls=controls)
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({"plant": {"omega": OMEGA, "h": 0.01},
                                                            "controller": {"enable_time": 10.0},
                                                            "control_on_time": 10.0}))
    session = load_session(path)
    s = assemble_samples(session)
    k = s.k
    assert s.state_every == every and s.gaps == 0 and s.state_rows == n // every + 1
    grid = k % every == 0
    assert np.array_equal(np.isfinite(s.x1), grid)
    np.testing.assert_array_equal(s.x1[grid], truth[::every, 1])
    assert np.isfinite(s.y).all()
    np.testing.assert_array_equal(s.y[grid], s.x1[grid])  # no noise: y_k = x1(t_k), on its sample
    assert sorted(np.flatnonzero(s.unseen)) == [1009]  # 699+10 .. skipped on the estimates' grid
    # the controls: where placed, on the right sample; placed for every sample but in the windows
    # between two anchors with a skipped measurement (702..708, 1000..1018 but 1009, 2300..2308 but 2300)
    placed = np.isfinite(s.v_cmd)
    want = np.array([controls.get(int(j), np.nan) for j in k])
    np.testing.assert_array_equal(s.v_cmd[placed], want[placed])
    unknown = {*range(702, 709), *range(1000, 1019), *range(2301, 2309)} - missed
    assert set(np.flatnonzero(~placed)) == unknown | missed
    lat = loop_latency(session, s)
    assert len(lat.k) == len(controls) - len(unknown)
    np.testing.assert_allclose(lat.source_s, 3e-4, atol=1e-9)
    ev = evaluate_recording(path, {}, feed="commanded")
    assert ev.meta["controller_missed"] == 1


def test_a_report_of_an_offline_run_with_the_state_every_nth_sample_has_its_numbers(tmp_path):
    """The offline session writer with state_every: the report's rows and metrics from every 5th sample."""
    from gear_adrc.closed_loop import simulate
    from gear_loop.report import make_report
    from offline_session import write_offline_session

    res = simulate(GearParams(omega=OMEGA), ControllerConfig(), 6000, control_on_time=20.0)
    path = write_offline_session(res, tmp_path / "session.mcap", state_every=5, drop={"plant_state": {3000}})
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({"plant": {"omega": OMEGA, "h": 0.01},
                                                            "control_on_time": 20.0, "controller": {"h": 0.01}}))
    (tmp_path / "report").mkdir()
    rep = make_report(path, tmp_path / "report", figures=False)
    s = rep.samples
    assert s.state_every == 5 and s.gaps == 1 and s.state_rows == 6001 // 5
    assert rep.count_text() == f"{6001 // 5} plant state rows recorded (every 5th sample of 6001; 1 missing)"
    grid = (s.k % 5 == 0) & (s.k != 3000)
    np.testing.assert_array_equal(s.x1[grid], res.x1[s.k[grid]])
    np.testing.assert_array_equal(s.y, res.y[s.k])
    np.testing.assert_array_equal(s.v_cmd, res.v_cmd[s.k])
    est = (s.k + 1) % 5 == 0
    np.testing.assert_array_equal(s.z3[est], res.z3[s.k[est]])
    w = (s.t >= rep.metrics.windows["controlled"].window_start - 1e-9) & grid
    assert rep.metrics.controlled.u_ptp == float(np.ptp(s.x1[w]))
