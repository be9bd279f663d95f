"""GearPlant: its settings table, the actuator interlock and the clamp (applied once, in step), the held
input of a step and the compiled plant step against the reference integrator."""
import inspect
import math

import numpy as np
import pytest

from gear_sim.integrate import integrate_held
from gear_sim.model import rhs
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS, PLANT_SETTINGS, GearPlant


def test_constructor_defaults_are_the_table_defaults():
    sig = inspect.signature(GearPlant.__init__).parameters
    for s in PLANT_SETTINGS:
        if s.name in ("initial_u", "initial_du"):
            continue
        assert sig[s.name].default == s.default, s.name
    assert sig["x0"].default == (PLANT_DEFAULTS["initial_u"], PLANT_DEFAULTS["initial_du"])
    p = GearPlant()
    assert (p.h, p.substeps, p.x1, p.x2, p.noise_std, p.noise_seed, p.control_enable_time) == \
        (0.01, 10, 1.2, 0.0, 0.0, 0, 0.0) and math.isinf(p.actuator_limit)


def test_interlock_applies_zero_before_control_enable_time_and_counts_it():
    plant = GearPlant(GearParams(omega=1.6), control_enable_time=0.05)
    free = GearPlant(GearParams(omega=1.6))
    for k in range(10):
        assert plant.interlocked() == (k < 5)
        assert plant.actuation(0.7) == (0.0 if k < 5 else 0.7)
        plant.step(0.7)
        free.step(0.0 if k < 5 else 0.7)
        assert plant.v_applied == (0.0 if k < 5 else 0.7)
    assert plant.interlocked_count == 5 and plant.clamped_count == 0
    assert (plant.x1, plant.x2) == (free.x1, free.x2)   # the same arithmetic as applying 0 by hand
    plant2 = GearPlant(control_enable_time=0.05)
    for _ in range(3):
        plant2.step(0.0)                               # zero commands are not counted as gated
    assert plant2.interlocked_count == 0


def test_clamp_is_applied_once_in_step_and_counted():
    plant = GearPlant(actuator_limit=0.3)
    assert plant.actuation(0.5) == 0.3 and plant.actuation(-0.5) == -0.3 and plant.actuation(0.1) == 0.1
    assert plant.clamped_count == 0                    # actuation() counts nothing
    for v in (0.5, -0.5, 0.1, 0.3):
        plant.step(v)
    assert plant.clamped_count == 2 and plant.v_applied == 0.3


def test_from_settings_and_setting_errors():
    settings = {**PLANT_DEFAULTS, "substeps": 4, "initial_u": 0.5, "control_enable_time": 1.0, "lockstep": True}
    p = GearPlant.from_settings(GearParams(), settings)
    assert (p.substeps, p.x1, p.control_enable_time) == (4, 0.5, 1.0)
    with pytest.raises(ParameterError, match="control_enable_time must be >= 0, got -1"):
        GearPlant(control_enable_time=-1.0)
    with pytest.raises(ParameterError, match="noise_seed must be an integer >= 0"):
        GearPlant(noise_seed=-3)
    with pytest.raises(ParameterError, match="h must be > 0"):
        GearPlant(h=0.0)
    p.set_control_enable_time(0.0)
    assert not p.interlocked()
    assert np.isfinite(p.state).all()


def test_held_input_enters_as_b0_v():
    # inside the backlash with no forcing terms that matter: u'' = fav + fe w^2 cos + v
    p = GearParams(xi=0.0, k1=0.0, fe=0.0, fav=0.0, omega=1.0)
    plant = GearPlant(p, h=0.5, substeps=5, x0=(0.0, 0.0))
    plant.step(0.8)
    x1, x2, t = plant.x1, plant.x2, plant.t
    assert x1 == pytest.approx(0.5 * 0.8 * 0.5 ** 2, rel=1e-12)  # free flight: x = v t^2 / 2
    assert x2 == pytest.approx(0.8 * 0.5, rel=1e-12)
    assert t == pytest.approx(0.5)


def test_compiled_plant_step_equals_reference_integrator():
    params = GearParams(omega=1.6)
    plant = GearPlant(params, h=0.01, substeps=10, x0=(1.2, 0.0))
    vs = np.sin(np.arange(300) * 0.05)
    for v in vs:
        plant.step(v)
    _, ys = integrate_held(lambda t, y, u: rhs(t, y, params, u), 0.0, [1.2, 0.0], 0.01, 300, 10, vs)
    assert np.max(np.abs(ys[-1] - plant.state)) < 1e-12
    assert plant.t == pytest.approx(3.0, abs=1e-15)


@pytest.mark.parametrize("compiled", [False, True])
def test_a_prepared_step_is_the_step_to_the_bit_and_a_changed_command_or_setting_integrates_again(compiled):
    """prepare(v) integrates ahead; step(v) takes that result only where the integration's inputs are
    the same: the same sample, the same v applied after the interlock and the clamp (also -0.0 against
    0.0), the same gear parameters (set_params re-anchors the phase)."""
    kw = dict(actuator_limit=0.5, control_enable_time=0.3, compiled=compiled)
    a, b = GearPlant(GearParams(omega=1.6), **kw), GearPlant(GearParams(omega=1.6), **kw)
    rng = np.random.default_rng(1)
    for k in range(2000):
        v = float(rng.standard_normal())
        b.prepare(v if k % 3 else v + 1.0)  # every third prepared for another command
        if k == 700:
            a.set_actuator_limit(0.2), b.set_actuator_limit(0.2)
        if k == 900:
            a.set_params(GearParams(omega=1.2)), b.set_params(GearParams(omega=1.2))
        a.step(v)
        b.step(v)
        assert (a.x1, a.x2, a.phase, a.v_applied) == (b.x1, b.x2, b.phase, b.v_applied), k
    assert a.clamped_count == b.clamped_count > 0 and a.interlocked_count == b.interlocked_count > 0
    # a result prepared for a sample that has passed is not taken
    b.prepare(0.25)
    a.step(0.1), b.step(0.1)
    a.step(0.25), b.step(0.25)
    assert (a.x1, a.x2) == (b.x1, b.x2)
    # the prepared result is what step computes: taking it changes the state as a fresh step would
    c = GearPlant(GearParams(omega=1.6), **kw)
    c.prepare(0.4)
    before = (c.x1, c.x2, c.t)
    assert (c.x1, c.x2, c.t) == before  # prepare changes nothing
    c.step(-0.0)  # not the command prepared (0.4); -0.0 integrates afresh
    d = GearPlant(GearParams(omega=1.6), **kw)
    d.step(-0.0)
    assert (c.x1, c.x2) == (d.x1, d.x2)
