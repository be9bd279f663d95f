"""The physical gear pair (gear_sim.gearpair): gear files, the dimensionless set, conversions back."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gear_sim.gearpair import GearPair, load_gear_pair
from gear_sim.params import GearParams, ParameterError, PhysicalGearParams, from_physical

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "msg_configs" / "gears" / "nasa_spur.yaml"

TOML = """
name = "toml pair"
[pinion]
teeth = 20
base_radius = "30 mm"
[mesh]
equivalent_mass = "0.5 kg"
stiffness = 2.0e8
stiffness_variation = "1.5e7 N/m"
damping = "800 N*s/m"
backlash = "0.1 mm"
ste_amplitude = "10 um"
[operating]
torque = "50 N*m"
speed = "314.159 rad/s"
"""


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.fixture()
def toml_pair(tmp_path):
    p = tmp_path / "pair.toml"
    p.write_text(TOML)
    return load_gear_pair(p)


def test_toml_units_are_read_into_si(toml_pair):
    g = toml_pair
    assert g.name == "toml pair" and g.teeth == 20
    assert rel(g.base_radius_m, 0.03) < 1e-15 and rel(g.equivalent_mass_kg, 0.5) < 1e-15
    assert rel(g.stiffness_variation_N_per_m, 1.5e7) < 1e-15 and rel(g.damping_Ns_per_m, 800.0) < 1e-15
    assert rel(g.backlash_m, 1e-4) < 1e-15 and rel(g.ste_amplitude_m, 1e-5) < 1e-15
    assert rel(g.speed_rpm, 314.159 * 60 / (2 * math.pi)) < 1e-14


@pytest.mark.parametrize("rpm,torque,backlash", [(None, None, None), (1234.5, 7.5, 80.0), (25000.0, -3.0, 12.5)])
def test_round_trip_physical_dimensionless_physical_is_exact(toml_pair, rpm, torque, backlash):
    g = toml_pair
    p = g.params_at(rpm, torque, backlash)
    back = g.physical_of(p, backlash)
    want = dict(speed_rpm=rpm or g.speed_rpm, torque_Nm=torque or g.torque_Nm,
                stiffness_variation_N_per_m=g.stiffness_variation_N_per_m, damping_Ns_per_m=g.damping_Ns_per_m,
                ste_amplitude_m=g.ste_amplitude_m)
    for k, v in want.items():
        assert rel(back[k], v) < 1e-12, (k, back[k], v)
    # and every conversion back: time, frequency, speed, displacement, force
    tau = np.array([0.0, 0.37, 12.0, 1e3])
    assert np.allclose(g.seconds(tau) * g.omega0, tau, rtol=1e-12, atol=0)
    assert rel(g.rpm_at(g.omega_at(4321.0)), 4321.0) < 1e-12
    assert rel(g.hz_at(p.omega), g.mesh_frequency_hz(rpm)) < 1e-12
    assert rel(g.torque_at(g.fav_at(torque, backlash), backlash), torque or g.torque_Nm) < 1e-12
    b_um = (backlash or g.backlash_m * 1e6) / 2
    assert rel(g.dte_um(1.7, backlash), 1.7 * b_um) < 1e-12


def test_mesh_force_and_dynamic_factor_against_the_dimensional_formula(toml_pair):
    g = toml_pair
    p = g.params_at()
    tau = np.linspace(0.0, 20.0, 57)
    u = 1.0 + p.fav + 0.8 * np.sin(1.3 * tau)
    du = 0.8 * 1.3 * np.cos(1.3 * tau)
    b = g.backlash_m / 2
    t = tau / g.omega0
    x, dx = b * u, b * g.omega0 * du
    k = g.stiffness_N_per_m + g.stiffness_variation_N_per_m * np.cos(g.omega_h() * t)
    f = np.where(x > b, x - b, np.where(x < -b, x + b, 0.0))
    want = k * f + g.damping_Ns_per_m * dx
    got = g.mesh_force_N(u, du, tau, p)
    assert np.max(np.abs(got - want)) / np.max(np.abs(want)) < 1e-12
    kv = g.dynamic_factor(u, du, tau, p)
    assert rel(kv, np.max(np.abs(want)) / (g.torque_Nm / g.base_radius_m)) < 1e-12
    # static equilibrium without stiffness variation: the mesh force is the static force, K_v = 1
    p0 = p.with_(k1=0.0)
    assert rel(g.dynamic_factor(np.full(5, 1.0 + p.fav), np.zeros(5), tau[:5], p0), 1.0) < 1e-12


def test_inertia_form_agrees_with_from_physical():
    g = load_gear_pair(EXAMPLE)
    Rp, Rg = g.base_radius_m, g.base_radius_gear_m
    nd = from_physical(PhysicalGearParams(
        Ip=g.inertia_pinion_kgm2, Ig=g.inertia_gear_kgm2, Rp=Rp, Rg=Rg, k0=g.stiffness_N_per_m,
        k1=g.stiffness_variation_N_per_m, C=g.damping_Ns_per_m, b=g.backlash_m / 2, em=g.ste_amplitude_m,
        Tp=g.torque_Nm, Tg=g.torque_Nm * Rg / Rp, omega_h=g.omega_h()))
    mine = g.scales_at()
    assert rel(mine.omega0, nd.omega0) < 1e-12 and rel(mine.mean_force, nd.mean_force) < 1e-12
    for k, v in nd.params.to_dict().items():
        assert rel(getattr(mine.params, k), v) < 1e-12, k


def test_worked_example_by_hand():
    """The README's and docs/units.md's worked example, computed by hand from the file's numbers."""
    g = load_gear_pair(EXAMPLE)
    I, rb = 3.06e-4, 41.77e-3               # identical gears: me = I / (2 rb²)
    me = I / (2 * rb ** 2)
    k0 = 127e6                              # 127 N/µm
    w0 = math.sqrt(k0 / me)
    assert rel(g.equivalent_mass_kg, me) < 1e-12 and abs(me - 0.08769) < 1e-5
    assert g.stiffness_N_per_m == k0
    assert rel(g.omega0, w0) < 1e-12 and abs(w0 - 38056) < 1
    assert abs(g.natural_frequency_hz - 6056.8) < 0.1
    assert abs(g.resonance_rpm - 60 * w0 / (2 * math.pi) / 28) < 1e-9 and abs(g.resonance_rpm - 12979) < 1
    assert abs(g.mesh_frequency_hz(10000) - 4666.67) < 0.01
    p = g.params_at()
    assert abs(p.omega - 0.7705) < 1e-4 and abs(p.fav - 0.1998) < 1e-4
    assert abs(p.xi - 0.06) < 1e-12 and abs(p.k1 - 0.06) < 1e-12 and abs(p.fe - 0.25) < 1e-12


