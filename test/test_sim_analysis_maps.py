"""gear_sim.analysis.maps: tiles, resume, bit-identity, files, bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gear_sim.analysis.maps import FIELDS, MapFolderError, MapSettings, load_map, parameter_map, write_csv
from gear_sim.analysis.orbit import SweepSettings, orbit_diagram
from gear_sim.execution import Backend
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.plotting import plot_parameter_map

W = np.linspace(0.4, 1.9, 9)
FE = np.linspace(0.0, 0.5, 7)
SETTINGS = MapSettings(sweep=SweepSettings(100, 60, 24, 60), n_ics=3, tile=4)


def _arrays(m):
    return {k: np.array(m.array(k)) for k in FIELDS}


@pytest.fixture(scope="module")
def serial_map(tmp_path_factory):
    return parameter_map(GEAR_PAIR, "omega", W, "fe", FE, folder=tmp_path_factory.mktemp("serial"),
                         settings=SETTINGS, backend=Backend("serial"))


def test_each_cell_is_the_sweep_at_its_parameters(serial_map):
    m = serial_map
    assert m.tiles_total == 3 * 2 and m.tiles_computed == 6
    lam = np.array(m.max_exponent)
    assert lam.shape == (7, 9)
    row = orbit_diagram(GEAR_PAIR, "omega", W, base=dict(fe=float(FE[3])), steps_per_period=100, n_transient=60,
                        n_record=24, lyapunov=True, n_lyap=60, workers=1)
    np.testing.assert_array_equal(lam[3], row.exponents[:, 0])
    motion = np.array(m.motion)
    assert m.labels[motion[0, 0]] == "period-1, in mesh"           # no transmission error: in mesh
    assert np.all(np.array(m.attractors) >= 1)


@pytest.mark.parametrize("backend", [Backend("pool", workers=2), Backend("dask", workers=2, scheduler="local")],
                         ids=["pool", "dask-local"])
def test_the_pool_and_a_local_cluster_give_the_same_map_bit_for_bit(serial_map, tmp_path, backend):
    m = parameter_map(GEAR_PAIR, "omega", W, "fe", FE, folder=tmp_path, settings=SETTINGS, backend=backend)
    a, b = _arrays(m), _arrays(serial_map)
    for k in FIELDS:
        np.testing.assert_array_equal(a[k], b[k])
    assert m.labels == serial_map.labels


def test_an_interrupted_map_resumes_from_its_tiles(serial_map, tmp_path):
    done = []

    def stop_after_two(tile):
        done.append(tile.index)
        if len(done) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        parameter_map(GEAR_PAIR, "omega", W, "fe", FE, folder=tmp_path, settings=SETTINGS,
                      backend=Backend("serial"), on_tile=stop_after_two)
    assert len(list((tmp_path / "tiles").glob("tile_*.npz"))) == 2
    m = parameter_map(GEAR_PAIR, "omega", W, "fe", FE, folder=tmp_path, settings=SETTINGS, backend=Backend("serial"))
    assert (m.tiles_reused, m.tiles_computed) == (2, 4)
    for k in FIELDS:
        np.testing.assert_array_equal(_arrays(m)[k], _arrays(serial_map)[k])
    # another map in the same folder is refused, unless restarted
    with pytest.raises(MapFolderError, match="holds a different map"):
        parameter_map(GEAR_PAIR, "omega", W, "xi", FE, folder=tmp_path, settings=SETTINGS, backend=Backend("serial"))


def test_files_png_npz_csv(serial_map, tmp_path):
    m = load_map(serial_map.folder)
    png = plot_parameter_map(m, tmp_path / "m.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(m.folder / "map.npz") as z:
        np.testing.assert_array_equal(z["max_exponent"], np.array(m.max_exponent))
        np.testing.assert_array_equal(z["values1"], W)
    lines = write_csv(m, tmp_path / "m.csv").read_text().splitlines()
    assert lines[0] == "omega,fe,motion,period,max_exponent,attractors" and len(lines) == 1 + 63
    assert json.loads((m.folder / "map.json").read_text())["complete"] is True


@pytest.mark.parametrize("args, words", [
    (("omega", [1.0], "fe", FE), "a grid of one cell is not a map"),
    (("omega", W, "stiffness", FE), "unknown parameter 'stiffness'"),
    (("omega", W, "omega", FE), "must differ"),
    (("omega", [0.5, np.inf], "fe", FE), "must be finite"),
    (("omega", [-1.0, 1.0], "fe", FE), "omega must be > 0"),
])
def test_bad_input_is_refused_naming_it(args, words, tmp_path):
    with pytest.raises(ParameterError, match=words):
        parameter_map(GEAR_PAIR, *args, folder=tmp_path, settings=SETTINGS, backend=Backend("serial"))
