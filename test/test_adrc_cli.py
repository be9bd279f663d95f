"""gear-adrc table / observer-figure / control-figure: outputs, numbers, and bad input."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_adrc.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_table_prints_and_saves_the_metrics(tmp_path, capsys):
    out = tmp_path / "t"
    rc = main(["table", "--omega", "0.8", "1.6", "--duration", "150", "--settle", "60", "--out", str(out),
               "--quiet", "--check"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "ptp_red" in text and "[ok] omega = 0.8: in mesh throughout" in text
    doc = json.loads((out / "metrics.json").read_text())
    assert [r["omega"] for r in doc["runs"]] == [0.8, 1.6]
    for r in doc["runs"]:
        assert r["mesh_fraction"] == 1.0 and r["ptp_reduction"] > 0.9
        assert r["settle_time"] == 60.0 and r["n_window"] == 9001
    assert all(c["holds"] for c in doc["claims"])
    csv_lines = (out / "metrics.csv").read_text().splitlines()
    assert len(csv_lines) == 3 and "err_max_3" in csv_lines[0]


def test_table_check_fails_when_a_claim_fails(tmp_path, capsys):
    # a tight actuator limit at ω = 2 cannot cancel the disturbance: the teeth separate
    rc = main(["table", "--omega", "2.0", "--duration", "120", "--settle", "60", "--actuator-limit", "0.3",
               "--out", str(tmp_path), "--quiet", "--check"])
    text = capsys.readouterr().out
    assert rc == 1
    assert "[NO] omega = 2: in mesh throughout" in text


def test_figures_are_written_with_numbers_beside(tmp_path, capsys):
    rc = main(["observer-figure", "--omega", "1.4", "--duration", "60", "--settle", "20", "--window", "20",
               "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 0
    png = tmp_path / "o" / "fig9_observer.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    rows = np.loadtxt(tmp_path / "o" / "observer_omega_1.4.csv", delimiter=",", skiprows=1)
    assert rows.shape[1] == 10 and rows[-1, 0] == pytest.approx(60.0) and rows[0, 0] == pytest.approx(40.0)
    assert np.all(rows[:, 5] == 0.0)                      # observer figure: no control by default
    doc = json.loads((tmp_path / "o" / "observer_metrics.json").read_text())
    assert doc["runs"][0]["err_max"][0] < 1e-4
    rc = main(["control-figure", "--omega", "0.8", "--duration", "120", "--control-on", "30", "--settle", "90",
               "--window", "20", "--out", str(tmp_path / "c"), "--quiet"])
    assert rc == 0
    assert (tmp_path / "c" / "fig10_control.png").stat().st_size > 20_000
    d = np.load(tmp_path / "c" / "control_omega_0.8.npz")
    assert np.all(d["v"][d["t"] < 30 - 1e-9] == 0.0) and np.any(d["v"][d["t"] >= 30] != 0.0)
    assert json.loads(str(d["meta"]))["control_on_time"] == 30.0


@pytest.mark.parametrize("argv, words", [
    (["table", "--set", "beta1=-1"], ["beta1", "> 0"]),
    (["table", "--set", "beta1=300"], ["beta1*h", "2"]),
    (["table", "--set", "gain=1"], ["unknown controller parameter", "gain"]),
    (["table", "--plant", "k1=1.5"], ["k1", "< 1"]),
    (["table", "--control-on", "soon"], ["--control-on"]),
    (["table", "--duration", "50", "--settle", "80"], ["--settle"]),
    (["control-figure", "--duration", "150"], ["--duration", "settling"]),
    (["table", "--config", "/nonexistent/x.yaml"], ["--config"]),
])
def test_bad_input_exits_2_naming_the_option(tmp_path, capsys, argv, words):
    rc = main(argv + ["--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    for w in words:
        assert w in err, (w, err)


def test_yaml_config_and_argparse_errors(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("controller:\n  ros__parameters:\n    observer: linear\n    omega_o: 40.0\n")
    rc = main(["table", "--config", str(cfg), "--omega", "1.6", "--duration", "100", "--settle", "50",
               "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    assert "observer linear" in capsys.readouterr().out
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["controller"]["omega_o"] == 40.0
    # argparse-level error from a real process: non-zero exit and the option named
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-m", "gear_adrc.cli", "table", "--omega", "-1"], capture_output=True,
                       text=True, cwd=REPO, env=env, timeout=120)
    assert p.returncode == 2 and "--omega" in p.stderr


def test_a_shipped_scenario_file_for_both_nodes_gives_the_controller_its_own_section(tmp_path):
    from gear_adrc.cli.table import _load_yaml
    from gear_sim.cli.common import UsageError
    values = _load_yaml(str(REPO / "msg_configs" / "band4.yaml"))
    assert "beta3" in values and "rate_hz" not in values and "lockstep" not in values
    two = tmp_path / "two.yaml"
    two.write_text("/**/plant:\n  ros__parameters:\n    omega: 1.0\n"
                   "/**/other:\n  ros__parameters:\n    beta3: 1.0\n")
    with pytest.raises(UsageError, match="'controller' section"):
        _load_yaml(str(two))


# -- map / robustness / tune --------------------------------------------------------------

def test_map_writes_a_png_per_metric_and_the_numbers_the_same_on_any_backend(tmp_path, capsys):
    args = ["map", "--x", "beta3", "2e4", "1e5", "4", "--log-x", "--y", "noise_std", "0", "0.002", "3",
            "--omega", "2.0", "--duration", "100", "--settle", "50", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "a"), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "map of beta3 (4) x noise_std (3) = 12 closed loops" in text and "stable" in text
    assert main(args + ["--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    a, b = np.load(tmp_path / "a" / "map.npz"), np.load(tmp_path / "b" / "map.npz")
    assert a["ptp_reduction"].shape == (3, 4)
    for k in ("ptp_reduction", "v_rms", "mesh_fraction", "err_max_3", "stable"):
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # more beta3, more reduction (noise-free row); more noise, more control effort
    red = a["ptp_reduction"][0]
    assert np.all(np.diff(red) > 0) and red[-1] > 0.9
    assert np.all(np.diff(a["v_rms"][:, 0]) > 0)
    assert (tmp_path / "a" / "map_ptp_reduction.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((tmp_path / "a").glob("map_*.png"))) == 9
    rows = (tmp_path / "a" / "map.csv").read_text().splitlines()
    assert len(rows) == 13 and rows[0].startswith("beta3,noise_std,ptp_reduction")


def test_robustness_prints_the_bands_and_is_the_same_for_any_worker_count(tmp_path, capsys):
    args = ["robustness", "--runs", "6", "--seed", "3", "--omega", "0.8", "2.0", "--duration", "80",
            "--settle", "40", "--noise-std", "0.001", "--delay-max", "1", "--mismatch", "xi=0.3", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "a"), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "P(mesh)" in text and "worst case" in text
    assert main(args + ["--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    assert (tmp_path / "a" / "robustness.csv").read_text() == (tmp_path / "b" / "robustness.csv").read_text()
    doc = json.loads((tmp_path / "a" / "robustness.json").read_text())
    assert [s["runs"] for s in doc["summary"]] == [6, 6]
    assert (tmp_path / "a" / "histograms.png").stat().st_size > 10_000


def test_tune_writes_gains_the_controller_config_loads_and_says_when_targets_are_infeasible(tmp_path, capsys):
    rc = main(["tune", "--popsize", "5", "--maxiter", "4", "--duration", "150", "--settle", "80", "--seed", "1",
               "--out", str(tmp_path / "ok"), "--quiet", "--workers", "1"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "TUNED: han:" in text and "re-checked with simulate" in text
    doc = json.loads((tmp_path / "ok" / "tune.json").read_text())
    assert doc["feasible"] and doc["recheck_feasible"]
    assert all(b["in_mesh"] and b["ptp_reduction"] >= 0.9 for b in doc["recheck"])
    # the YAML loads as the node loads it (a ROS parameter file, controller section)
    from gear_adrc.cli.table import _load_yaml
    from gear_adrc.config import ControllerConfig
    cfg = ControllerConfig.from_mapping(_load_yaml(str(tmp_path / "ok" / "tuned.yaml")))
    assert cfg.beta3 == pytest.approx(doc["controller"]["beta3"], rel=1e-9)
    assert (tmp_path / "ok" / "tradeoff.png").stat().st_size > 10_000
    rc = main(["tune", "--reduction", "0.999", "--noise-bound", "50", "--popsize", "3", "--maxiter", "2",
               "--duration", "120", "--settle", "60", "--out", str(tmp_path / "no"), "--quiet", "--workers", "1"])
    text = capsys.readouterr().out
    assert rc == 1
    assert "BEST FOUND (targets not met)" in text and "no gain set found meets every target" in text
    assert "beta1 =" in text


@pytest.mark.parametrize("argv, message", [
    (["map", "--x", "beta9", "1", "2", "3", "--y", "beta2", "500", "900", "2"],
     "--x: unknown setting 'beta9'; known: beta1"),
    (["map", "--x", "beta1", "100", "100", "3", "--y", "beta2", "500", "900", "2"],
     "--x beta1: empty range 100 .. 100"),
    (["map", "--x", "beta1", "80", "100", "0", "--y", "beta2", "500", "900", "2"],
     "--x beta1: the range needs a count >= 1"),
    (["map", "--x", "beta1", "80", "100", "2", "--y", "noise_std", "-0.1", "0.1", "2"],
     "--y noise_std: must be >= 0, got -0.1"),
    (["map", "--x", "delay", "0", "3", "2", "--y", "alpha", "0.5", "1.5", "2"], "--y alpha: must be <= 1, got 1.5"),
    (["robustness", "--noise-std", "-0.01", "--runs", "2"], "--noise-std must be a finite number >= 0, got -0.01"),
    (["robustness", "--mismatch", "omega=0.1", "--runs", "2"], "mismatch omega: unknown plant parameter"),
    (["tune", "--probe-noise-std", "-0.001"], "--probe-noise-std must be > 0"),
    (["tune", "--reduction", "1.5"], "--reduction must be > 0 and < 1, got 1.5"),
])
def test_design_verbs_refuse_bad_input_naming_the_setting_and_bound(tmp_path, capsys, argv, message):
    rc = main(argv + ["--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert "Traceback" not in err
