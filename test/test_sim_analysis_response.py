"""gear_sim.analysis.response: steady responses of the gear pair, the amplitude spectrum, the representative values."""
import numpy as np
import pytest

from gear_sim.analysis.classify import CHAOTIC, PERIODIC
from gear_sim.analysis.response import REPRESENTATIVE_OMEGAS, amplitude_spectrum, representative_responses, steady_response
from gear_sim.model import GEAR_PAIR
from gear_sim.params import GearParams


def test_omega_0_5_is_period_1_and_stays_in_mesh():
    r = steady_response(GEAR_PAIR, GearParams(omega=0.5))
    assert r.motion.kind == PERIODIC and r.motion.period == 1
    assert np.all(r.section[:, 0] > 1.0)
    assert r.x[:, 0].min() > 1.0
    assert r.motion.regime == "in mesh"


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
