"""gear_sim.analysis.lyapunov: exponents of the gear pair (periodic near -xi, chaos at omega = 1.6)
and of other forced systems, against analytic answers and the paper's qualitative results."""
import numpy as np
import pytest

from gear_sim.analysis.lyapunov import lyapunov_spectrum, max_lyapunov
from gear_sim.model import GEAR_PAIR
from gear_sim.params import GearParams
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
