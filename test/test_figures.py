"""The shared figure code: the section-point image, the response rows cut from one image, --no-figures."""
import subprocess
import sys
import textwrap

import numpy as np
from PIL import Image

from gear_sim.figure import pyplot, save
from gear_sim.plotting import plot_responses, section_image


def test_section_image_darkens_exactly_the_cells_with_points():
    values = np.linspace(0.0, 1.0, 5)
    points = np.array([[0.1, 0.1, 0.1], [0.5, np.nan, 0.5], [0.9, 0.9, 0.9], [0.2, 0.8, np.nan], [0.5, 0.5, 0.5]])
    fig, ax = pyplot().subplots()
    image = section_image(ax, values, points, alpha=0.5, rows=10)
    a = np.asarray(image.get_array())
    assert a.shape == (10, 5)
    # three points at one place: 1 - 0.5^3; two: 1 - 0.5^2; none: 0 (transparent); NaN is no point
    assert np.isclose(a[:, 0].max(), 0.875) and np.isclose(a[:, 1].max(), 0.75)
    assert np.count_nonzero(a[:, 3]) == 2 and np.isclose(a[:, 3].max(), 0.5)
    assert np.count_nonzero(a) == 6
    lo, hi = ax.get_ylim()
    assert lo < 0.1 and hi > 0.9
    pyplot().close(fig)


class _Motion:
    label = "period-1"


class _Response:
    def __init__(self, omega, n=40, periods=12):
        t = np.linspace(0.0, periods * 2 * np.pi / omega, periods * n + 1)
        self.t, self.omega, self.motion, self.exponents = t, omega, _Motion(), np.array([-0.1, -0.2])
        self.x = np.column_stack([np.cos(omega * t), -omega * np.sin(omega * t)])
        self.section = self.x[::n][:periods]
        self.order = np.linspace(0.0, 5.0, 50)
        self.amplitude = np.exp(-self.order)


def test_responses_rows_are_cut_from_the_one_image(tmp_path):
    rs = [_Response(w) for w in (0.5, 1.0, 1.5)]
    rows = [tmp_path / f"r{k}.png" for k in range(3)]
    whole = plot_responses(rs, tmp_path / "all.png", each=rows)
    big = np.asarray(Image.open(whole))
    parts = [np.asarray(Image.open(p)) for p in rows]
    assert all(p.shape[1] == big.shape[1] for p in parts)
    assert all(0.2 * big.shape[0] < p.shape[0] < 0.45 * big.shape[0] for p in parts)
    # each row is a band of the whole image, in order from the top
    tops = []
    for p in parts:
        first = np.flatnonzero((big == p[0]).all(axis=(1, 2)))
        hits = [y for y in first if y + p.shape[0] <= big.shape[0] and np.array_equal(big[y:y + p.shape[0]], p)]
        assert len(hits) == 1
        tops.append(hits[0])
    assert tops == sorted(tops)


def test_save_writes_a_png_and_closes_the_figure(tmp_path):
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    p = save(fig, tmp_path / "f.png", dpi=50)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)


def test_no_figures_writes_the_results_without_importing_matplotlib(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        from gear_sim.cli import main
        rc = main(["bifurcation", "--start", "1.1", "--stop", "1.2", "--num", "3", "--transient", "10",
                   "--record", "4", "--out", {str(tmp_path)!r}, "--quiet", "--no-figures"])
        assert rc == 0
        assert "matplotlib" not in sys.modules, "matplotlib imported"
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "bifurcation.csv").exists() and (tmp_path / "bifurcation.npz").exists()
    assert not list(tmp_path.glob("*.png"))
