"""Parameter value objects: validation messages and the physical -> dimensionless map."""
import math

import pytest

from gear_sim.params import GearParams, ParameterError, PhysicalGearParams, from_physical


def test_paper_defaults():
    p = GearParams()
    assert (p.xi, p.k1, p.fe, p.fav) == (0.06, 0.06, 0.25, 0.2)
    assert p.period == pytest.approx(2 * math.pi)


@pytest.mark.parametrize("kwargs, words", [
    (dict(xi=-0.1), ["xi", ">= 0", "-0.1"]),
    (dict(k1=1.0), ["k1", "< 1", "1"]),
    (dict(omega=0.0), ["omega", "> 0", "0"]),
    (dict(fe=float("nan")), ["fe", "finite"]),
    (dict(fav="heavy"), ["fav", "real number", "heavy"]),
])
def test_invalid_values_name_parameter_bound_and_value(kwargs, words):
    with pytest.raises(ParameterError) as info:
        GearParams(**kwargs)
    for w in words:
        assert w in str(info.value)


def test_unknown_key_is_named():
    with pytest.raises(ParameterError, match="omgea"):
        GearParams.from_mapping({"omgea": 1.0})


def _physical_for(xi, k1, fe, fav, omega, me_target=None):
    """Physical quantities built backwards from chosen dimensionless ones."""
    Ip, Ig, Rp, Rg = 2e-3, 5e-3, 0.04, 0.06
    me = Ip * Ig / (Ip * Rg ** 2 + Ig * Rp ** 2)
    k0, b = 2e8, 5e-5
    w0 = math.sqrt(k0 / me)
    Fav = fav * b * k0
    # put the whole mean force on the input torque: Fav = me*Rp*Tp/Ip
    Tp = Fav * Ip / (me * Rp)
    return PhysicalGearParams(Ip=Ip, Ig=Ig, Rp=Rp, Rg=Rg, k0=k0, k1=k1 * k0, C=xi * 2 * me * w0, b=b,
                              em=fe * b, Tp=Tp, Tg=0.0, omega_h=omega * w0), me, w0


def test_from_physical_recovers_dimensionless_parameters():
    phys, me, w0 = _physical_for(0.06, 0.06, 0.25, 0.2, 1.6)
    nd = from_physical(phys)
    assert nd.equivalent_mass == pytest.approx(me, rel=1e-12)
    assert nd.omega0 == pytest.approx(w0, rel=1e-12)
    assert nd.time_scale == pytest.approx(1 / w0, rel=1e-12)
    for name, want in dict(xi=0.06, k1=0.06, fe=0.25, fav=0.2, omega=1.6).items():
        assert getattr(nd.params, name) == pytest.approx(want, rel=1e-10), name
    assert nd.to_seconds(2 * math.pi) == pytest.approx(2 * math.pi / w0)
    assert nd.to_metres(1.0) == pytest.approx(5e-5)


def test_physical_validation_names_the_quantity():
    phys, _, _ = _physical_for(0.06, 0.06, 0.25, 0.2, 1.0)
    bad = dict(phys.__dict__, Ip=-1.0)
    with pytest.raises(ParameterError, match=r"Ip must be > 0, got -1"):
        PhysicalGearParams(**bad)
    bad = dict(phys.__dict__, k1=phys.k0 * 2)
    with pytest.raises(ParameterError, match="k1 must be < k0"):
        PhysicalGearParams(**bad)
