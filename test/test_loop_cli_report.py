"""gear-sim report (gear_loop.cli.report): the table printed, the folder written, bad input refused."""
from __future__ import annotations


def test_cli_prints_the_table_and_writes_the_folder(sim_cli, small, tmp_path):
    d, path, res = small
    out = tmp_path / "rep"
    r = sim_cli("report", str(path), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "controlled" in r.stdout and "uncontrolled" in r.stdout and "ptp_red" in r.stdout
    assert "loop latency" in r.stdout and (out / "report.md").is_file() and (out / "segments.png").is_file()
    assert r.stderr == ""


def test_cli_bad_input_names_the_option(sim_cli, small, tmp_path):
    d, path, res = small
    r = sim_cli("report", str(tmp_path / "missing.mcap"))
    assert r.returncode == 2 and "missing.mcap: no such file" in r.stderr
    (tmp_path / "cut.mcap.part").write_bytes(b"\x89MCAP0\r\n")
    r = sim_cli("report", str(tmp_path / "cut.mcap"))
    assert r.returncode == 2 and "gear-sim recover" in r.stderr
    r = sim_cli("report", str(path), "--settle", "1000", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--settle 1000" in r.stderr
    r = sim_cli("report", str(path), "--control-on", "soon", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--control-on" in r.stderr
    # no scenario beside the file and no --omega: the error says to give --omega
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "s.mcap").write_bytes(path.read_bytes())
    r = sim_cli("report", str(lone / "s.mcap"))
    assert r.returncode == 2 and "--omega" in r.stderr
    r = sim_cli("report", str(lone / "s.mcap"), "--omega", "1.6", "--control-on", "15", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "control on at t = 15 (given)" in r.stdout


def test_cli_cut_off_file_one_line_error_and_no_report_folder(sim_cli, small, tmp_path):
    """A finished file cut in the middle (not a .part): one line naming the byte and the recover
    command, and no report/ folder (or --out folders) left behind; an existing folder is kept as it was."""
    import re
    d, path, res = small
    data = path.read_bytes()
    sess = tmp_path / "s"
    sess.mkdir()
    cut = sess / "session.mcap"
    cut.write_bytes(data[:len(data) // 2])
    (sess / "scenario.yaml").write_bytes((d / "scenario.yaml").read_bytes())
    r = sim_cli("report", str(cut), "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert re.search(r"cut off or damaged at byte \d+", lines[0]), lines[0]
    assert f"gear-sim recover {cut} -o FIXED.mcap" in lines[0]
    assert "opcode" not in lines[0] and "exceeds limit" not in lines[0]
    assert sorted(p.name for p in sess.iterdir()) == ["scenario.yaml", "session.mcap"]
    r = sim_cli("report", str(cut), "--out", str(tmp_path / "a" / "b"), "--quiet")
    assert r.returncode == 2 and not (tmp_path / "a").exists()
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "old.txt").write_text("mine")
    r = sim_cli("report", str(cut), "--out", str(keep), "--quiet")
    assert r.returncode == 2 and [p.name for p in keep.iterdir()] == ["old.txt"]


def test_cli_failure_after_writing_removes_only_what_it_wrote(small, tmp_path, monkeypatch):
    """A report that fails after writing some files: a folder it created goes; in a folder that
    existed, only the files it wrote go."""
    import argparse
    import pytest
    import gear_loop.report.make as make
    from gear_loop.cli import report as cli_report
    from gear_loop.errors import ReportError
    from gear_sim.cli.common import UsageError

    def half_written(session, out, **kw):
        (out / "time_history.png").write_bytes(b"partial")
        raise ReportError("failed half way")

    monkeypatch.setattr(make, "make_report", half_written)
    d, path, res = small
    parser = argparse.ArgumentParser()
    cli_report.add_arguments(parser)
    new = tmp_path / "new" / "report"
    with pytest.raises(UsageError, match="failed half way"):
        cli_report.run(parser.parse_args([str(path), "--out", str(new), "--quiet"]))
    assert not (tmp_path / "new").exists()
    old = tmp_path / "old"
    old.mkdir()
    (old / "notes.txt").write_text("mine")
    with pytest.raises(UsageError, match="failed half way"):
        cli_report.run(parser.parse_args([str(path), "--out", str(old), "--quiet"]))
    assert [p.name for p in old.iterdir()] == ["notes.txt"]
