"""The gear-sim verbs as a user runs them: files written, numbers printed, bad input refused."""
import json
import subprocess
import sys

import numpy as np
import pytest


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "gear_sim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_bifurcation_writes_png_npz_csv(tmp_path):
    out = tmp_path / "bif"
    r = run_cli("bifurcation", "--start", "1.1", "--stop", "1.3", "--num", "20", "--transient", "100",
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


def test_bands_prints_table_and_check_passes(tmp_path):
    r = run_cli("bands", "--num", "300", "--refine", "2", "--out", str(tmp_path), "--quiet", "--check")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Five-band story (matches the paper)" in r.stdout
    data = json.loads((tmp_path / "bands.json").read_text())
    assert [b["index"] for b in data["story"]] == [1, 2, 3, 4, 5]
    assert (tmp_path / "bands.png").stat().st_size > 10_000


def test_response_default_values(tmp_path):
    r = run_cli("response", "--omega", "0.5", "1.6", "--periods", "30", "--transient", "150",
                "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "period-1, in mesh" in r.stdout and "chaotic" in r.stdout
    assert (tmp_path / "responses.png").exists() and (tmp_path / "response_omega_1.6.png").exists()


def test_lyapunov_sum_check_printed(tmp_path):
    r = run_cli("lyapunov", "--start", "1.5", "--stop", "1.7", "--num", "8", "--periods", "100",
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
def test_bad_input_is_refused_with_a_clear_message(tmp_path, args, message):
    r = run_cli(*args, "--out", str(tmp_path)) if args[0] != "physical" else run_cli(*args)
    assert r.returncode == 2
    assert message in r.stderr


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli("bifurcation", "--num", "2", "--out", str(blocker / "sub"))
    assert r.returncode == 2 and "cannot create output folder" in r.stderr
