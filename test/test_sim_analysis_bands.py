"""gear_sim.analysis.bands: the band table of a Lyapunov sweep tells the paper's five-band story."""
import numpy as np
import pytest

from gear_sim.analysis.bands import band_table
from gear_sim.analysis.lyapunov import lyapunov_sweep
from gear_sim.model import GEAR_PAIR


@pytest.mark.slow
def test_band_table_tells_the_papers_five_band_story():
    d = lyapunov_sweep(GEAR_PAIR, "omega", np.linspace(0.1, 2.0, 500), n_periods=300)
    table = band_table(d, GEAR_PAIR, refine=3)
    assert table.story_ok, table.story_problems
    b = {s.index: s for s in table.story}
    # the edges lie where the paper draws them (read off its plots), within a margin
    assert 0.55 < b[1].stop < 0.75          # paper: 0.64
    assert 0.95 < b[2].stop < 1.2           # paper: 1.0
    assert 1.4 < b[3].stop < 1.55           # paper: 1.5
    assert 1.65 < b[4].stop < 1.8           # paper: 1.75
    assert b[5].stop == pytest.approx(2.0)
    events = [e.event for e in table.edges]
    assert events.index("chaos onset") < events.index("chaos end")
    assert any(e.startswith("period doubling 1->2") for e in events)
    assert any(e.startswith("period halving 2->1") for e in events)
    text = table.format()
    assert "matches the paper" in text and "chaos onset" in text


def test_the_table_takes_the_coexistence_windows_of_a_continuation():
    from types import SimpleNamespace

    from gear_sim.analysis.bands import BandTable
    ev = SimpleNamespace(text="#0 (period-1, in mesh) and #1 (period-1, single-sided impact) coexist from omega = 0.6 to 0.7")
    t = BandTable("omega", [], [])
    t.add_coexistence({"up": SimpleNamespace(events=[ev]), "down": SimpleNamespace(events=[])})
    text = t.format()
    assert "sweeping omega up:\n    #0 (period-1, in mesh)" in text and "(one attractor throughout)" in text
    assert t.to_dict()["coexistence"]["up"] == [ev.text]
