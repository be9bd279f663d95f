"""Mesh tables of a physical gear pair (gear_sim.mesh.physical): k(θ) in N/m and e(θ) in µm in a gear file
or on the command line with --gear, through the pair's scales to the dimensionless tables and back."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gear_sim.cli import main
from gear_sim.gearpair import load_gear_pair
from gear_sim.mesh import TableError, write_table
from gear_sim.mesh.physical import dimensionless, pair_mesh_model, physical
from gear_sim.params import ParameterError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "msg_configs" / "gears" / "nasa_spur.yaml"
BASE = EXAMPLE.read_text()
STIFFNESS = ('  stiffness: 127 N/um\n  stiffness_variation: 0.06     # a ratio of the stiffness (or in N/m, '
             'e.g. "7.62 N/um")\n')
STE = "  ste_amplitude: 5 um\n"
N = 64
PHASE = np.arange(N) / N


def tabled(folder: Path, k_values=None, e_values=None, k_header="k_N_per_m") -> Path:
    """nasa_spur.yaml with its stiffness and STE as tables beside it (default: the file's cosines)."""
    folder.mkdir(parents=True, exist_ok=True)
    k = 127e6 * (1 + 0.06 * np.cos(2 * np.pi * PHASE)) if k_values is None else k_values
    e = 5.0 * np.cos(2 * np.pi * PHASE) if e_values is None else e_values
    write_table(folder / "k.csv", PHASE, k, k_header)
    write_table(folder / "e.csv", PHASE, e, "e_um")
    assert STIFFNESS in BASE and STE in BASE
    path = folder / "tabled.yaml"
    path.write_text(BASE.replace(STIFFNESS, "  stiffness_table: k.csv\n").replace(STE, "  ste_table: e.csv\n"))
    return path


def test_round_trip_of_a_tabled_pair_through_the_dimensionless_tables(tmp_path):
    rng = np.random.default_rng(1)
    k_um = 100.0 + 30.0 * rng.random(N)  # N/µm, any shape
    e_um = 4.0 * rng.standard_normal(N)
    g = load_gear_pair(tabled(tmp_path, k_um, e_um, "k_N_per_um"))
    assert g.stiffness_table.unit == "N/m" and g.ste_table.unit == "m"
    assert g.stiffness_table.path == str(tmp_path / "k.csv")  # relative to the gear file
    assert abs(g.stiffness_N_per_m / (np.mean(k_um) * 1e6) - 1) < 1e-15  # k0 = the table's mean
    assert g.stiffness_variation_N_per_m == 0.0 and g.ste_amplitude_m == 0.0
    for backlash_um in (None, 12.5, 80.0):
        b = g.dte_um(1.0, backlash_um) * 1e-6
        k, e = dimensionless(g.stiffness_table, g.ste_table, g.stiffness_N_per_m, b)
        assert k.unit == "" and e.unit == "b"
        assert np.max(np.abs(k.values * g.stiffness_N_per_m / (k_um * 1e6) - 1)) < 1e-12
        assert np.max(np.abs(e.values * b / (e_um * 1e-6) - 1)) < 1e-12
        kb, eb = physical(k, e, g.stiffness_N_per_m, b)
        assert np.max(np.abs(kb.values / (k_um * 1e6) - 1)) < 1e-12
        assert np.max(np.abs(eb.values / (e_um * 1e-6) - 1)) < 1e-12
        # and every other quantity, physical -> dimensionless -> physical
        p = g.params_at(7000.0, 15.0, backlash_um)
        back = g.physical_of(p, backlash_um)
        assert abs(back["speed_rpm"] / 7000.0 - 1) < 1e-12 and abs(back["torque_Nm"] / 15.0 - 1) < 1e-12
        assert abs(back["damping_Ns_per_m"] / g.damping_Ns_per_m - 1) < 1e-12
        m = pair_mesh_model(g, p, backlash_um, harmonics=8)
        assert m.params["fav"] == p.fav and m.params["xi"] == p.xi and m.params["e_scale"] == 1.0


def test_a_cosine_table_gives_the_cosine_pairs_coefficients(tmp_path):
    g, c = load_gear_pair(tabled(tmp_path)), load_gear_pair(EXAMPLE)
    assert abs(g.stiffness_N_per_m / c.stiffness_N_per_m - 1) < 1e-15
    m = pair_mesh_model(g, g.params_at(), harmonics=1)
    p = c.params_at()
    assert abs(m.params["k_c1"] - p.k1) < 1e-15 and abs(m.params["e_c1"] - p.fe) < 1e-15
    assert abs(m.params["xi"] - p.xi) < 1e-15 and abs(m.params["fav"] - p.fav) < 1e-15


@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace("  stiffness_table: k.csv\n", "  stiffness_table: k.csv\n  stiffness: 127 N/um\n"),
     "give mesh.stiffness_table or mesh.stiffness, not both"),
    (lambda t: t.replace("  ste_table: e.csv\n", "  ste_table: e.csv\n  ste_amplitude: 5 um\n"),
     "give mesh.ste_table or mesh.ste_amplitude, not both"),
    (lambda t: t.replace("stiffness_table: k.csv", "stiffness_table: 3"), "mesh.stiffness_table must be a file name"),
    (lambda t: t.replace("stiffness_table: k.csv", "stiffness_table: absent.csv"), "absent.csv"),
])
def test_bad_table_keys_name_the_file(tmp_path, edit, needle):
    path = tabled(tmp_path)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ParameterError) as exc:
        load_gear_pair(path)
    assert needle in str(exc.value)


