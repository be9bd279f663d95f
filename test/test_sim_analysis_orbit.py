"""gear_sim.analysis.orbit: Poincaré sections and orbit diagrams (any system, workers, lanes, validation)."""
import numpy as np
import pytest

from gear_sim.analysis.classify import detect_period
from gear_sim.analysis.orbit import orbit_diagram, poincare_section
from gear_sim.model import GEAR_PAIR
from gear_sim.params import GearParams, ParameterError
from gear_sim.systems import DUFFING


def test_omega_1_2_is_period_2():
    pts = poincare_section(GEAR_PAIR, GearParams(omega=1.2))
    assert detect_period(pts) == 2
    assert abs(pts[0, 0] - pts[1, 0]) > 0.1


def test_analysis_accepts_another_system_orbit_diagram():
    d = orbit_diagram(DUFFING, "gamma", np.linspace(0.2, 0.5, 8), n_transient=100, n_record=20, workers=1)
    assert d.points.shape == (8, 20, 2)
    assert d.param_name == "gamma" and d.system == "duffing"
    assert np.all(np.isfinite(d.points))


def test_results_identical_with_one_and_two_workers():
    values = np.linspace(0.9, 1.9, 40)
    a = orbit_diagram(GEAR_PAIR, "omega", values, n_transient=60, n_record=20, lyapunov=True, n_lyap=40, workers=1)
    b = orbit_diagram(GEAR_PAIR, "omega", values, n_transient=60, n_record=20, lyapunov=True, n_lyap=40, workers=2)
    assert np.array_equal(a.points, b.points)
    assert np.array_equal(a.exponents, b.exponents)
    assert np.array_equal(a.extremes, b.extremes)


def test_a_lane_does_not_depend_on_its_batch():
    alone = orbit_diagram(GEAR_PAIR, "omega", [1.6], n_transient=50, n_record=10, workers=1)
    among = orbit_diagram(GEAR_PAIR, "omega", np.linspace(1.0, 1.6, 20), n_transient=50, n_record=10, workers=1)
    # same value, different lane position: compare the last entry of a padded batch too
    assert np.array_equal(alone.points[0], among.points[-1])


def test_sweep_validation_errors():
    with pytest.raises(ParameterError, match="omega must be > 0"):
        orbit_diagram(GEAR_PAIR, "omega", [0.0, 1.0])
    with pytest.raises(ParameterError, match="unknown parameter 'omgea'"):
        orbit_diagram(GEAR_PAIR, "omgea", [1.0])
    with pytest.raises(ParameterError, match="n_lyap must be >= n_record"):
        orbit_diagram(GEAR_PAIR, "omega", [1.0], n_record=50, lyapunov=True, n_lyap=10)
