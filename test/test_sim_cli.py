"""The gear-sim verbs as a user runs them: files written, numbers printed, bad input refused."""
import json
import subprocess
import sys

import numpy as np
import pytest


def test_bifurcation_writes_png_npz_csv(sim_cli, tmp_path):
    out = tmp_path / "bif"
    r = sim_cli("bifurcation", "--start", "1.1", "--stop", "1.3", "--num", "20", "--transient", "100",
                "--record", "16", "--out", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert "20 values of omega" in r.stdout
    assert "bifurcation over omega: 20/20" in r.stderr     # progress lines
    png = (out / "bifurcation.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    with np.load(out / "bifurcation.npz") as z:
        assert z["points"].shape == (20, 16, 2)
        assert np.allclose(z["values"], np.linspace(1.1, 1.3, 20))
    lines = (out / "bifurcation.csv").read_text().splitlines()
    assert lines[0].startswith("omega,k,x1,x2") and len(lines) == 1 + 20 * 16
    meta = json.loads((out / "bifurcation.json").read_text())
    assert meta["settings"]["n_transient"] == 100


def test_format_parquet_writes_the_tables_as_parquet(sim_cli, tmp_path):
    import pyarrow.parquet as pq
    out = tmp_path / "bif"
    r = sim_cli("bifurcation", "--start", "1.1", "--stop", "1.3", "--num", "6", "--transient", "20",
                "--record", "5", "--lyapunov", "--periods", "10", "--out", str(out), "--workers", "1", "--quiet",
                "--format", "parquet")
    assert r.returncode == 0, r.stderr
    assert not (out / "bifurcation.csv").exists() and "bifurcation.parquet" in r.stdout
    t = pq.read_table(out / "bifurcation.parquet")
    assert t.column_names == ["omega", "k", "x1", "x2", "x1_min", "x1_max", "lambda1", "lambda2"]
    with np.load(out / "bifurcation.npz") as z:
        assert np.array_equal(t["x1"].to_numpy(), z["points"][:, :, 0].ravel())
        assert np.array_equal(t["lambda1"].to_numpy(), np.repeat(z["exponents"][:, 0], 5))
    bad = sim_cli("bifurcation", "--num", "6", "--format", "xlsx", "--out", str(out))
    assert bad.returncode == 2 and "--format" in bad.stderr


def test_bands_prints_table_and_check_passes(sim_cli, tmp_path):
    r = sim_cli("bands", "--num", "300", "--refine", "2", "--out", str(tmp_path), "--quiet", "--check")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Five-band story (matches the paper)" in r.stdout
    data = json.loads((tmp_path / "bands.json").read_text())
    assert [b["index"] for b in data["story"]] == [1, 2, 3, 4, 5]
    assert (tmp_path / "bands.png").stat().st_size > 10_000


def test_response_default_values(sim_cli, tmp_path):
    r = sim_cli("response", "--omega", "0.5", "1.6", "--periods", "30", "--transient", "150",
                "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "period-1, in mesh" in r.stdout and "chaotic" in r.stdout
    assert (tmp_path / "responses.png").exists() and (tmp_path / "response_omega_1.6.png").exists()


def test_lyapunov_sum_check_printed(sim_cli, tmp_path):
    r = sim_cli("lyapunov", "--start", "1.5", "--stop", "1.7", "--num", "8", "--periods", "100",
                "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    err = float(r.stdout.split("max |λ1 + λ2 - trace| = ")[1].split()[0])
    assert err < 1e-6


@pytest.mark.parametrize("args, message", [
    (["bifurcation", "--start", "0"], "--start must be > 0 for omega"),
    (["bifurcation", "--start", "2", "--stop", "1"], "--stop must be > --start"),
    (["bifurcation", "--set", "xi=-1"], "xi must be >= 0, got -1"),
    (["bifurcation", "--set", "zeta=1"], "--set zeta: unknown parameter"),
    (["bifurcation", "--num", "1"], "--num must be >= 2"),
    (["bifurcation", "--system", "pendulum"], "unknown system 'pendulum'"),
    (["physical", "--Ip", "-1", "--Ig", "1", "--Rp", "1", "--Rg", "1", "--k0", "1", "--k1", "0", "--C", "0",
      "--b", "1", "--em", "0", "--Tp", "0", "--Tg", "0", "--omega_h", "1"], "Ip must be > 0, got -1"),
])
def test_bad_input_is_refused_with_a_clear_message(sim_cli, tmp_path, args, message):
    r = sim_cli(*args, "--out", str(tmp_path)) if args[0] != "physical" else sim_cli(*args)
    assert r.returncode == 2
    assert message in r.stderr


def test_unwritable_output_folder(sim_cli, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = sim_cli("bifurcation", "--num", "2", "--out", str(blocker / "sub"))
    assert r.returncode == 2 and "cannot create output folder" in r.stderr


def test_basins_writes_image_numbers_and_fractions(sim_cli, tmp_path):
    r = sim_cli("basins", "--system", "duffing", "--set", "gamma=0.05", "--box", "-2", "2", "-2", "2",
                "--grid", "40", "30", "--workers", "2", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("period-1") == 2 and "basin fraction" in r.stdout
    assert "basins: 1456/1456" in r.stderr          # progress: pilot (256) + grid (1200)
    with np.load(tmp_path / "basins.npz") as z:
        assert z["labels"].shape == (30, 40) and set(np.unique(z["labels"])) == {0, 1}
    assert len((tmp_path / "basins.csv").read_text().splitlines()) == 1 + 1200
    assert (tmp_path / "attractors.csv").read_text().count("period-1") == 2
    assert (tmp_path / "basins.png").stat().st_size > 10_000


def test_continuation_prints_coexistence_and_writes_files(sim_cli, tmp_path):
    r = sim_cli("continuation", "--start", "0.5", "--stop", "0.8", "--num", "16", "--ics", "16",
                "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "sweeping omega up:" in r.stdout and "sweeping omega down:" in r.stdout
    assert "period-1, in mesh and period-1, single-sided impact coexist from omega" in r.stdout
    data = json.loads((tmp_path / "continuation.json").read_text())
    assert set(data["events"]) == {"up", "down"}
    assert (tmp_path / "continuation.png").stat().st_size > 10_000
    with np.load(tmp_path / "continuation.npz") as z:
        assert z["up_present"].shape[1] == 16


def test_map_writes_png_npz_csv_and_resumes(sim_cli, tmp_path):
    args = ["map", "--num1", "8", "--num2", "6", "--steps-per-period", "100", "--transient", "50", "--record", "16",
            "--periods", "50", "--ics", "2", "--tile", "4", "--out", str(tmp_path)]
    r = sim_cli(*args)
    assert r.returncode == 0, r.stderr
    assert "4 tiles computed, 0 reused" in r.stdout and "map omega x fe: 48/48" in r.stderr
    with np.load(tmp_path / "map.npz") as z:
        assert z["max_exponent"].shape == (6, 8)
    assert len((tmp_path / "map.csv").read_text().splitlines()) == 1 + 48
    assert (tmp_path / "map.png").stat().st_size > 10_000
    again = sim_cli(*args, "--quiet")
    assert again.returncode == 0 and "0 tiles computed, 4 reused" in again.stdout
    other = sim_cli(*args[:-2], "--p2", "xi", "--out", str(tmp_path), "--quiet")
    assert other.returncode == 2 and "holds a different map" in other.stderr


@pytest.mark.parametrize("args, message", [
    (["basins", "--box", "1", "1", "0", "1"], "--box is empty: the x1 upper bound must be > the lower one"),
    (["basins", "--box", "0", "1", "0", "inf"], "--box: the x2 bounds must be finite"),
    (["basins", "--grid", "1", "40"], "--grid must be >= 2, got 1"),
    (["basins", "--set", "zeta=1"], "--set zeta: unknown parameter of gear_pair"),
    (["basins", "--set", "omega=0"], "omega must be > 0"),
    (["basins", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "1", "--grid", "4", "4"],
     "cannot reach the Dask scheduler within 1 s"),
    (["basins", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0"],
     "--scheduler-timeout must be a finite number of seconds > 0, got 0"),
    (["continuation", "--param", "zeta"], "--param zeta: unknown parameter of gear_pair"),
    (["continuation", "--start", "1", "--stop", "1"], "--stop must be > --start"),
    (["continuation", "--start", "nan"], "--start and --stop must be finite"),
    (["continuation", "--box", "0", "1", "2", "2"], "--box is empty: the x2 upper bound"),
    (["map", "--p2", "zeta"], "--p2 zeta: unknown parameter of gear_pair"),
    (["map", "--num1", "1"], "--num1 must be >= 2, got 1"),
    (["map", "--range1", "1", "0.5"], "--range1: HIGH must be > LOW"),
    (["map", "--range2", "0", "inf"], "--range2 must be finite"),
    (["map", "--p1", "fe", "--p2", "fe"], "--p1 and --p2 must differ"),
])
def test_attractor_verbs_refuse_bad_input_naming_it(sim_cli, tmp_path, args, message):
    r = sim_cli(*args, "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr


def test_bands_gains_the_coexistence_windows_of_a_continuation(sim_cli, tmp_path):
    r = sim_cli("bands", "--start", "0.4", "--stop", "1.0", "--num", "31", "--refine", "0", "--periods", "100",
                "--coexistence", "16", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "Coexisting attractors (global continuation" in r.stdout
    assert "period-1, in mesh and period-1, single-sided impact coexist from omega" in r.stdout
    data = json.loads((tmp_path / "bands.json").read_text())
    assert set(data["coexistence"]) == {"up", "down"}


@pytest.mark.parametrize("args, message", [
    (["live", "--port", "70000"], "--port must be in 0..65535, got 70000"),
    (["live", "--queue-depth", "0"], "--queue-depth must be >= 1"),
    (["live", "--status-interval", "0"], "--status-interval must be > 0"),
])
def test_live_refuses_bad_input_naming_it(sim_cli, args, message):
    r = sim_cli(*args)
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_live_refuses_a_taken_port_naming_it(ros_env):
    import socket

    with socket.socket() as s:  # a port that is taken (on localhost only)
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "gear_sim.cli", "live", "--port", str(port)], capture_output=True,
                           text=True, timeout=120, env=ros_env)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"--port {port}: cannot serve on 127.0.0.1:{port}" in r.stderr and "--port 0" in r.stderr
