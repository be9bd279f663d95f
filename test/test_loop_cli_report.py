"""gear-sim report (gear_loop.cli.report): the table printed, the folder written, bad input refused."""
from __future__ import annotations

import subprocess
import sys


def _run_cli(*argv, cwd=None):
    import os
    env = dict(os.environ)
    from pathlib import Path
    repo = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([repo] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return subprocess.run([sys.executable, "-m", "gear_loop.cli", *argv], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


def test_cli_prints_the_table_and_writes_the_folder(small, tmp_path):
    d, path, res = small
    out = tmp_path / "rep"
    r = _run_cli("report", str(path), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "controlled" in r.stdout and "uncontrolled" in r.stdout and "ptp_red" in r.stdout
    assert "loop latency" in r.stdout and (out / "report.md").is_file() and (out / "segments.png").is_file()
    assert r.stderr == ""


def test_cli_bad_input_names_the_option(small, tmp_path):
    d, path, res = small
    r = _run_cli("report", str(tmp_path / "missing.mcap"))
    assert r.returncode == 2 and "missing.mcap: no such file" in r.stderr
    (tmp_path / "cut.mcap.part").write_bytes(b"\x89MCAP0\r\n")
    r = _run_cli("report", str(tmp_path / "cut.mcap"))
    assert r.returncode == 2 and "gear-sim recover" in r.stderr
    r = _run_cli("report", str(path), "--settle", "1000", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--settle 1000" in r.stderr
    r = _run_cli("report", str(path), "--control-on", "soon", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--control-on" in r.stderr
    # no scenario beside the file and no --omega: the error says to give --omega
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "s.mcap").write_bytes(path.read_bytes())
    r = _run_cli("report", str(lone / "s.mcap"))
    assert r.returncode == 2 and "--omega" in r.stderr
    r = _run_cli("report", str(lone / "s.mcap"), "--omega", "1.6", "--control-on", "15", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "control on at t = 15 (given)" in r.stdout
