"""Run-up / run-down speed sweep: the jumps of the paper's gear pair at the continuation's folds, the per-speed
quantities against an independent dense trajectory, and ``gear-sim speed-sweep`` as a user runs it."""
import csv
import json

import numpy as np
import pytest

from gear_sim.analysis.speed_sweep import speed_sweep
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR, backlash_array
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING

#: the folds of the S-shaped period-1 branch of the paper's parameters (gear-sim orbits, test_sim_cli_orbits)
FOLD_LOW, FOLD_HIGH = 0.59275, 0.71187
STEP = 0.01
VALUES = np.round(np.arange(0.55, 0.76 + STEP / 2, STEP), 10)


@pytest.fixture(scope="module")
def paper():
    return speed_sweep(GEAR_PAIR, VALUES, n_first=300, n_transient=60, n_record=20)


def test_jumps_sit_at_the_folds_within_one_step_inside_the_coexistence_window(paper):
    ups = [j for j in paper.jumps if j.direction == "up"]
    downs = [j for j in paper.jumps if j.direction == "down"]
    assert len(ups) == 1 and len(downs) == 1, [j.text for j in paper.jumps]
    up, down = ups[0], downs[0]
    # run-up: the in-mesh branch (grazing into single-sided impact) ends at the upper fold and jumps up
    assert up.before < FOLD_HIGH < up.after and up.after - up.before == pytest.approx(STEP)
    assert up.ptp_after > 2 * up.ptp_before and up.motion_before.startswith("period-1")
    # run-down: the large impact branch ends at the lower fold and drops to the in-mesh motion
    assert down.after < FOLD_LOW < down.before and down.ptp_after < 0.5 * down.ptp_before
    assert down.motion_before == "period-1, single-sided impact" and down.motion_after == "period-1, in mesh"
    # the cause, by continuing the last orbit before each jump: the fold itself
    assert up.cause == "fold" and abs(up.cause_value - FOLD_HIGH) < 1e-4
    assert down.cause == "fold" and abs(down.cause_value - FOLD_LOW) < 1e-4
    # the hysteresis band the sweep shows lies inside the window where both branches coexist
    lo, hi = paper.band
    assert FOLD_LOW <= lo < hi <= FOLD_HIGH and hi - lo > FOLD_HIGH - FOLD_LOW - 2 * STEP


def test_the_two_directions_differ_only_inside_the_band(paper):
    differ = np.abs(paper.up.dte_ptp - paper.down.dte_ptp) > 1e-3
    inside = (paper.values >= paper.band[0]) & (paper.values <= paper.band[1])
    assert np.array_equal(differ, inside)
    assert np.all(paper.down.dte_ptp[inside] > paper.up.dte_ptp[inside] + 0.5)
    assert np.all(paper.down.out_of_contact[inside] > 0.5)
    # the paper's parameters never reach the back side; the static force is fav in steady motion
    assert not np.any(paper.up.back_impacts) and not np.any(paper.down.back_side)
    assert np.allclose(paper.up.force_mean, 0.2, atol=1e-4)
    assert paper.natural_frequency == 1.0 and paper.resonances == []


def test_quantities_match_a_dense_trajectory_of_the_orbit(paper):
    """The chain's statistics at three speeds against the samples of the steady orbit integrated afresh."""
    traj = kernels_for(GEAR_PAIR).trajectory
    N = paper.steps_per_period
    for run, i in ((paper.up, 3), (paper.down, 10), (paper.up, 19)):
        assert run.classes[i].period == 1
        p = GEAR_PAIR.param_vector(paper.base, omega=float(run.values[i]))
        x = traj(p, run.points[i, -1].copy(), N, 0, paper.n_record)[1:]  # the samples after each step
        u = x[:, 1]
        force = (1.0 + p[1] * np.cos(p[4] * x[:, 0])) * backlash_array(u) + 2.0 * p[0] * x[:, 2]
        assert run.dte_ptp[i] == pytest.approx(np.ptp(u), abs=1e-6)
        assert run.dte_rms[i] == pytest.approx(np.std(u), abs=1e-6)
        assert run.dte_mean[i] == pytest.approx(np.mean(u), abs=1e-6)
        assert run.dynamic_factor[i] == pytest.approx(np.abs(force).max() / force.mean(), rel=1e-5)
        assert run.out_of_contact[i] == pytest.approx(np.mean(np.abs(u) <= 1.0), abs=1.5 / u.size)


def test_back_side_impacts_are_counted_per_period():
    r = speed_sweep(GEAR_PAIR, [0.7, 0.8], base={"fav": 0.05, "fe": 0.4}, n_first=60, n_transient=30,
                    n_record=20, causes=False)
    for run in (r.up, r.down):
        assert np.all(run.back_side > 0.02) and np.all(run.back_impacts > 0.1)
        assert all(c.regime == "double-sided impact" for c in run.classes)
        # an entry lasts at least one sample: entries per period <= back-side samples per period
        assert np.all(run.back_impacts <= run.back_side * r.steps_per_period)


def test_any_forced_system_without_switching():
    r = speed_sweep(DUFFING, [1.0, 1.1, 1.2], n_first=50, n_transient=20, n_record=10, causes=False,
                    steps_per_period=100)
    assert r.system == "duffing" and r.rk4_steps == (50 + 2 * 3 * 30 - 20) * 100
    assert not np.any(r.up.out_of_contact) and not np.any(r.down.back_impacts)
    assert np.all(np.isfinite(r.up.dte_ptp)) and np.all(r.up.dte_ptp > 0)


