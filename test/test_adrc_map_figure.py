"""The gain map's figure: the stable region outlined along the cell edges, closed at the borders, percent bars."""
from __future__ import annotations

import numpy as np
import pytest

from gear_adrc.gainmap import MAP_METRICS, GainMap
from gear_adrc.plotting import cell_edges, map_axes

#: a stable region touching the left and bottom borders, with a notch and a separate island
STABLE = np.array([[1, 1, 1, 0, 0],
                   [1, 0, 1, 0, 1],
                   [1, 1, 1, 0, 0],
                   [0, 0, 0, 0, 0]], dtype=bool)


def _map(log_x: bool) -> GainMap:
    x = np.geomspace(2e4, 1e5, 5) if log_x else np.linspace(0.0, 0.002, 5)
    y = np.linspace(50.0, 110.0, 4)
    red = np.where(STABLE, 0.9, 0.3)
    metrics = {n: np.full(STABLE.shape, 1.0) for n, _ in MAP_METRICS}
    metrics["ptp_reduction"] = red
    metrics["mesh_fraction"] = np.where(STABLE, 1.0, 0.6)
    valid = np.ones(STABLE.shape, dtype=bool)
    return GainMap("beta3", x, "beta1", y, metrics, STABLE.copy(), valid, ~STABLE, [""] * STABLE.size)


@pytest.mark.parametrize("log_x", [False, True])
def test_the_outline_runs_along_cell_edges_and_is_closed_at_the_borders(log_x):
    # matplotlib imported here, not when the module is collected: every pytest process of test.sh's
    # parts collects every test file, and this was the only one that imported it
    import matplotlib.pyplot as plt
    from matplotlib.path import Path as MplPath

    gm = _map(log_x)
    fig, ax = map_axes(gm, "ptp_reduction", "peak-to-peak reduction of u", log_x=log_x)
    try:
        lines = [ln for ln in ax.lines if ln.get_gid() == "stable-outline"]
        assert lines, "no outline drawn"
        xe, ye = cell_edges(gm.x, log_x), cell_edges(gm.y)
        loops = []
        for ln in lines:
            v = np.column_stack(ln.get_data())
            # every vertex on a cell corner, every segment along one cell side
            assert np.all(np.isclose(v[:, :1], xe[None, :], rtol=1e-12).any(axis=1))
            assert np.all(np.isclose(v[:, 1:], ye[None, :], rtol=1e-12).any(axis=1))
            d = np.diff(v, axis=0)
            assert np.all((d[:, 0] == 0) != (d[:, 1] == 0))
            assert np.array_equal(v[0], v[-1]), "open outline"
            loops.append(MplPath(v))
        # the outline encloses exactly the stable cells (even-odd over the loops): the border ones too
        for iy, yc in enumerate(gm.y):
            for ix, xc in enumerate(gm.x):
                inside = sum(p.contains_point((xc, yc)) for p in loops) % 2 == 1
                assert inside == STABLE[iy, ix], (iy, ix)
        # the outline reaches the left and bottom borders of the grid
        allv = np.concatenate([np.column_stack(ln.get_data()) for ln in lines])
        assert np.isclose(allv[:, 0].min(), xe[0]) and np.isclose(allv[:, 1].min(), ye[0])
        # the colour bar shows percent, as the command line prints
        bar = fig.axes[-1]
        assert "%" in bar.get_ylabel()
        lo, hi = ax.collections[0].get_clim()
        assert lo == pytest.approx(30.0) and hi == pytest.approx(90.0)
    finally:
        plt.close(fig)


def test_cell_edges_lie_between_the_centres():
    assert np.allclose(cell_edges(np.array([0.0, 1.0, 2.0])), [-0.5, 0.5, 1.5, 2.5])
    assert np.allclose(cell_edges(np.array([1.0, 100.0]), log=True), [0.1, 10.0, 1000.0])
    e = cell_edges(np.array([3.0]))
    assert e[0] < 3.0 < e[1]
