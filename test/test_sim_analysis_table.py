"""gear_sim.analysis.table and .cells: the result tables, rendered column by column, against Python's
own formatting and the csv module, and as Parquet."""
import csv
import io

import numpy as np
import pyarrow.parquet as pq
import pytest

from gear_sim.analysis import cells
from gear_sim.analysis.orbit import OrbitDiagram, SweepSettings
from gear_sim.analysis.table import Column, csv_bytes, write_blocks, write_rows, write_table


def _texts(chars, lens):
    return [bytes(chars[i, :lens[i]]).decode() for i in range(len(lens))]


def _awkward_values():
    rng = np.random.default_rng(7)
    powers = 10.0 ** np.arange(-25, 25)
    return np.concatenate([
        rng.standard_normal(20000) * 10.0 ** rng.integers(-15, 18, 20000),
        rng.integers(-10 ** 6, 10 ** 6, 5000) / 16.0,          # exact binary fractions: rounding ties
        np.round(rng.standard_normal(5000), 5),
        powers, np.nextafter(powers, 0.0), np.nextafter(powers, np.inf), -powers,
        [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 0.5, 1.5, 2.5, 0.125, 0.0625, 5e-324, 2.2250738585072014e-308,
         1.7976931348623157e308, 9.9999999999995, 99999999999.95, 999999999999.5, 0.00009999999999995, 123456789012345.0],
    ])


@pytest.mark.parametrize("prec", [1, 2, 6, 8, 10, 12, 15, 17])
def test_render_g_gives_the_characters_of_python_format(prec):
    x = _awkward_values()
    assert _texts(*cells.render_g(x, prec)) == [format(float(v), f".{prec}g") for v in x]


def test_render_d_gives_the_characters_of_str():
    x = np.array([0, 7, -7, 10, -100, 123456789, np.iinfo(np.int64).max, np.iinfo(np.int64).min + 1])
    assert _texts(*cells.render_d(x)) == [str(int(v)) for v in x]


def test_rows_are_written_as_csv_dictwriter_writes_them(tmp_path):
    rows = [dict(id=0, label="period-1, mesh", kind='a "quoted" kind', max_exponent=np.float64(-0.0123456789012345),
                 fraction=1 / 3, regime=None, flag=True, small=np.float32(0.1)),
            dict(id=1, label="chaotic", kind="line\nbreak", max_exponent=float("nan"), fraction=1e-20, regime="",
                 flag=False, small=np.int16(-3))]
    ref = io.StringIO(newline="")
    w = csv.DictWriter(ref, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    path = write_rows(tmp_path / "rows.csv", rows)
    assert path.read_bytes() == ref.getvalue().encode()
    assert write_rows(tmp_path / "none", [], empty=("direction",)).read_bytes() == b"direction\r\n"


def _reference_orbit_csv(d: OrbitDiagram) -> bytes:
    """The orbit diagram's CSV as a csv.writer loop over every point writes it."""
    fh = io.StringIO(newline="")
    w = csv.writer(fh)
    head = [d.param_name, "k", "x1", "x2", "x1_min", "x1_max"] + (["lambda1", "lambda2"] if d.exponents is not None else [])
    w.writerow(head)
    for i, val in enumerate(d.values):
        for k in range(d.points.shape[1]):
            row = [f"{val:.10g}", k, f"{d.points[i, k, 0]:.12g}", f"{d.points[i, k, 1]:.12g}",
                   f"{d.extremes[i, 0]:.12g}", f"{d.extremes[i, 1]:.12g}"]
            if d.exponents is not None:
                row += [f"{d.exponents[i, 0]:.8g}", f"{d.exponents[i, 1]:.8g}"]
            w.writerow(row)
    return fh.getvalue().encode()


@pytest.mark.parametrize("with_exponents", [True, False])
def test_orbit_csv_is_the_row_loop_csv(tmp_path, with_exponents):
    rng = np.random.default_rng(3)
    n, r = 37, 11
    pts = rng.standard_normal((n, r, 2)) * 10.0 ** rng.integers(-6, 6, (n, r, 2))
    pts[3, 2] = [np.nan, np.inf]
    d = OrbitDiagram(system="s", param_name="omega", values=np.linspace(0.1, 2.0, n), points=pts,
                     extremes=rng.standard_normal((n, 4)), params=np.zeros((n, 2)), param_names=("a", "b"),
                     settings=SweepSettings(), exponents=rng.standard_normal((n, 2)) if with_exponents else None)
    assert d.save_csv(tmp_path / "o.csv").read_bytes() == _reference_orbit_csv(d)


def test_repeating_columns_and_blocks(tmp_path):
    a, b = np.array([0.5, 1.5, 2.5]), np.array([10.0, 20.0])
    cols = [Column("a", a, ".3g"), Column("b", b, ".3g", every=3), Column("n", np.arange(6), "d"),
            Column("kind", np.array([1, 0, 1, 1, 0, 0]), labels=["x, y", "z"])]
    text = csv_bytes(cols).decode()
    assert text.splitlines() == ["a,b,n,kind", '0.5,10,0,z', '1.5,10,1,"x, y"', '2.5,10,2,z',
                                 '0.5,20,3,z', '1.5,20,4,"x, y"', '2.5,20,5,"x, y"']
    halves = [[Column("a", a, ".3g"), Column("b", b[:1], ".3g", every=3), Column("n", np.arange(3), "d"),
               Column("kind", np.array([1, 0, 1]), labels=["x, y", "z"])],
              [Column("a", a, ".3g"), Column("b", b[1:], ".3g", every=3), Column("n", np.arange(3, 6), "d"),
               Column("kind", np.array([1, 0, 0]), labels=["x, y", "z"])]]
    assert write_blocks(tmp_path / "t", halves).read_bytes() == text.encode()


def test_parquet_keeps_the_values_unrounded(tmp_path):
    x = np.random.default_rng(5).standard_normal(1000)
    cols = [Column("v", np.linspace(0, 1, 10), ".10g", every=100), Column("x", x, ".12g"),
            Column("k", np.arange(100), "d"), Column("kind", np.arange(1000) % 2, labels=["even", "odd"])]
    path = write_table(tmp_path / "t.csv", cols, "parquet")
    assert path.name == "t.parquet" and not (tmp_path / "t.csv").exists()
    t = pq.read_table(path)
    assert t.column_names == ["v", "x", "k", "kind"]
    assert np.array_equal(t["x"].to_numpy(), x)  # bit for bit, no printed precision
    assert np.array_equal(t["v"].to_numpy(), np.repeat(np.linspace(0, 1, 10), 100))
    assert np.array_equal(t["k"].to_numpy(), np.tile(np.arange(100), 10))
    assert t["kind"].to_pylist()[:3] == ["even", "odd", "even"]
    csv_rows = write_table(tmp_path / "t", cols).read_text().splitlines()
    assert len(csv_rows) == 1 + t.num_rows


def test_unknown_format_is_refused(tmp_path):
    with pytest.raises(ValueError, match="format must be one of"):
        write_table(tmp_path / "t", [Column("a", [1.0])], "xlsx")
    assert not list(tmp_path.iterdir())
