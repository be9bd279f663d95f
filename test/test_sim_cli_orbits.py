"""``gear-sim orbits`` as a user runs it: branches and bifurcations printed, files written, bad input refused."""
import csv
import json

import numpy as np
import pytest


def test_orbits_follows_the_s_curve_and_writes_the_branch_table(sim_cli, tmp_path):
    r = sim_cli("orbits", "--start-omega", "0.66", "--param", "omega", "--to", "0.5", "0.8", "--diagram", "20",
                "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    # the two attractors at 0.66 lie on one branch: one branch, found once
    assert r.stdout.startswith("1 branch(es) of gear_pair over omega in [0.5, 0.8]")
    assert "lies on a branch found before" in r.stderr and "orbits: fold at omega = " in r.stderr
    folds = sorted(float(line.split("omega = ")[1].split()[0]) for line in r.stdout.splitlines() if " fold " in line)
    assert len(folds) == 2 and 0.592 < folds[0] < 0.594 and 0.7118 < folds[1] < 0.7120
    with open(tmp_path / "orbits.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["stable"] for r in rows} == {"True", "False"}
    assert {"in mesh", "single-sided impact"} <= {r["regime"] for r in rows}
    assert set(rows[0]) >= {"branch", "omega", "x1", "x2", "x1_max", "x1_min", "x1_rms", "mu1_re", "mu2_im"}
    data = json.loads((tmp_path / "orbits.json").read_text())
    assert sorted(b["kind"] for b in data["bifurcations"]) == ["fold", "fold", "grazing"]
    assert len(data["points"]) == len(rows) == data["branches"][0]["points"]
    with np.load(tmp_path / "orbits.npz") as z:
        assert z["b0_values"].shape == (len(rows),) and z["b0_multipliers"].shape == (len(rows), 2)
        assert z["b0_stable"].dtype == bool
    assert (tmp_path / "orbits.png").stat().st_size > 20_000


def test_orbits_switches_onto_the_period_2_branch(sim_cli, tmp_path):
    r = sim_cli("orbits", "--x0", "0.2", "0.4", "--settle", "300", "--set", "omega=1.0", "--to", "0.9", "1.6",
                "--switch-doublings", "--diagram", "0", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    lines = [line for line in r.stdout.splitlines() if "period doubling" in line]
    assert len(lines) == 2 and "(period 1)" in lines[0] and "(period 2)" in lines[1]
    assert abs(float(lines[0].split("omega = ")[1].split()[0]) - 1.1123) < 0.002
    assert abs(float(lines[1].split("omega = ")[1].split()[0]) - 1.3511) < 0.002


def test_orbits_fold_curves_over_a_second_parameter(sim_cli, tmp_path):
    r = sim_cli("orbits", "--start-omega", "0.66", "--to", "0.5", "0.8", "--fold-curve", "fe", "0.2", "0.3",
                "--curve-points", "20", "--diagram", "0", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "3 two-parameter curve(s) over fe in [0.2, 0.3]" in r.stdout
    with open(tmp_path / "curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted({(row["curve"], row["kind"]) for row in rows}) == [("0", "grazing"), ("1", "fold"), ("2", "fold")]
    upper = [(float(row["fe"]), float(row["omega"])) for row in rows if row["curve"] == "1"]
    assert min(f for f, _ in upper) == pytest.approx(0.2) and max(f for f, _ in upper) == pytest.approx(0.3)
    at = dict(upper)
    assert 0.7118 < at[0.25] < 0.7120          # the curve passes through the one-parameter fold
    assert (tmp_path / "curves.png").stat().st_size > 10_000


def test_orbits_curves_and_period_2_branches_are_the_same_on_a_process_pool(sim_cli, tmp_path):
    common = ("orbits", "--x0", "0.2", "0.4", "--settle", "300", "--set", "omega=1.0", "--to", "0.9", "1.6",
              "--switch-doublings", "--fold-curve", "fe", "0.24", "0.26", "--curve-points", "6", "--diagram", "0",
              "--quiet")
    serial = sim_cli(*common, "--out", str(tmp_path / "serial"))
    pool = sim_cli(*common, "--workers", "2", "--out", str(tmp_path / "pool"))
    assert serial.returncode == 0 and pool.returncode == 0, serial.stderr + pool.stderr
    assert "2 two-parameter curve(s) over fe" in serial.stdout   # the period-2 branch's two folds
    for name in ("orbits.csv", "curves.csv", "orbits_bifurcations.csv"):
        assert (tmp_path / "serial" / name).read_text() == (tmp_path / "pool" / name).read_text()


def test_orbits_switches_onto_both_branches_of_a_pitchfork_alike_on_dask(sim_cli, tmp_path):
    """The symmetric double well (see test_sim_analysis_switching): its branch point labelled, both new
    branches followed as tasks, the same files from a Dask cluster as from this process."""
    common = ("orbits", "--system", "duffing", "--set", "delta=0.3", "--set", "alpha=-1", "--set", "beta=1",
              "--set", "omega=1", "--set", "gamma=1.24", "--x0", "-0.82", "0.19", "--param", "gamma",
              "--to", "1.1", "1.3", "--switch-branch-points", "--diagram", "0")
    serial = sim_cli(*common, "--out", str(tmp_path / "serial"))
    dask = sim_cli(*common, "--dask", "local", "--workers", "1", "--quiet", "--out", str(tmp_path / "dask"))
    assert serial.returncode == 0 and dask.returncode == 0, serial.stderr + dask.stderr
    assert serial.stdout.startswith("3 branch(es) of duffing over gamma in [1.1, 1.3]")
    bp = [line for line in serial.stdout.splitlines() if "branch point" in line]
    assert len(bp) == 1 and "branch 0 (period 1)" in bp[0] and "multipliers 1.000000+0.000000i" in bp[0]
    # progress on stderr: the point as found, then the two branches started from it
    assert "orbits: branch point at gamma = 1.21627" in serial.stderr
    assert serial.stderr.count("from the branch point at gamma = 1.21627") == 2
    with open(tmp_path / "serial" / "orbits_bifurcations.csv") as fh:
        rows = list(csv.DictReader(fh))
    kinds = {k: sorted(r["kind"] for r in rows if r["branch"] == k) for k in ("0", "1", "2")}
    assert kinds == {"0": ["branch point", "fold"], "1": ["period doubling"], "2": ["period doubling"]}
    pd = [float(r["gamma"]) for r in rows if r["kind"] == "period doubling"]
    assert pd[0] == pytest.approx(pd[1], abs=1e-8)   # the mirror images double their period together
    for name in ("orbits.csv", "orbits_bifurcations.csv"):
        assert (tmp_path / "serial" / name).read_text() == (tmp_path / "dask" / name).read_text()
    assert (tmp_path / "serial" / "orbits.png").stat().st_size > 20_000


def test_orbits_says_where_newton_failed(sim_cli, tmp_path):
    r = sim_cli("orbits", "--system", "duffing", "--x0", "1e6", "1e6", "--to", "1", "1.5", "--set", "omega=1.2",
                "--diagram", "0", "--out", str(tmp_path))
    assert r.returncode == 1
    assert "duffing period-1 orbit at" in r.stderr and "omega=1.2" in r.stderr and "diverged" in r.stderr


@pytest.mark.parametrize("args, message", [
    (["--to", "0.8", "0.5"], "--to: need two finite values LO < HI"),
    (["--to", "0.5", "inf"], "--to: need two finite values LO < HI"),
    (["--to", "0.5", "0.8", "--param", "zeta"], "--param zeta: unknown parameter of gear_pair"),
    (["--to", "0.5", "0.8", "--start-omega", "0.9"], "the start value omega = 0.9 is outside --to [0.5, 0.8]"),
    (["--to", "0.5", "0.8", "--start-omega", "0.6", "--ds", "0.1", "--ds-max", "0.05"], "--ds must be <= --ds-max"),
    (["--to", "0", "0.8", "--start-omega", "0.6"], "omega must be > 0"),
    (["--to", "0.5", "0.8", "--start-omega", "0.6", "--fold-curve", "omega", "0", "1"],
     "--fold-curve omega: need a parameter of gear_pair other than --param omega"),
    (["--to", "0.5", "0.8", "--start-omega", "0.6", "--fold-curve", "fe", "0.3", "0.4"],
     "--fold-curve fe: need finite LO < HI around the start value 0.25"),
    (["--to", "0.5", "0.8", "--start-omega", "0.6", "--fold-curve", "fe", "0.1", "0.4", "--map", "/nonexistent"],
     "--map /nonexistent: not a finished map folder"),
])
def test_orbits_refuses_bad_input_naming_it(sim_cli, tmp_path, args, message):
    r = sim_cli("orbits", *args, "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr
