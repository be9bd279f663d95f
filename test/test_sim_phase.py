"""The plant's excitation phase (gear_sim.plain): the angle-addition recurrence between exact anchors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_sim import plain
from gear_sim.params import GearParams
from gear_sim.plant import GearPlant


@pytest.mark.parametrize("omega, substeps", [(0.5, 10), (1.6, 10), (2.0, 3)])
def test_the_recurrence_stays_within_1e_12_of_cos_over_a_million_samples(omega, substeps):
    """The production recurrence (gear_sim.plain.phase_source, run on arrays: every anchor window of a
    10^6-sample run at once) against cos(φ_a + m Δ) = cos φ_a cos mΔ - sin φ_a sin mΔ from the anchor's
    exact values, at every RK4 node of every substep."""
    h, n, N = 0.01, 1_000_000, plain.PHASE_ANCHOR_SAMPLES
    ta = np.arange(0, n, N) * h                          # the anchor times t_k = k h, k % N == 0
    c0 = np.array([plain.phase_anchor(omega, t)[0] for t in ta])
    s0 = np.array([plain.phase_anchor(omega, t)[1] for t in ta])
    cr, sr, hm = plain.phase_rotation(omega, h, substeps)
    nodes = [None] * 3
    ns = {"c": c0.copy(), "s": s0.copy(), "cr": cr, "sr": sr, "hm": hm, "q": nodes}
    step = compile("\n".join(plain.phase_source("c", "s", lambda i: f"q[{i}]", "")), "<phase>", "exec")
    delta = omega * h / substeps                         # the substep's angle; the nodes at 0, 1/2 and 1 of it
    worst, m = 0.0, 0
    for _ in range(N * substeps):
        exec(step, ns)
        for i, q in enumerate(nodes):
            a = (m + 0.5 * i) * delta
            exact = c0 * math.cos(a) - s0 * math.sin(a)
            worst = max(worst, float(np.max(np.abs(q - exact))))
        m += 1
    assert m == N * substeps
    assert worst <= 1e-12, worst
    # the carried sine stays on the circle too
    assert float(np.max(np.abs(ns["c"] ** 2 + ns["s"] ** 2 - 1.0))) < 1e-12


def test_the_plant_reanchors_every_N_samples_and_when_omega_changes():
    N = plain.PHASE_ANCHOR_SAMPLES
    for compiled in (True, False):
        plant = GearPlant(GearParams(omega=1.3), compiled=compiled)
        assert plant.phase == (1.0, 0.0)
        for k in range(1, 2 * N + 3):
            plant.step(0.05)
            exact = plain.phase_anchor(1.3, plant.t)
            if k % N == 0:
                assert plant.phase == exact, k
            else:
                assert max(abs(a - b) for a, b in zip(plant.phase, exact)) < 1e-13, k
        plant.set_params(GearParams(omega=0.9))
        assert plant.phase == plain.phase_anchor(0.9, plant.t)
        x3 = plant.disturbance()
        assert x3 == plain.disturbance_cos(plant.x1, math.cos(0.9 * plant.t), tuple(GearParams(omega=0.9).as_array()))
