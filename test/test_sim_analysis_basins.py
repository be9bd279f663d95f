"""gear_sim.analysis.basins: basin images, early stopping, fractions, files."""
from __future__ import annotations

import json

import numpy as np

from gear_sim.analysis.attractors import Box, SearchSettings
from gear_sim.analysis.basins import basins_fractions, basins_of_attraction
from gear_sim.execution import Backend
from gear_sim.model import GEAR_PAIR
from gear_sim.plotting import plot_basins
from gear_sim.systems import DUFFING

SERIAL = Backend("serial")
BOX = Box((-2.0, -2.0), (2.0, 2.0))


def test_double_well_basins_are_mirror_images_and_fractions_agree_within_sampling_error():
    kw = dict(box=BOX, shape=(61, 61), backend=SERIAL)
    b0 = basins_of_attraction(DUFFING, dict(gamma=0.05), **kw)
    bh = basins_of_attraction(DUFFING, dict(gamma=0.05), settings=SearchSettings(phase=0.5), **kw)
    assert len(b0.attractors) == len(bh.attractors) == 2
    # the symmetry x(t) -> -x(t + T/2): basin of A at phase 0 = minus the basin of its mirror B at phase 1/2
    partner = {a.id: int(np.argmin([np.abs(b.points[0] + a.points[0]).max() for b in bh.attractors]))
               for a in b0.attractors}
    assert sorted(partner.values()) == [0, 1]
    mapped = np.vectorize(partner.get)(b0.labels)
    assert np.mean(mapped == bh.labels[::-1, ::-1]) >= 0.99
    # random samples: the two fractions agree within three standard errors of their difference
    f, atts = basins_fractions(DUFFING, dict(gamma=0.05), box=BOX, n=2000, seed=7, backend=SERIAL)
    assert len(atts) == 2 and f.diverged == f.unresolved == 0.0
    assert abs(f.fraction[0] - f.fraction[1]) <= 3 * 2 * f.stderr[0]
    assert np.allclose(f.stderr, np.sqrt(f.fraction * (1 - f.fraction) / 2000))


def test_early_stopping_gives_the_same_basins_for_fewer_periods():
    kw = dict(box=Box((-3.0, -3.0), (3.0, 3.0)), shape=(40, 40), backend=SERIAL)
    fast = basins_of_attraction(GEAR_PAIR, dict(omega=0.65), **kw)
    slow = basins_of_attraction(GEAR_PAIR, dict(omega=0.65), early_stopping=False, **kw)
    assert [a.label for a in fast.attractors] == [a.label for a in slow.attractors]
    assert np.mean(fast.labels == slow.labels) >= 0.99
    assert fast.periods_used.sum() < 0.7 * slow.periods_used.sum()
    assert {a.motion.regime for a in fast.attractors} == {"in mesh", "single-sided impact"}


def test_files_hold_the_image_and_the_attractors(tmp_path):
    b = basins_of_attraction(DUFFING, dict(gamma=0.05), box=BOX, shape=(20, 30), backend=SERIAL)
    b.save_npz(tmp_path / "b.npz")
    b.save_csv(tmp_path / "b.csv")
    png = plot_basins(b, tmp_path / "b.png")
    with np.load(tmp_path / "b.npz") as z:
        np.testing.assert_array_equal(z["labels"], b.labels)
        assert z["labels"].shape == (30, 20)
        meta = json.loads(str(z["meta"]))
    assert [a["label"] for a in meta["attractors"]] == ["period-1", "period-1"]
    lines = (tmp_path / "b.csv").read_text().splitlines()
    assert lines[0] == "x,x',label" and len(lines) == 1 + 600
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
