"""The analysis verbs with --gear FILE and the physical axes: parameters from the gear pair, physical
columns beside the dimensionless ones, the gear pair in the JSON (docs/units.md)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from gear_sim.cli import main
from gear_sim.gearpair import load_gear_pair

GEAR = Path(__file__).resolve().parents[1] / "msg_configs" / "gears" / "nasa_spur.yaml"
SHORT = ["--transient", "20", "--record", "4", "--steps-per-period", "64", "--quiet"]


@pytest.fixture(scope="module")
def pair():
    return load_gear_pair(GEAR)


def read(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_bifurcation_over_rpm_has_speed_and_dte_columns(tmp_path, pair):
    out = tmp_path / "b"
    assert main(["bifurcation", "--gear", str(GEAR), "--rpm", "6000", "18000", "--num", "4",
                 "--torque", "30", *SHORT, "--out", str(out)]) == 0
    t = read(out / "bifurcation.csv")
    rpm = np.unique(t["speed_rpm"].astype(float))
    assert np.allclose(rpm, np.linspace(6000, 18000, 4), rtol=1e-9)
    assert np.allclose(np.unique(t["omega"].astype(float)), pair.omega_at(rpm), rtol=1e-9)
    assert np.allclose(t["mesh_frequency_hz"].astype(float), 28 * t["speed_rpm"].astype(float) / 60, rtol=1e-9)
    assert np.allclose(t["dte_um"].astype(float), t["x1"].astype(float) * 20.0, rtol=1e-9)  # b = 20 µm
    meta = json.loads((out / "bifurcation.json").read_text())
    assert meta["gear"]["operating_point"]["torque_Nm"] == 30.0
    assert meta["base"]["fav"] == pytest.approx(pair.fav_at(30.0), rel=1e-12)
    assert meta["base"]["fe"] == pytest.approx(0.25, rel=1e-12)


def test_map_over_rpm_and_torque(tmp_path, pair):
    out = tmp_path / "m"
    assert main(["map", "--gear", str(GEAR), "--p1", "rpm", "--range1", "8000", "16000", "--num1", "3",
                 "--p2", "torque", "--range2", "10", "30", "--num2", "2", "--ics", "2", "--transient", "20",
                 "--record", "4", "--periods", "8", "--max-periods", "30", "--steps-per-period", "64",
                 "--workers", "1", "--quiet", "--out", str(out)]) == 0
    t = read(out / "map.csv")
    assert list(t)[:5] == ["omega", "speed_rpm", "mesh_frequency_hz", "fav", "torque_Nm"]
    assert sorted(set(t["speed_rpm"].astype(float))) == pytest.approx([8000, 12000, 16000], rel=1e-9)
    assert sorted(set(t["torque_Nm"].astype(float))) == pytest.approx([10, 30], rel=1e-9)
    assert np.allclose(t["fav"].astype(float), pair.fav_at(t["torque_Nm"].astype(float)), rtol=1e-9)
    assert json.loads((out / "map_run.json").read_text())["gear"]["name"] == "nasa_spur"


def test_response_at_speeds_gives_dte_and_dynamic_factor(tmp_path, pair):
    out = tmp_path / "r"
    assert main(["response", "--gear", str(GEAR), "--rpm", "5000", "12900", "--periods", "10", "--steps-per-period", "100",
                 "--transient", "100", "--quiet", "--out", str(out)]) == 0
    rows = json.loads((out / "responses.json").read_text())["responses"]
    assert [r["speed_rpm"] for r in rows] == pytest.approx([5000, 12900], rel=1e-12)
    assert rows[0]["omega"] == pytest.approx(pair.omega_at(5000), rel=1e-12)
    for r in rows:  # DTE from u with b = 20 µm; K_v at least the static load's share, the peak force over it
        assert r["dte_pp_um"] == pytest.approx(20.0 * (r["u_max"] - r["u_min"]), rel=1e-9)
        assert r["dynamic_factor"] == pytest.approx(r["mesh_force_max_N"] / pair.static_force_N(), rel=1e-9)
    # near the primary resonance (12 979 rpm) the load swings far more than at 5000 rpm
    assert rows[1]["dynamic_factor"] > 1.5 * rows[0]["dynamic_factor"]


def test_physical_verb_reads_the_gear_file(capsys, pair):
    assert main(["physical", "--gear", str(GEAR), "--rpm", str(pair.resonance_rpm), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["omega"] == pytest.approx(1.0, rel=1e-12)
    assert out["omega0"] == pytest.approx(pair.omega0, rel=1e-12)
    assert out["resonance_rpm"] == pytest.approx(12978.78, abs=0.01)


def test_orbits_over_an_rpm_range_give_bifurcations_in_rpm(tmp_path, capsys, pair):
    """The start (10 000 rpm) is outside the range: the branch starts at its low end."""
    assert main(["orbits", "--gear", str(GEAR), "--rpm", "8800", "9400", "--x0", "1.2", "0", "--settle", "100",
                 "--diagram", "0", "--max-points", "30", "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    fold = [line for line in out.splitlines() if " fold " in line]
    assert fold, out
    omega = float(fold[0].split("at omega = ")[1].split()[0])
    rpm = float(fold[0].split("(speed_rpm ")[1].split(")")[0])
    assert 8800 < rpm < 9400 and rpm == pytest.approx(pair.rpm_at(omega), rel=1e-5)
