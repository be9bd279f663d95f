"""Dynamics of the gear pair and of other forced systems, against analytic answers
and the paper's qualitative results."""
import numpy as np
import pytest

from gear_sim.analysis.bands import band_table
from gear_sim.analysis.classify import CHAOTIC, PERIODIC, classify_motion, detect_period
from gear_sim.analysis.lyapunov import lyapunov_spectrum, lyapunov_sweep, max_lyapunov
from gear_sim.analysis.orbit import orbit_diagram, poincare_section
from gear_sim.analysis.response import REPRESENTATIVE_OMEGAS, amplitude_spectrum, representative_responses, steady_response
from gear_sim.model import GEAR_PAIR
from gear_sim.params import GearParams, ParameterError
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR

XI = 0.06


@pytest.mark.parametrize("omega", [0.5, 0.8, 2.0])
def test_periodic_responses_have_exponents_near_minus_xi_and_sum_minus_two_xi(omega):
    spec = lyapunov_spectrum(GEAR_PAIR, GearParams(omega=omega), n_periods=300)
    assert spec.max == pytest.approx(-XI, abs=3e-3)
    assert spec.expected_sum == pytest.approx(-2 * XI)
    assert spec.sum_error < 1e-6


def test_chaos_at_omega_1_6():
    spec = lyapunov_spectrum(GEAR_PAIR, GearParams(omega=1.6), n_periods=500)
    assert spec.max > 0.03
    assert spec.sum == pytest.approx(-2 * XI, abs=1e-6)
    assert max_lyapunov(GEAR_PAIR, GearParams(omega=1.6), n_periods=500) == spec.max


def test_omega_0_5_is_period_1_and_stays_in_mesh():
    r = steady_response(GEAR_PAIR, GearParams(omega=0.5))
    assert r.motion.kind == PERIODIC and r.motion.period == 1
    assert np.all(r.section[:, 0] > 1.0)
    assert r.x[:, 0].min() > 1.0
    assert r.motion.regime == "in mesh"


def test_omega_1_2_is_period_2():
    pts = poincare_section(GEAR_PAIR, GearParams(omega=1.2))
    assert detect_period(pts) == 2
    assert abs(pts[0, 0] - pts[1, 0]) > 0.1


def test_linear_oscillator_exponents_are_analytic():
    # underdamped: both exponents equal -zeta; overdamped: -zeta ± sqrt(zeta^2 - k)
    s = lyapunov_spectrum(LINEAR_OSCILLATOR, dict(zeta=0.05, k=1.0), n_periods=200)
    assert np.allclose(s.exponents, [-0.05, -0.05], atol=2e-4)
    s = lyapunov_spectrum(LINEAR_OSCILLATOR, dict(zeta=1.5, k=1.0), n_transient=50, n_periods=50)
    root = np.sqrt(1.5 ** 2 - 1.0)
    assert np.allclose(s.exponents, [-1.5 + root, -1.5 - root], rtol=2e-3)


def test_duffing_classic_chaos_and_periodic_regime():
    chaotic = lyapunov_spectrum(DUFFING, dict(delta=0.3, alpha=-1, beta=1, gamma=0.5, omega=1.2), n_periods=500)
    assert chaotic.max > 0.05
    assert chaotic.sum == pytest.approx(-0.3, abs=1e-6)
    periodic = lyapunov_spectrum(DUFFING, dict(gamma=0.2), n_periods=300)
    assert periodic.max < -0.1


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


def test_detect_period_and_classify_synthetic():
    base = np.array([[1.0, 0.0], [0.5, 0.2], [0.7, -0.1], [0.2, 0.4]])
    assert detect_period(np.tile(base, (10, 1))) == 4
    assert detect_period(np.tile(base[:1], (10, 1))) == 1
    rng = np.random.default_rng(1)
    noise = rng.normal(size=(64, 2))
    assert detect_period(noise) == 0
    assert classify_motion(noise, (0.05, -0.2)).kind == CHAOTIC
    assert classify_motion(noise, (0.0, -0.2)).kind == "quasi-periodic"
    assert classify_motion(np.tile(base, (10, 1)), (-0.06, -0.06)).label == "period-4"


def test_amplitude_spectrum_of_a_known_signal():
    dt = 2 * np.pi / 1000
    t = np.arange(10000) * dt          # a whole number of periods of both tones
    s = 0.3 + 0.7 * np.cos(2.0 * t) + 0.2 * np.sin(5.0 * t)
    f, a = amplitude_spectrum(s, dt)
    assert a[np.argmin(abs(f - 2.0))] == pytest.approx(0.7, rel=1e-9)
    assert a[np.argmin(abs(f - 5.0))] == pytest.approx(0.2, rel=1e-9)
    assert a[0] == pytest.approx(0.0, abs=1e-12)   # mean removed


def test_representative_values_in_one_call():
    rs = representative_responses(GEAR_PAIR, n_periods=40, n_transient=200)
    assert [r.omega for r in rs] == list(REPRESENTATIVE_OMEGAS)
    by = {r.omega: r for r in rs}
    assert by[0.5].motion.label == "period-1, in mesh"
    assert by[0.8].motion.regime == "single-sided impact" and by[0.8].motion.period == 1
    assert by[1.6].motion.kind == CHAOTIC
    # spectrum of the period-2 response has a sub-harmonic at ω/2
    r = by[1.2]
    half = r.amplitude[np.argmin(abs(r.order - 0.5))]
    assert half > 0.05


def test_sweep_validation_errors():
    with pytest.raises(ParameterError, match="omega must be > 0"):
        orbit_diagram(GEAR_PAIR, "omega", [0.0, 1.0])
    with pytest.raises(ParameterError, match="unknown parameter 'omgea'"):
        orbit_diagram(GEAR_PAIR, "omgea", [1.0])
    with pytest.raises(ParameterError, match="n_lyap must be >= n_record"):
        orbit_diagram(GEAR_PAIR, "omega", [1.0], n_record=50, lyapunov=True, n_lyap=10)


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
