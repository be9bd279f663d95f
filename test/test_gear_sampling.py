"""A controller's sample in physical time: f_s = ω0 / h against the mesh frequency (docs/units.md)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from gear_sim.gearpair import MIN_SAMPLES_PER_MESH_PERIOD, load_gear_pair
from report_sessions import ONE_WORKER

GEAR = Path(__file__).resolve().parents[1] / "msg_configs" / "gears" / "nasa_spur.yaml"


def test_sample_rate_and_ratios_to_the_mesh_harmonics():
    g = load_gear_pair(GEAR)
    s = g.sampling(0.01, 0.8)
    assert s.sample_rate_hz == pytest.approx(g.omega0 / 0.01, rel=1e-12)
    assert s.mesh_frequency_hz == pytest.approx(0.8 * g.omega0 / (2 * math.pi), rel=1e-12)
    # in scaled time a mesh period is 2π/ω: 2π/(ω h) samples, whatever the gear pair
    for k, r in zip((1, 2, 3), s.ratios):
        assert r == pytest.approx(2 * math.pi / (0.8 * 0.01) / k, rel=1e-12)
    assert s.resolves and s.warning() is None
    assert f"{s.sample_rate_hz:.6g} Hz" in s.text() and "785.4 samples per mesh period" in s.text()
    # the docs' numbers at 10 000 rpm: 3.81 MHz, 815 samples per mesh period
    s = g.sampling(0.01)
    assert s.sample_rate_hz == pytest.approx(3.81e6, rel=2e-3) and int(s.ratios[0]) == 815


def test_a_rate_that_cannot_resolve_the_mesh_is_warned_with_the_numbers():
    g = load_gear_pair(GEAR)
    coarse = g.sampling(1.0, 2.0)           # π samples per mesh period
    assert not coarse.resolves and coarse.ratios[0] < MIN_SAMPLES_PER_MESH_PERIOD
    w = coarse.warning()
    assert "3.14 samples per mesh period" in w and f"{coarse.mesh_frequency_hz:.6g} Hz" in w
    assert "use h <= 0.314" in w
    assert "Nyquist" in g.sampling(4.0, 2.0).warning()


def test_controller_verb_prints_the_real_sample_rate(capsys, tmp_path):
    from gear_adrc.cli import main
    assert main(["table", "--gear", str(GEAR), "--omega", "0.8", "--duration", "4", "--settle", "2",
                 "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "a sample h = 0.01 is 2.628e-07 s" in out
    assert "785.4 samples per mesh period" in out and "f_s/3f_m = 261.8" in out


@ONE_WORKER
def test_session_report_says_the_real_sample_rate(small, tmp_path, capsys):
    from gear_loop.cli import sim_main
    _, path, _ = small
    assert sim_main(["report", str(path), "--gear", str(GEAR), "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    g = load_gear_pair(GEAR)
    line = g.sampling(0.01, 1.6).text()
    assert line in out
    assert "## Physical time" in (tmp_path / "report.md").read_text() and line in (tmp_path / "report.md").read_text()
