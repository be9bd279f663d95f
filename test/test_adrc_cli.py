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
