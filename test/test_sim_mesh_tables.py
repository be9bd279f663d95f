"""gear_sim.mesh: mesh stiffness and STE tables against the built-in cosine gear pair, their two forms
against independent evaluations, the checks of bad tables, and the CLI's --mesh-table / --ste-table."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from gear_sim.analysis.catalog import resolve_system, system_ref
from gear_sim.analysis.orbit import orbit_diagram
from gear_sim.analysis.shooting import shoot
from gear_sim.kernels import kernels_for
from gear_sim.mesh import TableError, fourier_system, mesh_model, read_table, write_table
from gear_sim.model import GEAR_PAIR

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "msg_configs" / "tables" / "square_wave_cr1.6.csv"


def cosine_tables(tmp_path, n=64, k1=0.06, fe=0.25):
    ph = np.arange(n) / n
    write_table(tmp_path / "k.csv", ph, 4.1e8 * (1 + k1 * np.cos(2 * np.pi * ph)), "k")
    write_table(tmp_path / "e.csv", ph, fe * np.cos(2 * np.pi * ph), "e")
    return read_table(tmp_path / "k.csv", "stiffness"), read_table(tmp_path / "e.csv", "ste")


def test_one_cosine_table_is_the_paper_model_to_1e12(tmp_path):
    m = mesh_model(*cosine_tables(tmp_path), harmonics=1)
    K, G = kernels_for(m.system), kernels_for(GEAR_PAIR)
    for omega in (0.5, 0.8):
        a = K.trajectory(m.param_vector(omega=omega), np.array([1.2, 0.0]), 400, 20, 3)
        b = G.trajectory(GEAR_PAIR.param_vector(omega=omega), np.array([1.2, 0.0]), 400, 20, 3)
        assert np.max(np.abs(a - b)) < 1e-12
    # the section kernel through the sweep machinery (lanes, batches)
    omegas = np.array([0.45, 0.5, 0.55])
    da = orbit_diagram(m.system, "omega", omegas, base=m.params, n_transient=60, n_record=4, workers=1)
    db = orbit_diagram(GEAR_PAIR, "omega", omegas, n_transient=60, n_record=4, workers=1)
    assert np.max(np.abs(da.points - db.points)) < 1e-12
    # a period-1 orbit by shooting: fixed point and multipliers
    oa = shoot(m.system, m.param_vector(omega=0.5), (1.2, 0.0))
    ob = shoot(GEAR_PAIR, GEAR_PAIR.param_vector(omega=0.5), (1.2, 0.0))
    assert np.max(np.abs(oa.x - ob.x)) < 1e-12
    assert np.max(np.abs(oa.multipliers - ob.multipliers)) < 1e-12
    assert oa.regime == ob.regime


def test_fourier_form_evaluates_the_series_and_its_second_derivative(tmp_path):
    n = 96
    ph = np.arange(n) / n
    th = 2 * np.pi * ph
    k = 1 + 0.2 * np.cos(th) - 0.1 * np.sin(3 * th) + 0.05 * np.cos(5 * th + 0.3)
    e = 0.3 * np.sin(th) + 0.07 * np.cos(2 * th) - 0.02 * np.sin(4 * th)
    write_table(tmp_path / "k.csv", ph, 7.0 * k, "k")
    write_table(tmp_path / "e.csv", ph, e, "e")
    m = mesh_model(read_table(tmp_path / "k.csv", "stiffness"), read_table(tmp_path / "e.csv", "ste"), harmonics=6)
    p = tuple(m.param_vector(omega=1.3, k_scale=0.5, e_scale=2.0))
    t = np.linspace(0.0, 7.0, 41)
    q = np.array([m.system.forcing(float(s), p) for s in t])
    th = 1.3 * t
    kappa = 1 + 0.5 * (0.2 * np.cos(th) - 0.1 * np.sin(3 * th) + 0.05 * np.cos(5 * th + 0.3))
    e2 = 2.0 * (-0.3 * np.sin(th) - 4 * 0.07 * np.cos(2 * th) + 16 * 0.02 * np.sin(4 * th))
    assert np.max(np.abs(q[:, 0] - kappa)) < 1e-12
    assert np.max(np.abs(q[:, 1] - (-1.3 ** 2 * e2))) < 1e-12


def test_spline_form_is_the_periodic_cubic_spline_and_its_second_derivative(tmp_path):
    n = 40
    ph = np.arange(n) / n
    rng = np.random.default_rng(3)
    k = 2.0 + 0.3 * rng.random(n)
    e = 0.1 * rng.standard_normal(n)
    write_table(tmp_path / "k.csv", ph, k, "k")
    write_table(tmp_path / "e.csv", ph, e, "e")
    m = mesh_model(read_table(tmp_path / "k.csv", "stiffness"), read_table(tmp_path / "e.csv", "ste"), points=40)
    theta = 2 * np.pi * np.arange(n + 1) / n
    sk = CubicSpline(theta, np.append(k, k[0]) / k.mean(), bc_type="periodic")
    se = CubicSpline(theta, np.append(e, e[0]), bc_type="periodic")
    p = tuple(m.param_vector(omega=0.7))
    t = np.linspace(0.0, 25.0, 57)  # more than two mesh cycles
    q = np.array([m.system.forcing(float(s), p) for s in t])
    th = np.mod(0.7 * t, 2 * np.pi)
    assert np.max(np.abs(q[:, 0] - sk(th))) < 1e-12
    assert np.max(np.abs(q[:, 1] - (-0.49 * se(th, 2)))) < 1e-12


def test_example_square_wave_table():
    t = read_table(EXAMPLE, "stiffness")
    assert t.n_points == 200 and math.isclose(t.values.mean(), 4.12e8)
    m = mesh_model(t, harmonics=16)
    # the first harmonic of a pulse of height k2 - k1 over 0.6 of the cycle: 2 (k2 - k1) sin(0.6 π) / π, over the mean
    first = math.hypot(m.params["k_c1"], m.params["k_s1"])
    assert math.isclose(first, 2 * 2.2e8 * math.sin(0.6 * math.pi) / math.pi / 4.12e8, rel_tol=1e-4)
    assert m.params["e_c1"] == 0.25  # no STE table: the paper's fe cos θ


def test_system_reference_resolves_in_another_process():
    s = fourier_system(3)
    ref = system_ref(s)
    assert ref == "gear_sim.mesh.system:FOURIER_3" and resolve_system(ref) is s
    code = f"from gear_sim.analysis.catalog import resolve_system; print(resolve_system({ref!r}).n_params)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(5 + 4 * 3)


def _write(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(n, value=lambda i: 1.0 + 0.1 * i, header="phase,k", end=None):
    lines = [header] + [f"{i / n},{value(i)}" for i in range(n)]
    if end is not None:
        lines.append(f"1.0,{end}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, line, bound", [
    (_rows(10, lambda i: "nan" if i == 4 else 1.0), 7, "k must be finite, got 'nan'"),
    (_rows(10, lambda i: -2.0 if i == 7 else 1.0), 10, "stiffness must be > 0, got -2"),
    (_rows(10, lambda i: 0.0 if i == 0 else 1.0), 3, "stiffness must be > 0, got 0"),
    (_rows(10, end=5.0), 13, "not periodic: the value at the end of the cycle must equal the first"),
    (_rows(10).replace("0.9,", "1.3,"), 12, "not periodic: phase must lie within one mesh cycle"),
    (_rows(7), None, "at least 8 points over the cycle, got 7"),
], ids=["nan", "negative", "zero", "closing-row-differs", "beyond-one-cycle", "seven-points"])
def test_bad_tables_name_the_file_the_line_and_the_bound(tmp_path, text, line, bound):
    path = _write(tmp_path, "# comment\n" + text)  # line numbers count the comment line too
    with pytest.raises(TableError) as exc:
        read_table(path, "stiffness")
    msg = str(exc.value)
    assert str(path) in msg and bound in msg
    if line is not None:
        assert f"line {line}:" in msg


def test_seven_points_with_a_closing_row_are_too_few(tmp_path):
    path = _write(tmp_path, _rows(7, end=1.0))
    with pytest.raises(TableError, match="at least 8 points over the cycle, got 7"):
        read_table(path, "stiffness")


def test_a_series_that_goes_non_positive_is_refused(tmp_path):
    # a narrow deep notch: the truncated series undershoots below zero next to it
    ph = np.arange(64) / 64
    write_table(tmp_path / "k.csv", ph, np.where(np.abs(ph - 0.5) < 0.05, 0.001, 1.0), "k")
    table = read_table(tmp_path / "k.csv", "stiffness")
    with pytest.raises(TableError, match=r"k\.csv: stiffness must be > 0 over the cycle, but its 16-harmonic series "
                                         r"reaches -0\.13"):
        mesh_model(table, harmonics=16)


def test_harmonics_above_the_tables_resolution_are_refused(tmp_path):
    k, _ = cosine_tables(tmp_path, n=16)
    with pytest.raises(TableError, match=r"k\.csv: harmonics must be between 1 and 7"):
        mesh_model(k, harmonics=8)


def test_cli_bad_table_exits_2_naming_file_line_and_bound(sim_cli, tmp_path):
    bad = _write(tmp_path, _rows(10, lambda i: -1.0 if i == 3 else 1.0))
    r = sim_cli("bifurcation", "--mesh-table", str(bad), "--out", str(tmp_path / "a"))
    assert r.returncode == 2, r.stderr
    assert f"{bad}: line 5: stiffness must be > 0, got -1" in r.stderr
    r = sim_cli("basins", "--ste-table", str(EXAMPLE), "--out", str(tmp_path / "b"))
    assert r.returncode == 2, r.stderr
    assert f"{EXAMPLE}: line 6: the STE column must be one of ['e', 'e_um'], got 'k_n_per_m'" in r.stderr
    r = sim_cli("continuation", "--mesh-table", str(EXAMPLE), "--set", "k1=0.1", "--out", str(tmp_path / "c"))
    assert r.returncode == 2 and "--set k1: --mesh-table gives it" in r.stderr
    # with a gear pair the stiffness is physical: its column must name the unit
    gear = REPO / "msg_configs" / "gears" / "nasa_spur.yaml"
    rel = _write(tmp_path, _rows(10), "relative.csv")
    r = sim_cli("bifurcation", "--mesh-table", str(rel), "--gear", str(gear), "--out", str(tmp_path / "d"))
    assert r.returncode == 2, r.stderr
    assert (f"{rel}: line 1: a gear pair's stiffness table names its unit: the value column must be one of "
            "['k_n_per_m', 'k_n_per_um'], got 'k'") in r.stderr


def test_cli_runs_a_sweep_with_a_table(sim_cli, tmp_path):
    out = tmp_path / "bif"
    r = sim_cli("bifurcation", "--mesh-table", str(EXAMPLE), "--harmonics", "1", "--start", "0.5", "--stop", "0.6",
                "--num", "4", "--transient", "20", "--record", "4", "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    with np.load(out / "bifurcation.npz") as z:
        assert z["points"].shape == (4, 4, 2) and np.all(np.isfinite(z["points"]))


def test_trajectory_kernel_steps_as_the_section_kernel(tmp_path):
    # both tabulate the forcing once per period: the trajectory's section points are poincare's
    m = mesh_model(read_table(EXAMPLE, "stiffness"), harmonics=8)
    for system, p in ((GEAR_PAIR, GEAR_PAIR.param_vector(omega=0.9)), (m.system, m.param_vector(omega=0.9))):
        K = kernels_for(system)
        traj = K.trajectory(p, np.array([1.2, 0.0]), 200, 5, 4)
        pts, _ = K.poincare(p[None, :], np.array([[1.2, 0.0]]), 200, 5, 4)
        assert np.array_equal(traj[200::200, 1:3], pts[0])
