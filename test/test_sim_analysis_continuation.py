"""gear_sim.analysis.continuation: attractors followed over a parameter, both ways, with coexistence windows."""
from __future__ import annotations

import numpy as np
import pytest

from gear_sim.analysis.attractors import Box
from gear_sim.analysis.continuation import UP, coexistence_table, global_continuation, motion_windows
from gear_sim.execution import Backend
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.plotting import plot_continuation
from gear_sim.systems import LINEAR_OSCILLATOR

BOX = Box((-3.0, -3.0), (3.0, 3.0))
OMEGAS = np.linspace(0.5, 0.8, 31)
MESH, IMPACT = "period-1, in mesh", "period-1, single-sided impact"


@pytest.fixture(scope="module")
def gear():
    return global_continuation(GEAR_PAIR, "omega", OMEGAS, box=BOX, n_ics=32, backend=Backend("serial"))


def test_the_gear_pair_in_mesh_and_impact_branches_coexist_over_a_window_in_both_directions(gear, tmp_path):
    for d, c in gear.runs.items():
        windows = motion_windows(c)[(MESH, IMPACT)]
        assert len(windows) == 1, (d, windows)
        lo, hi = (c.values[i] for i in windows[0])
        assert 0.55 < lo < 0.65 and 0.65 < hi < 0.75, (d, lo, hi)
        # one branch carries the in-mesh motion throughout (its identity is kept), another the impact one
        mesh = [b for b in c.branches if MESH in b.labels()]
        assert len(mesh) == 1 and mesh[0].present[0]
        text = coexistence_table(c).format()
        assert f"{MESH} and {IMPACT} coexist from omega = {lo:.4g} to {hi:.4g}" in text
    # hysteresis bookkeeping: up, the in-mesh branch dies at the top of the window; down, it is born there
    up = coexistence_table(gear.runs["up"])
    down = coexistence_table(gear.runs["down"])
    assert any(e.kind == "dies" for e in up.events) and any(e.kind == "born" for e in down.events)
    # fractions: in [0, 1] where present, sum <= 1 per value (fresh samples only)
    for c in gear.runs.values():
        f = np.nansum([b.fraction for b in c.branches], axis=0)
        assert np.all(f <= 1 + 1e-12) and np.all(f > 0.99)
    assert plot_continuation(gear, tmp_path / "c.png").stat().st_size > 10_000
    gear.save_npz(tmp_path / "c.npz")
    assert {r["direction"] for r in gear.rows()} == {"up", "down"}


def test_continuation_is_bit_identical_on_the_pool(gear):
    got = global_continuation(GEAR_PAIR, "omega", OMEGAS, box=BOX, n_ics=32, backend=Backend("pool", workers=2))
    for d in gear.runs:
        a, b = gear.runs[d], got.runs[d]
        assert [x.id for x in a.branches] == [x.id for x in b.branches]
        for x, y in zip(a.branches, b.branches):
            np.testing.assert_array_equal(x.fraction, y.fraction)
            for i in x.members:
                np.testing.assert_array_equal(x.members[i].points, y.members[i].points)


def test_the_linear_oscillator_has_one_branch_over_the_whole_sweep():
    r = global_continuation(LINEAR_OSCILLATOR, "omega", np.linspace(0.5, 1.5, 11), box=BOX, n_ics=16,
                            directions=(UP,), backend=Backend("serial"))
    (c,) = r.runs.values()
    assert len(c.branches) == 1 and c.branches[0].present.all()
    assert np.allclose(c.branches[0].fraction, 1.0)


@pytest.mark.parametrize("kw, words", [
    (dict(values=[0.5]), "at least 2 values"),
    (dict(values=[0.5, np.nan]), "must be finite"),
    (dict(param_name="stiffness"), "unknown parameter 'stiffness'"),
    (dict(directions=("sideways",)), "directions must be among"),
    (dict(n_ics=0), "n_ics must be >= 1"),
])
def test_bad_input_is_refused_naming_it(kw, words):
    args = dict(param_name="omega", values=[0.5, 0.6]) | kw
    with pytest.raises(ParameterError, match=words):
        global_continuation(GEAR_PAIR, args.pop("param_name"), args.pop("values"), box=BOX, **args)
