"""gear_loop.evaluate and its verb gear-adrc evaluate (gear_loop.cli.evaluate): offline re-run of an
observer on a recorded session (real MCAP files).

Files here come from gear_adrc.closed_loop.simulate written with the
recording writer (offline_session.py); the ROS session is covered in
test_loop_session.py.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_loop.evaluate import evaluate_recording, rerun_observer
from gear_sim.params import GearParams
from offline_session import write_offline_session

#: its tests share the module's fixtures: one pytest-xdist worker runs them all (test.sh: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_loop_evaluate")

ON = 30.0


def _session(d: Path, n: int = 9000, **sim) -> tuple[Path, object]:
    res = simulate(GearParams(omega=1.4), ControllerConfig(), n, control_on_time=ON, **sim)
    path = write_offline_session(res, d / "session.mcap")
    (d / "scenario.yaml").write_text(yaml.safe_dump({"scenario": "t", "control_on_time": ON,
                                                     "plant": {"omega": 1.4}, "controller": {"h": 0.01}}))
    return path, res


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return _session(tmp_path_factory.mktemp("eval"))


def _stats(ev, name, window):
    return next(s for s in ev.stats[name] if s.window == window)


def test_same_gains_reproduce_the_recorded_estimates_exactly(recorded):
    path, res = recorded
    ev = evaluate_recording(path, {})
    assert ev.reproduction_max_abs == (0.0, 0.0, 0.0)
    same = ev.runs[1]
    np.testing.assert_array_equal(same.z3, res.z3)
    np.testing.assert_array_equal(same.v_cmd, res.v_cmd)   # same switch-on as the recorded controller
    # the recorded controller's statistics are those of the simulated arrays
    e = res.errors()
    w = _stats(ev, "recorded controller", "controlled")
    m = (res.t >= w.start - 1e-9)
    assert w.err_max == tuple(float(np.nanmax(np.abs(ei[m]))) for ei in e)


def test_other_gains_give_different_sensible_numbers(recorded):
    path, res = recorded
    ev = evaluate_recording(path, {"beta3": 7e4})
    rec, cand = ev.runs[0], ev.runs[2]
    assert cand.config.beta3 == 7e4 and rec.config.beta3 == 5e4
    assert np.nanmax(np.abs(cand.z3 - rec.z3)) > 1e-3
    for window in ("uncontrolled", "controlled"):
        a, b = _stats(ev, "recorded controller", window), _stats(ev, "re-tuned", window)
        # a faster disturbance observer lags the disturbance less ...
        assert b.err_rms[2] < 0.9 * a.err_rms[2], window
        # ... and still tracks u closely
        assert b.err_max[0] < 1e-4
    # a much slower observer lags a lot more
    slow = evaluate_recording(path, {"beta3": 1e4, "beta2": 600})
    assert _stats(slow, "re-tuned", "controlled").err_rms[2] > 2 * _stats(slow, "recorded controller",
                                                                         "controlled").err_rms[2]


def test_linear_observer_is_compared_on_the_same_stream(recorded):
    path, res = recorded
    ev = evaluate_recording(path, {"observer": "linear", "omega_o": 40.0})
    s = _stats(ev, "re-tuned", "controlled")
    assert ev.runs[2].config.observer == "linear" and ev.runs[2].config.gains == (120.0, 4800.0, 64000.0)
    assert 0 < s.err_max[0] < 1e-3 and 0 < s.x3_err_max_rel < 0.5


def test_applied_control_feed_differs_from_commanded_under_a_clamp(tmp_path):
    """Actuator limit: the plant applies less than commanded. The recorded observer integrated the
    applied input (observer_input='applied'), so 'applied' reproduces it; 'commanded' (the observer
    assuming its own output) does not, and estimates x3 worse."""
    path, res = _session(tmp_path, n=6000, actuator_limit=0.3)
    assert res.meta["actuator_clamped_samples"] > 100
    applied = evaluate_recording(path, {}, feed="applied")
    assert applied.reproduction_max_abs == (0.0, 0.0, 0.0)
    commanded = evaluate_recording(path, {}, feed="commanded")
    assert commanded.reproduction_max_abs[2] > 1e-3
    assert (_stats(applied, "re-run, recorded gains", "controlled").err_rms[2]
            < _stats(commanded, "re-run, recorded gains", "controlled").err_rms[2])


def test_rerun_skips_missing_measurements():
    t = np.arange(100) * 0.01
    y = 1.2 + 0.01 * np.sin(t)
    y[40:43] = np.nan
    r = rerun_observer(y, np.zeros(100), t, ControllerConfig(), start_index=5)
    assert r.skipped == 3 and np.all(np.isnan(r.z1[:5])) and np.all(np.isnan(r.z1[40:43]))
    assert np.all(np.isfinite(r.z1[43:]))


def test_cli_table_json_png(adrc_cli, recorded, tmp_path):
    path, res = recorded
    r = adrc_cli("evaluate", str(path), "--set", "beta3=7e4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "beta3 = 50000.0 -> 70000.0" in r.stdout
    assert "re-tuned" in r.stdout and "recorded controller" in r.stdout
    assert "max |dz1|, |dz2|, |dz3| = 0, 0, 0" in r.stdout
    doc = json.loads((tmp_path / "evaluation.json").read_text())
    assert [x["name"] for x in doc["runs"]] == ["recorded controller", "re-run, recorded gains", "re-tuned"]
    assert doc["runs"][2]["config"]["beta3"] == 7e4
    assert (tmp_path / "evaluation.png").read_bytes()[:4] == b"\x89PNG"
    z = np.load(tmp_path / "evaluation.npz")
    np.testing.assert_array_equal(z["run0_z1"], res.z1)


def test_cli_bad_input(adrc_cli, recorded, tmp_path):
    path, res = recorded
    r = adrc_cli("evaluate", str(path), "--set", "beta9=1", "--out", str(tmp_path))
    assert r.returncode == 2 and "--set beta9" in r.stderr
    r = adrc_cli("evaluate", str(path), "--set", "beta3=1e7", "--out", str(tmp_path))
    assert r.returncode == 2 and "unstable" in r.stderr and "beta" in r.stderr
    r = adrc_cli("evaluate", str(tmp_path / "none.mcap"))
    assert r.returncode == 2 and "none.mcap: no such file" in r.stderr
