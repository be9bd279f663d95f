"""ControllerConfig: paper defaults, PARAMETERS descriptors, validation with clear messages."""
from __future__ import annotations

import dataclasses
import math

import pytest

from gear_adrc.config import PARAMETERS, ConfigError, ControllerConfig, linearised_spectral_radius
from gear_sim.params import ParameterError


def test_defaults_are_the_papers_gains():
    c = ControllerConfig()
    assert (c.observer, c.h, c.b0) == ("han", 0.01, 1.0)
    assert (c.alpha1, c.alpha2, c.delta1, c.delta2) == (0.5, 0.5, 0.05, 0.25)
    assert (c.beta1, c.beta2, c.beta3) == (100.0, 1200.0, 5e4)
    assert c.beta1 == 1.0 / c.h
    assert (c.xi, c.fav) == (0.06, 0.2)
    assert math.isinf(c.output_limit) and math.isinf(c.rate_limit)
    assert c.enabled and c.enable_time == 0.0


def test_parameters_describe_every_field_with_its_default_and_type():
    names = [f.name for f in dataclasses.fields(ControllerConfig)]
    assert [p.name for p in PARAMETERS] == names
    c = ControllerConfig()
    for p in PARAMETERS:
        assert p.type in (float, int, bool, str)
        assert getattr(c, p.name) == p.default, p.name
        assert isinstance(p.default, p.type), p.name
        assert p.description, p.name
        if p.type is str:
            assert p.choices and p.default in p.choices
        if p.min is not None and p.max is not None:
            assert p.min <= p.max
    assert next(p for p in PARAMETERS if p.name == "observer").choices == ("han", "linear", "plain")


@pytest.mark.parametrize("changes, words", [
    ({"beta1": 0.0}, ["beta1", "> 0", "0"]),
    ({"beta2": -5.0}, ["beta2", "> 0", "-5"]),
    ({"beta3": -1.0}, ["beta3", "> 0"]),
    ({"alpha1": 0.0}, ["alpha1", "> 0"]),
    ({"alpha2": 1.5}, ["alpha2", "<= 1", "1.5"]),
    ({"delta1": 0.0}, ["delta1", "> 0"]),
    ({"delta2": -0.1}, ["delta2", "> 0", "-0.1"]),
    ({"h": 0.0}, ["h", "> 0"]),
    ({"h": -0.01}, ["h", "> 0", "-0.01"]),
    ({"h": float("nan")}, ["h", "nan"]),
    ({"b0": 0.0}, ["b0", "> 0"]),
    ({"xi": -0.1}, ["xi", ">= 0"]),
    ({"fav": float("inf")}, ["fav", "finite"]),
    ({"output_limit": 0.0}, ["output_limit", "> 0"]),
    ({"output_limit": float("-inf")}, ["output_limit", "inf"]),
    ({"rate_limit": -1.0}, ["rate_limit", "> 0"]),
    ({"enable_time": -1.0}, ["enable_time", ">= 0"]),
    ({"observer": "kalman"}, ["observer", "han", "kalman"]),
    ({"beta1": 250.0}, ["beta1*h", "2", "2.5"]),
    ({"beta1": 100.0, "h": 0.03}, ["beta1*h", "3"]),
    ({"observer": "linear", "omega_o": 250.0}, ["omega_o*h", "< 2", "2.5"]),
    ({"beta3": 1e6}, ["beta3", "spectral radius"]),
])
def test_invalid_values_are_rejected_naming_the_parameter(changes, words):
    with pytest.raises(ConfigError) as info:
        ControllerConfig(**changes)
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)
    # the same through the mapping and replace() paths
    with pytest.raises(ConfigError):
        ControllerConfig.from_mapping(changes)
    with pytest.raises(ConfigError):
        ControllerConfig().replace(**changes)


def test_config_error_is_a_value_error_and_a_parameter_error():
    assert issubclass(ConfigError, ValueError)
    assert issubclass(ConfigError, ParameterError)


def test_from_mapping_rejects_unknown_keys_and_wrong_types():
    with pytest.raises(ConfigError, match=r"unknown controller parameter\(s\) \['beta4'\]"):
        ControllerConfig.from_mapping({"beta4": 1.0})
    with pytest.raises(ConfigError, match="h must be a real number.*'fast'"):
        ControllerConfig.from_mapping({"h": "fast"})
    with pytest.raises(ConfigError, match="enabled must be a bool"):
        ControllerConfig.from_mapping({"enabled": 1})
    with pytest.raises(ConfigError, match="beta1 must be a real number"):
        ControllerConfig.from_mapping({"beta1": True})
    with pytest.raises(ConfigError, match="observer must be a string"):
        ControllerConfig.from_mapping({"observer": 3})
    with pytest.raises(ConfigError, match="mapping"):
        ControllerConfig.from_mapping([("h", 0.01)])


def test_from_mapping_accepts_ints_for_floats_and_inf_limits():
    c = ControllerConfig.from_mapping({"beta3": 50000, "output_limit": float("inf"), "observer": "plain"})
    assert isinstance(c.beta3, float) and c.beta3 == 5e4
    assert c.observer == "plain"
    assert ControllerConfig.from_mapping(c.to_dict()) == c


def test_replace_is_validated_and_keeps_the_rest():
    c = ControllerConfig().replace(beta3=3e4, observer="linear", omega_o=40.0)
    assert c.beta3 == 3e4 and c.observer == "linear" and c.beta1 == 100.0
    assert c.gains == (120.0, 4800.0, 64000.0)
    with pytest.raises(ConfigError, match="unknown"):
        c.replace(gain=2.0)


def test_stability_check_tracks_the_linearised_error_recursion():
    # the paper's gains: small-error poles inside the unit circle
    assert linearised_spectral_radius(ControllerConfig()) < 0.85
    # linear ESO without model damping: triple pole exactly at 1 - omega_o h
    c = ControllerConfig(observer="linear", omega_o=50.0, xi=0.0)
    assert linearised_spectral_radius(c) == pytest.approx(0.5, abs=1e-4)
    # the model's damping term splits the triple pole a little
    assert 0.5 < linearised_spectral_radius(c.replace(xi=0.06)) < 0.65
    assert linearised_spectral_radius(ControllerConfig(observer="linear", omega_o=150.0)) < 1.0  # omega_o*h = 1.5
