"""--backlash-um as a sweep axis (gear_sim.backlash_axis, gear_sim.cli.gearargs): fe and fav both scale as 1/b,
so the sweep runs the gear pair along fav = r fe; columns and figures in µm, the axis matching fe exactly."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from gear_sim.cli import main
from gear_sim.gearpair import load_gear_pair
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR

GEAR = Path(__file__).resolve().parents[1] / "msg_configs" / "gears" / "nasa_spur.yaml"
SHORT = ["--transient", "30", "--record", "4", "--steps-per-period", "64", "--quiet", "--workers", "1"]


def table(path: Path) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}


def test_backlash_sweep_axis_in_um_matches_the_fe_axis_exactly(tmp_path):
    g = load_gear_pair(GEAR)
    out = tmp_path / "b"
    assert main(["bifurcation", "--gear", str(GEAR), "--backlash-um", "30", "60", "--num", "4", *SHORT,
                 "--format", "parquet", "--out", str(out)]) == 0
    t = table(out / "bifurcation.parquet")
    um = np.linspace(30.0, 60.0, 4)
    assert list(t)[:3] == ["fe", "backlash_um", "fav"]
    assert np.array_equal(np.unique(t["backlash_um"]), um)  # the values asked for, no round-off
    fe = g.ste_amplitude_m / (um * 1e-6 / 2)  # fe = em / b, b half the backlash
    per_value = t["fe"][::4], t["backlash_um"][::4], t["fav"][::4]
    assert np.array_equal(per_value[1], um) and np.array_equal(per_value[0], fe)
    # both fe and fav scale as 1/b: fav = F / (b k0) at each backlash
    fav = g.static_force_N() / (um * 1e-6 / 2 * g.stiffness_N_per_m)
    assert np.max(np.abs(per_value[2] / fav - 1)) < 1e-12
    assert abs(g.fav_at(backlash_um=40.0) / per_value[2][1] - 1) < 1e-12
    # the DTE in µm at each row's own backlash
    assert np.max(np.abs(t["dte_um"] - t["x1"] * t["backlash_um"] / 2)) < 1e-12 * np.max(np.abs(t["dte_um"]))
    # the section points are the gear pair's at (fe, fav = r fe), bit for bit
    meta = json.loads((out / "bifurcation.json").read_text())
    assert meta["system"] == "gear_pair_backlash"
    r = meta["base"]["load_ratio"]
    p = g.params_at()
    rows = np.array([[p.xi, p.k1, f, r * f, p.omega] for f in fe])
    pts, _ = kernels_for(GEAR_PAIR).poincare(rows, np.tile([1.2, 0.0], (4, 1)), 64, 30, 4)
    with np.load(out / "bifurcation.npz") as z:
        assert np.array_equal(z["points"], pts)


def test_without_ste_the_backlash_moves_fav_of_the_gear_pair(tmp_path):
    text = GEAR.read_text().replace("ste_amplitude: 5 um", "ste_amplitude: 0 um")
    gear = tmp_path / "no_ste.yaml"
    gear.write_text(text)
    g = load_gear_pair(gear)
    out = tmp_path / "b"
    assert main(["bifurcation", "--gear", str(gear), "--backlash-um", "20", "50", "--num", "3", *SHORT,
                 "--format", "parquet", "--out", str(out)]) == 0
    t = table(out / "bifurcation.parquet")
    assert list(t)[:2] == ["fav", "backlash_um"]
    um = np.linspace(20.0, 50.0, 3)
    assert np.array_equal(t["backlash_um"][::4], um)
    assert np.max(np.abs(t["fav"][::4] / (g.static_force_N() / (um * 0.5e-6 * g.stiffness_N_per_m)) - 1)) < 1e-12
    assert json.loads((out / "bifurcation.json").read_text())["system"] == "gear_pair"


def test_map_over_rpm_and_backlash(tmp_path):
    out = tmp_path / "m"
    assert main(["map", "--gear", str(GEAR), "--p1", "rpm", "--range1", "8000", "16000", "--num1", "2",
                 "--p2", "backlash_um", "--range2", "30", "60", "--num2", "2", "--ics", "2", "--transient", "20",
                 "--record", "4", "--periods", "8", "--max-periods", "30", "--steps-per-period", "64",
                 "--workers", "1", "--quiet", "--no-figures", "--format", "parquet", "--out", str(out)]) == 0
    t = table(out / "map.parquet")
    assert list(t)[:6] == ["omega", "speed_rpm", "mesh_frequency_hz", "fe", "backlash_um", "fav"]
    assert sorted(set(np.round(t["backlash_um"], 9))) == [30.0, 60.0]
    assert np.max(np.abs(t["fav"] / t["fe"] - t["fav"][0] / t["fe"][0])) < 1e-12  # one ray fav = r fe


def test_orbits_over_backlash_give_bifurcations_in_um(tmp_path, capsys):
    assert main(["orbits", "--gear", str(GEAR), "--backlash-um", "30", "60", "--diagram", "0", "--max-points", "8",
                 "--quiet", "--no-figures", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "of gear_pair_backlash over fe in [0.166667, 0.333333]" in text


@pytest.mark.parametrize("verb, extra, needle", [
    ("speed-sweep", ["--rpm", "6000", "7000"], "--backlash-um: one value (the sweep is over speed)"),
    ("response", ["--rpm", "6000"], "--backlash-um: one value here"),
    ("bifurcation", ["--rpm", "6000", "7000"], "give one sweep axis"),
    ("bifurcation", ["--param", "xi"], "--backlash-um START STOP sweeps fe; it cannot be combined with --param xi"),
])
def test_backlash_axis_refusals_exit_2(tmp_path, capsys, verb, extra, needle):
    assert main([verb, "--gear", str(GEAR), "--backlash-um", "30", "60", *extra, "--out", str(tmp_path)]) == 2
    assert needle in capsys.readouterr().err
