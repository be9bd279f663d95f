"""gear_sim.analysis.classify: period detection and motion classification on synthetic sections."""
import numpy as np

from gear_sim.analysis.classify import CHAOTIC, classify_motion, detect_period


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
