"""gear-sim report on real MCAP files written from an offline closed-loop run (real CDR messages).

The file is written with the recording package's writer from
gear_adrc.closed_loop.simulate, so every number in it is known: the report's
metrics must equal gear_adrc.metrics.compute_metrics on the same arrays.
The real ROS session is covered by test_session.py.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_adrc.metrics import compute_metrics
from gear_sim.params import GearParams
from gear_sim.recording.reader import iter_messages, read_summary
from gear_sim.recording.writer import McapSessionWriter
from gear_loop import report as reporting
from gear_loop.report import ReportError, assemble_samples, load_session, make_report
from gear_sim.analysis.section import sampled_poincare_section
from offline_session import write_offline_session

OMEGA = 1.6
ON = 50.0
N = 20000         # 200 time units: uncontrolled 0..50, controlled 50..200


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """(folder, mcap path, ClosedLoopResult) of a band-4 run with the control on at t = 40."""
    d = tmp_path_factory.mktemp("offline_session")
    res = simulate(GearParams(omega=OMEGA), ControllerConfig(), N, control_on_time=ON, noise_std=1e-4, noise_seed=3)
    path = write_offline_session(res, d / "session.mcap", rate_hz=100.0, latency_s=3e-4)
    (d / "scenario.yaml").write_text(yaml.safe_dump({
        "scenario": "test-band4", "mode": "lockstep", "control_on_time": ON,
        "plant": {"omega": OMEGA, "h": 0.01}, "controller": {"h": 0.01}}))
    return d, path, res


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A short run (30 time units, control on at 15) for the command-line tests."""
    d = tmp_path_factory.mktemp("small_session")
    res = simulate(GearParams(omega=OMEGA), ControllerConfig(), 3000, control_on_time=15.0)
    path = write_offline_session(res, d / "session.mcap")
    (d / "scenario.yaml").write_text(yaml.safe_dump({"scenario": "small", "control_on_time": 15.0,
                                                     "plant": {"omega": OMEGA}, "controller": {"h": 0.01}}))
    return d, path, res


@pytest.fixture(scope="module")
def loaded(offline):
    session = load_session(offline[1])
    return session, assemble_samples(session)


@pytest.fixture(scope="module")
def report(offline, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, make_report(offline[1], out)


def _segment(res, mask):
    from gear_adrc.closed_loop import ClosedLoopResult, COLUMNS
    return ClosedLoopResult(plant_params=res.plant_params, config=res.config, control_on_time=res.control_on_time,
                            **{c: getattr(res, c)[mask] for c in COLUMNS})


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


def test_independent_reader_sees_the_same_messages(offline):
    """rosbags (not our reader) decodes the file; the plant_state values agree with ours."""
    from rosbags.highlevel import AnyReader

    d, path, res = offline
    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == "/gear/plant_state"]
        rows = [r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages(connections=conns)]
    assert len(rows) == N + 1
    np.testing.assert_array_equal(np.array(rows)[:, 1], res.x1)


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


def test_latency_is_the_source_time_difference(loaded):
    session, samples = loaded
    lat = reporting.loop_latency(session, samples)
    assert len(lat.k) == N + 1
    np.testing.assert_allclose(lat.source_s, 3e-4, atol=1e-9)
    np.testing.assert_allclose(lat.receive_s, 3e-4, atol=1e-9)
    assert lat.diagnostics["samples"] == N


def test_poincare_section_hermite_is_accurate():
    h = 0.01
    t = np.arange(0, 100, h)
    omega = 1.3
    u, du = np.sin(0.7 * t) + 0.1 * np.cos(2.1 * t), 0.7 * np.cos(0.7 * t) - 0.21 * np.sin(2.1 * t)
    s = sampled_poincare_section(t, u, du, omega, start=10.0, h=h)
    T = 2 * math.pi / omega
    assert s.n[0] == math.ceil(10.0 / T) and s.t[-1] <= t[-1]
    exact = np.sin(0.7 * s.t) + 0.1 * np.cos(2.1 * s.t)
    assert np.max(np.abs(s.u - exact)) < 1e-9
    # a gap in the samples gives no point inside it
    keep = (t < 40) | (t > 41)
    s2 = sampled_poincare_section(t[keep], u[keep], du[keep], omega, h=h)
    assert not np.any((s2.t > 40) & (s2.t < 41))


def test_period_one_orbit_has_one_section_point(tmp_path):
    """Band 1 (ω = 0.5) is period-1: after the transient u(nT) is one point."""
    res = simulate(GearParams(omega=0.5), ControllerConfig(), 60000, control_on_time=math.inf)
    s = sampled_poincare_section(res.t, res.x1, res.x2, 0.5, start=400.0, h=res.h)
    assert len(s.u) >= 10 and np.ptp(s.u) < 1e-4 and np.ptp(res.x1[res.t >= 400]) > 0.1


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


def _run_cli(*argv, cwd=None):
    import os
    env = dict(os.environ)
    from pathlib import Path
    repo = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([repo] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return subprocess.run([sys.executable, "-m", "gear_loop.cli", *argv], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_cli_prints_the_table_and_writes_the_folder(small, tmp_path):
    d, path, res = small
    out = tmp_path / "rep"
    r = _run_cli("report", str(path), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "controlled" in r.stdout and "uncontrolled" in r.stdout and "ptp_red" in r.stdout
    assert "loop latency" in r.stdout and (out / "report.md").is_file() and (out / "segments.png").is_file()
    assert r.stderr == ""


def test_cli_bad_input_names_the_option(small, tmp_path):
    d, path, res = small
    r = _run_cli("report", str(tmp_path / "missing.mcap"))
    assert r.returncode == 2 and "missing.mcap: no such file" in r.stderr
    (tmp_path / "cut.mcap.part").write_bytes(b"\x89MCAP0\r\n")
    r = _run_cli("report", str(tmp_path / "cut.mcap"))
    assert r.returncode == 2 and "gear-sim recover" in r.stderr
    r = _run_cli("report", str(path), "--settle", "1000", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--settle 1000" in r.stderr
    r = _run_cli("report", str(path), "--control-on", "soon", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--control-on" in r.stderr
    # no scenario beside the file and no --omega: the error says to give --omega
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "s.mcap").write_bytes(path.read_bytes())
    r = _run_cli("report", str(lone / "s.mcap"))
    assert r.returncode == 2 and "--omega" in r.stderr
    r = _run_cli("report", str(lone / "s.mcap"), "--omega", "1.6", "--control-on", "15", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "control on at t = 15 (given)" in r.stdout


def test_not_an_mcap_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_text("hello")
    with pytest.raises(ReportError, match="x.mcap"):
        load_session(bad)


def _write_missed_measurements_session(path, missed, n=4000, lat_ns=300_000, dt_ns=2_500_000):
    """A real-time-like session in which the controller never received the measurements of the
    samples in ``missed`` (its own clock then lags the plant's), written message by message."""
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
        if k not in missed:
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
    lat = reporting.loop_latency(session, s)
    np.testing.assert_allclose(lat.source_s, 3e-4, atol=1e-9)
    assert len(lat.k) == len(s) - len(missed)
    # the re-run skips what the recorded controller never saw, and then reproduces it exactly
    ev = evaluate_recording(path, {}, feed="commanded")
    assert ev.meta["controller_missed"] == 3
    assert ev.reproduction_max_abs == (0.0, 0.0, 0.0)