def _write(tmp_path, text, name="g.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = EXAMPLE.read_text()


@pytest.mark.parametrize("old,new,needle", [
    ("backlash: 40 um", "backlash: -40 um", "mesh.backlash must be > 0 m"),
    ("backlash: 40 um", "backlash: 40 N", "mesh.backlash: '40 N' is not in units of m"),
    ("speed: 10000 rpm", "speed: 50 Hz", "operating.speed: give a rotational speed in rpm"),
    ("speed: 10000 rpm", "speed: 0 rpm", "operating.speed must be > 0 rpm"),
    ("teeth: 28\n  base_radius: 41.77 mm\n  inertia: 3.06e-4 kg*m^2\ngear", "teeth: 2.5\n  base_radius: 41.77 mm\n"
     "  inertia: 3.06e-4 kg*m^2\ngear", "pinion.teeth must be a whole number"),
    ("stiffness_variation: 0.06", "stiffness_variation: 1.5", "mesh.stiffness_variation must be < mesh.stiffness"),
    ("damping: 0.06", "dampnig: 0.06", "unknown key 'mesh.dampnig'"),
    ("ste_amplitude: 5 um", "ste_amplitude: five um", "mesh.ste_amplitude: cannot read"),
    ("  torque: 21.2 N*m", "", "missing ['operating.torque']"),
])
def test_bad_gear_files_name_the_file_the_key_and_the_bound(tmp_path, old, new, needle):
    assert old in BASE
    p = _write(tmp_path, BASE.replace(old, new))
    with pytest.raises(ParameterError) as e:
        load_gear_pair(p)
    assert needle in str(e.value) and str(p) in str(e.value)


def test_unreadable_and_unparsable_files(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        load_gear_pair(tmp_path / "absent.yaml")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_gear_pair(_write(tmp_path, "[pinion\n", "bad.toml"))
    with pytest.raises(ParameterError, match="either mesh.equivalent_mass or"):
        load_gear_pair(_write(tmp_path, BASE.replace("mesh:\n", "mesh:\n  equivalent_mass: 1 kg\n")))


def test_direct_construction_is_validated():
    with pytest.raises(ParameterError, match="stiffness_N_per_m must be > 0"):
        GearPair(teeth=10, base_radius_m=0.02, equivalent_mass_kg=1.0, stiffness_N_per_m=0.0,
                 stiffness_variation_N_per_m=0.0, damping_Ns_per_m=1.0, backlash_m=1e-5, ste_amplitude_m=0.0,
                 torque_Nm=1.0, speed_rpm=100.0)
    assert isinstance(load_gear_pair(EXAMPLE).params_at(rpm=500.0), GearParams)


@pytest.mark.parametrize("doc", ["README.md", "docs/units.md"])
def test_the_worked_example_as_written_in_the_docs(doc):
    """The numbers the README and docs/units.md print for the example file, each recomputed by hand."""
    text = (ROOT / doc).read_text(encoding="utf-8")
    assert "nasa_spur.yaml" in text
    I, rb, z = 3.06e-4, 41.77e-3, 28
    me = I / (2 * rb ** 2)
    k0 = 20.0 * 6.35 * 1e6                  # 20 N/(mm µm) x 6.35 mm, in N/m
    w0 = math.sqrt(k0 / me)
    fn = w0 / (2 * math.pi)
    n = 60 * fn / z
    g = load_gear_pair(EXAMPLE)
    thousands = lambda x: f"{x:,.0f}".replace(",", " ")  # noqa: E731 -- 38 056
    for written, value, mine in [(f"{me:.4f} kg", me, g.equivalent_mass_kg),
                                 (f"{k0 / 1e6:.0f} N/µm", k0, g.stiffness_N_per_m),
                                 (f"{thousands(w0)} rad/s", w0, g.omega0),
                                 (f"{fn:.0f} Hz", fn, g.natural_frequency_hz),
                                 (f"{thousands(n)} rpm", n, g.resonance_rpm)]:
        assert written in text, f"{doc} should say {written!r}"
        assert rel(mine, value) < 1e-12, written