@pytest.mark.parametrize("kw, word", [(dict(values=[0.6, 0.5]), "ascending"), (dict(n_record=1), "n_record"),
                                      (dict(jump_fraction=1.5), "jump_fraction"), (dict(param="nope"), "nope")])
def test_bad_arguments_name_themselves(kw, word):
    args = dict(values=[0.5, 0.6])
    args.update(kw)
    with pytest.raises(ParameterError, match=word):
        speed_sweep(GEAR_PAIR, args.pop("values"), **args)


def test_cli_prints_the_jumps_and_writes_figure_table_and_json(sim_cli, tmp_path):
    r = sim_cli("speed-sweep", "--omega", "0.55", "0.76", "--num", "22", "--settle", "60", "--record", "20",
                "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    lines = r.stdout.splitlines()
    assert any(line.startswith("jump up: 0.71 -> 0.72") and "fold at 0.7118" in line for line in lines)
    assert any(line.startswith("jump down: 0.6 <- 0.59") and "fold at 0.5927" in line for line in lines)
    assert any(line.startswith("hysteresis band: ω = 0.6 .. ω = 0.71") for line in lines)
    with open(tmp_path / "speed_sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 44 and [row["direction"] for row in rows[::22]] == ["up", "down"]
    assert set(rows[0]) >= {"omega", "dte_rms", "dte_ptp", "dynamic_factor", "out_of_contact", "back_impacts",
                            "motion", "period", "regime"}
    assert float(rows[0]["omega"]) == 0.55 and rows[0]["regime"] == "in mesh"
    data = json.loads((tmp_path / "speed_sweep.json").read_text())
    assert sorted(j["cause"] for j in data["jumps"]) == ["fold", "fold"] and data["num"] == 22
    assert (tmp_path / "speed_sweep.png").stat().st_size > 20_000


def test_cli_refuses_a_reversed_range(sim_cli):
    r = sim_cli("speed-sweep", "--omega", "0.9", "0.5", "--num", "4", "--quiet")
    assert r.returncode == 2 and "--omega" in r.stderr and "STOP must be > START" in r.stderr


def test_cli_with_a_gear_file_speaks_rpm_hz_um_and_newton(sim_cli, tmp_path):
    from gear_sim.gearpair import load_gear_pair
    gear = "msg_configs/gears/nasa_spur.yaml"
    gp = load_gear_pair(gear)
    r = sim_cli("speed-sweep", "--gear", gear, "--rpm", "6000", "11000", "--num", "21", "--settle", "60",
                "--record", "20", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "speed_sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 42 and float(rows[0]["rpm"]) == 6000 and float(rows[20]["rpm"]) == 11000
    for row in rows[:21]:
        rpm = float(row["rpm"])
        assert float(row["mesh_frequency_Hz"]) == pytest.approx(28 * rpm / 60, rel=1e-9)
        assert float(row["omega"]) == pytest.approx(gp.omega_at(rpm), rel=1e-9)
        # DTE in µm: u times the half backlash of 20 µm, in mesh about the static deflection u = 1 + fav;
        # the mean mesh force is the static T / r_b
        if row["regime"] == "in mesh":
            assert float(row["dte_mean_um"]) == pytest.approx(20.0 * (1 + gp.fav_at()), rel=0.01)
        assert float(row["dte_ptp_um"]) > 0
        assert float(row["force_mean_N"]) == pytest.approx(21.2 / 0.04177, rel=1e-3)
    data = json.loads((tmp_path / "speed_sweep.json").read_text())
    assert data["gear"]["name"] == "nasa_spur" and data["torque_Nm"] == 21.2
    jumps = {j["direction"]: j for j in data["jumps_rpm"]}
    assert set(jumps) == {"up", "down"} and jumps["up"]["cause"] == jumps["down"]["cause"] == "fold"
    for j in jumps.values():  # the jump brackets the fold it was caused by, in rpm
        assert min(j["before"], j["after"]) < j["cause_rpm"] < max(j["before"], j["after"])
    assert 7600 < jumps["down"]["cause_rpm"] < 7800 and 9150 < jumps["up"]["cause_rpm"] < 9350
    assert data["resonances_rpm"][0]["k"] == 2 and data["resonances_rpm"][0]["rpm"] == pytest.approx(gp.rpm_at(0.5))
    assert "jump up: " in r.stdout and " rpm (" in r.stdout and "Hz mesh" in r.stdout


@pytest.mark.parametrize("args, message", [(["--rpm", "500", "800"], "--rpm needs --gear FILE"),
                                           (["--gear", "msg_configs/gears/nasa_spur.yaml"], "--gear needs --rpm"),
                                           (["--gear", "msg_configs/gears/nasa_spur.yaml", "--rpm", "500", "800",
                                             "--torque", "10", "20"], "--torque: one value"),
                                           (["--gear", "nope.yaml", "--rpm", "500", "800"], "nope.yaml")])
def test_cli_refuses_mixed_or_missing_physical_input(sim_cli, args, message):
    r = sim_cli("speed-sweep", *args, "--num", "4", "--quiet")
    assert r.returncode == 2 and message in r.stderr