def test_bad_rows_and_units_name_the_table_the_line_and_the_bound(tmp_path):
    k = 127e6 * np.ones(N)
    k[5] = -1.0
    with pytest.raises(TableError, match=r"k\.csv: line 7: stiffness must be > 0, got -1"):
        load_gear_pair(tabled(tmp_path / "a", k_values=k))
    with pytest.raises(TableError, match=r"k\.csv: line 1: a gear pair's stiffness table names its unit"):
        load_gear_pair(tabled(tmp_path / "b", k_header="k"))
    path = tabled(tmp_path / "c")
    write_table(tmp_path / "c" / "e.csv", PHASE, np.zeros(N), "e")
    with pytest.raises(TableError, match=r"e\.csv: line 1: a gear pair's STE table is in µm"):
        load_gear_pair(path)


SWEEP = ("--rpm", "6000", "9000", "--num", "3", "--transient", "40", "--record", "4", "--workers", "1",
         "--quiet", "--no-figures", "--harmonics", "1")


def test_one_cosine_table_in_n_per_m_with_gear_is_the_cosine_pair_to_1e12(tmp_path, monkeypatch):
    gear = tabled(tmp_path / "pair")
    elsewhere = tmp_path / "run"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the gear file's table paths are relative to the gear file, not to the cwd
    outs = {}
    for name, args in (("cosine", ("--gear", str(EXAMPLE))), ("file", ("--gear", str(gear))),
                       ("flags", ("--gear", str(EXAMPLE), "--mesh-table", str(tmp_path / "pair" / "k.csv"),
                                  "--ste-table", str(tmp_path / "pair" / "e.csv")))):
        out = tmp_path / name
        assert main(["bifurcation", *args, *SWEEP, "--out", str(out)]) == 0
        outs[name] = out
    with np.load(outs["cosine"] / "bifurcation.npz") as z:
        want = z["points"]
    for name in ("file", "flags"):
        with np.load(outs[name] / "bifurcation.npz") as z:
            assert np.max(np.abs(z["points"] - want)) < 1e-12
        meta = json.loads((outs[name] / "bifurcation.json").read_text())
        assert meta["system"] == "gear_mesh_fourier1" and meta["gear"]["stiffness_table"].endswith("k.csv")
        assert (outs[name] / "bifurcation.csv").read_text().splitlines()[0] == \
            (outs["cosine"] / "bifurcation.csv").read_text().splitlines()[0]
    # the response's mesh force and K_v take the table's k(θ)
    for name, gear_file in (("rc", EXAMPLE), ("rt", gear)):
        assert main(["response", "--gear", str(gear_file), "--rpm", "7000", "--periods", "10", "--transient", "40",
                     "--no-figures", "--out", str(tmp_path / name), "--harmonics", "1", "--quiet"]) == 0
    a, b = (json.loads((tmp_path / n / "responses.json").read_text())["responses"][0] for n in ("rc", "rt"))
    for key in ("dte_rms_um", "dte_pp_um", "mesh_force_max_N", "dynamic_factor"):
        assert abs(a[key] - b[key]) <= 1e-12 * abs(a[key])


def test_the_shipped_tabled_example(capsys):
    """msg_configs/gears/square_wave_spur.yaml: its table beside it, k0 the table's mean, as its comments say."""
    path = ROOT / "msg_configs" / "gears" / "square_wave_spur.yaml"
    g = load_gear_pair(path)
    assert abs(g.stiffness_N_per_m / (0.6 * 5.0e8 + 0.4 * 2.8e8) - 1) < 1e-3  # the mean 4.12e8 N/m
    assert abs(g.params_at().fav - 0.2) < 1e-3 and abs(g.params_at().fe - 0.25) < 1e-12
    assert main(["physical", "--gear", str(path)]) == 0
    assert "stiffness_table = " in capsys.readouterr().out
