"""gear_sim.plain (the plant's step in plain Python, no numba) against the compiled kernels, bit for bit."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gear_sim import plain
from gear_sim.kernels import plant_step
from gear_sim.model import backlash, gear_disturbance, gear_disturbance_cos
from gear_sim.params import GearParams
from gear_sim.plant import GearPlant


@pytest.mark.parametrize("omega, fe, substeps", [(0.5, 0.25, 10), (1.6, 0.25, 10), (2.0, 0.6, 3), (1.4, 1.2, 1)])
def test_held_step_equals_the_compiled_kernel_bit_for_bit(omega, fe, substeps):
    """Every state and phase of a long run with random held inputs (impacts on both sides included, the
    phase re-anchored as the plant does) is the same double."""
    params = GearParams(omega=omega, fe=fe)
    p_tup = tuple(float(x) for x in params.as_array())
    kernel = plant_step()
    rng = np.random.default_rng(int(omega * 10) + substeps)
    vs = rng.standard_normal(3000) * 0.8
    h, lows = 0.01 * 3, []
    cr, sr, hm = plain.phase_rotation(omega, h, substeps)
    a = b = (1.2, 0.0, *plain.phase_anchor(omega, 0.0))
    for k, v in enumerate(vs):
        t = k * h
        if k % plain.PHASE_ANCHOR_SAMPLES == 0:
            anchor = plain.phase_anchor(omega, t)
            a, b = (*a[:2], *anchor), (*b[:2], *anchor)
        assert gear_disturbance_cos(a[0], a[2], p_tup) == plain.disturbance_cos(b[0], b[2], p_tup)
        a = kernel(p_tup, *a, cr, sr, hm, h, substeps, float(v))
        b = plain.held_step(p_tup, *b, cr, sr, hm, h, substeps, float(v))
        assert a == b, f"sample {k}: compiled {a} != plain {b}"
        lows.append(a[0])
    assert min(lows) < 1.0  # the run left the mesh: the backlash branches were exercised
    # the carried phase is cos/sin of omega t (to round-off)
    assert abs(a[2] - np.cos(omega * len(vs) * h)) < 1e-12 and abs(a[3] - np.sin(omega * len(vs) * h)) < 1e-12


def test_disturbance_is_the_compiled_one():
    p = tuple(float(x) for x in GearParams(omega=1.3, fe=0.4).as_array())
    for x1, t in ((1.3, 0.7), (0.2, 12.5), (-1.7, 301.01)):
        assert gear_disturbance(x1, t, np.array(p)) == plain.disturbance(x1, t, p)
        assert plain.disturbance(x1, t, p) == plain.disturbance_cos(x1, math.cos(p[4] * t), p)


def test_unit_backlash_is_the_compiled_one():
    for u in (-2.5, -1.0, -0.3, 0.0, 1.0, 1.0 + 1e-12, 3.0):
        assert plain.unit_backlash(u) == backlash(u)


def test_plain_plant_equals_the_compiled_plant():
    """GearPlant(compiled=False): the same states, counters and disturbance as the default plant."""
    kw = dict(h=0.01, substeps=10, x0=(1.2, 0.0), noise_std=0.01, noise_seed=3, actuator_limit=0.5,
              control_enable_time=0.2)
    a = GearPlant(GearParams(omega=1.6), **kw)
    b = GearPlant(GearParams(omega=1.6), **kw, compiled=False)
    rng = np.random.default_rng(0)
    for k in range(2000):
        assert a.measure() == b.measure()
        assert a.disturbance() == b.disturbance()
        v = float(rng.standard_normal())
        a.step(v)
        b.step(v)
        if k == 1000:
            for plant in (a, b):
                plant.set_params(GearParams(omega=1.4))
        assert (a.x1, a.x2, a.t, a.v_applied) == (b.x1, b.x2, b.t, b.v_applied)
    assert (a.clamped_count, a.interlocked_count) == (b.clamped_count, b.interlocked_count)
    assert a.clamped_count > 0 and a.interlocked_count > 0


def test_the_nodes_load_no_numba_scipy_or_matplotlib():
    """Importing either loop node (and building the plain plant) keeps numba, scipy and matplotlib out."""
    code = ("import sys; import gear_sim.nodes.plant, gear_adrc.nodes.controller; "
            "from gear_sim.plant import GearPlant; GearPlant(compiled=False).step(0.1); "
            "print(sorted(m for m in ('numba', 'llvmlite', 'scipy', 'matplotlib') if m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))  # this checkout's code
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
