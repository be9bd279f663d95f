"""Validated configuration of the ADRC controller (equations: docs/model.md), no ROS.

:class:`ControllerConfig` carries every gain of the three observers the
package offers and of their control laws, with the paper's values as
defaults:

``observer="han"``
    the paper's model-assisted nonlinear ESO (eq. 10) with Han's ``fal``
    and the active compensation ``v = -z3/b0``;
``observer="linear"``
    the same model-assisted ESO with linear error feedback tuned by one
    observer bandwidth ``omega_o`` (Gao: β1 = 3ωo, β2 = 3ωo², β3 = ωo³),
    same compensation law;
``observer="plain"``
    a nonlinear ESO without the plant model (z3 estimates the whole
    right-hand side) and the usual ADRC PD law to ``setpoint``:
    ``v = (kp (r - z1) - kd z2 - z3) / b0``.

:data:`PARAMETERS` describes each field (type, default, range or choices,
description): the dataclass fields are generated from it
(:func:`gear_sim.spec.spec_dataclass`) and the controller node declares its
ROS parameters from it.  ``h`` is the plant's sample time
(:data:`gear_sim.plant.PLANT_SETTINGS`), ``xi`` and ``fav`` default to the
plant's (:data:`gear_sim.params.GEAR_PARAMETERS`): each default is written
once.  Bad values raise :class:`ConfigError` naming the parameter, the bound
and the value.
"""
from __future__ import annotations

from dataclasses import fields, replace as dc_replace
from typing import Any, Mapping

import numpy as np

from gear_adrc.fal import fal_slope
from gear_sim.params import GEAR_PARAMETERS, ParameterError
from gear_sim.plant import PLANT_SETTINGS
from gear_sim.spec import INF, ParamSpec, by_name, spec_dataclass

_GEAR = by_name(GEAR_PARAMETERS)
_PLANT = by_name(PLANT_SETTINGS)

OBSERVERS = ("han", "linear", "plain")
OBSERVER_INPUTS = ("applied", "commanded")


class ConfigError(ParameterError):
    """A controller parameter is invalid; the message names the parameter, the bound and the value.

    Subclass of :class:`gear_sim.params.ParameterError`, hence of :class:`ValueError`.
    """


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("observer", str, "han", choices=OBSERVERS,
              description="observer and law: 'han' (paper's model-assisted nonlinear ESO, v=-z3/b0), "
                          "'linear' (model-assisted linear ESO, bandwidth omega_o, v=-z3/b0), "
                          "'plain' (nonlinear ESO without plant model, PD law to setpoint)"),
    _PLANT["h"].with_(max=None,
                      description="sample time of the observer (dimensionless time units); must equal the plant's "
                                  "sample time; read-only while running, as the plant's (one sample time per loop)"),
    ParamSpec("b0", float, 1.0, 0.0, None, min_inclusive=False,
              description="input gain of the control v in the model (dimensionless); paper: 1"),
    # the fal exponents and linear zones of the z2 (index 1) and z3 (index 2) corrections
    *(ParamSpec(f"alpha{i}", float, 0.5, 0.0, 1.0, min_inclusive=False,
                description=f"fal exponent of the z{i + 1} correction (0 < alpha{i} <= 1; 1 = linear)")
      for i in (1, 2)),
    *(ParamSpec(f"delta{i}", float, delta, 0.0, None, min_inclusive=False,
                description=f"fal linear zone half-width of the z{i + 1} correction (units of u)")
      for i, delta in ((1, 0.05), (2, 0.25))),
    ParamSpec("beta1", float, 100.0, 0.0, None, min_inclusive=False,
              description="observer gain on z1 (1/time); paper: 1/h; beta1*h must be <= 2"),
    *(ParamSpec(f"beta{i}", float, beta, 0.0, None, min_inclusive=False,
                description=f"observer gain on z{i} (1/time^{i})")
      for i, beta in ((2, 1200.0), (3, 5e4))),
    ParamSpec("omega_o", float, 50.0, 0.0, None, min_inclusive=False,
              description="bandwidth of the 'linear' observer (1/time): beta = 3w, 3w^2, w^3; omega_o*h must be < 2"),
    _GEAR["xi"].with_(description="damping ratio of the observer's nominal model (may differ from the plant's)"),
    _GEAR["fav"].with_(description="mean load of the observer's nominal model (dimensionless; may differ from the "
                                   "plant's)"),
    ParamSpec("kp", float, 25.0, 0.0, None,
              description="'plain' PD law: proportional gain (1/time^2) on setpoint - z1"),
    ParamSpec("kd", float, 10.0, 0.0, None,
              description="'plain' PD law: derivative gain (1/time) on -z2"),
    ParamSpec("setpoint", float, 1.2, None, None,
              description="'plain' PD law: set point of u (teeth in mesh for u > 1)"),
    ParamSpec("output_limit", float, INF, 0.0, None, min_inclusive=False,
              description="|v| is clamped to this (inf: no limit)"),
    ParamSpec("rate_limit", float, INF, 0.0, None, min_inclusive=False,
              description="|dv/dt| limit in units of v per unit time, i.e. |v_k - v_{k-1}| <= rate_limit*h (inf: none)"),
    ParamSpec("enabled", bool, True,
              description="control on (True) or off (False: v = 0, the observer keeps running)"),
    ParamSpec("enable_time", float, 0.0, 0.0, None,
              description="control switches on at the first sample with t_k = k*h >= enable_time (time units)"),
    ParamSpec("observer_input", str, "applied", choices=OBSERVER_INPUTS,
              description="the input the observer integrates: 'applied' (what the plant really applied over each "
                          "interval, after its clamp, interlock, hold of a late control or fail-safe, when it is "
                          "known: the plant's gear/plant/applied_input; else the control sent) or 'commanded' (always the "
                          "control this controller sent)"),
)

_SPECS = by_name(PARAMETERS)


def observer_gains(config: "ControllerConfig", kind: str | None = None) -> tuple[float, float, float]:
    """The (β1, β2, β3) of observer ``kind`` (default ``config.observer``): the configured ones, or
    3ωo, 3ωo², ωo³ for 'linear'."""
    if (kind or config.observer) == "linear":
        w = config.omega_o
        return 3.0 * w, 3.0 * w * w, w * w * w
    return config.beta1, config.beta2, config.beta3


#: the gains tuple ``g`` every observer update takes (:mod:`gear_adrc.observers`), in this order: sample
#: time, β1..β3, fal exponents, linear zones and zone slopes δ^(α-1), the observer model's 2ξ and fav, b0
GAINS = ("h", "b1", "b2", "b3", "a1", "a2", "d1", "d2", "s1", "s2", "xi2", "fav", "b0")


def observer_gains_tuple(config: "ControllerConfig", kind: str | None = None) -> tuple[float, ...]:
    """The :data:`GAINS` tuple of observer ``kind`` (default ``config.observer``) with the config's gains.

    For 'linear' β = (3ωo, 3ωo², ωo³) and α = 1 (fal(e) = e); else the configured β and α.
    """
    c = config
    a1, a2 = (1.0, 1.0) if (kind or c.observer) == "linear" else (c.alpha1, c.alpha2)
    return (c.h, *observer_gains(c, kind), a1, a2, c.delta1, c.delta2, fal_slope(a1, c.delta1),
            fal_slope(a2, c.delta2), 2.0 * c.xi, c.fav, c.b0)


def linearised_spectral_radius(config: "ControllerConfig") -> float:
    """Spectral radius of the observer's error recursion linearised for small errors.

    For |e| inside the fal linear zones (|e| <= δ), fal(e, α, δ) = e/δ^(1-α),
    so the discrete error e_{k+1} = A e_k with
    ``A = I + h [[-β1, 1, 0], [-β2 g1, -2ξ m, 1], [-β3 g2, 0, 0]]``
    (g_i = δ_i^(α_i-1), or 1 for 'linear'; m = 1 for the model-assisted
    observers, 0 for 'plain').  A value >= 1 means the observer cannot converge.
    """
    h, b1, b2, b3, _, _, _, _, g1, g2, xi2, _, _ = observer_gains_tuple(config)
    m = 0.0 if config.observer == "plain" else 1.0
    a = np.eye(3) + h * np.array([[-b1, 1.0, 0.0], [-b2 * g1, -xi2 * m, 1.0], [-b3 * g2, 0.0, 0.0]])
    return float(np.max(np.abs(np.linalg.eigvals(a))))


@spec_dataclass(PARAMETERS, error=ConfigError)
class ControllerConfig:
    """Every setting of the ADRC controller; defaults are the paper's (docs/model.md).

    The fields, their defaults and ranges are :data:`PARAMETERS`.  All times
    are dimensionless (τ = ω0 t).  Construction validates each field and the
    observer's stability; invalid values raise :class:`ConfigError`.
    """

    def __post_init__(self) -> None:
        self._check_stability()

    def _check_stability(self) -> None:
        h = self.h
        if self.observer == "linear":
            if self.omega_o * h >= 2.0:
                raise ConfigError(
                    f"omega_o*h must be < 2 for the discrete linear observer to be stable "
                    f"(its error poles are at 1 - omega_o*h), got omega_o={self.omega_o:g}, h={h:g}, "
                    f"omega_o*h={self.omega_o * h:g}; use omega_o < {2.0 / h:g} or a smaller h")
        elif self.beta1 * h > 2.0:
            raise ConfigError(
                f"beta1*h must be <= 2 for the discrete observer to be stable, got beta1={self.beta1:g}, "
                f"h={h:g}, beta1*h={self.beta1 * h:g}; Han's rule of thumb is beta1 = 1/h = {1.0 / h:g}")
        rho = linearised_spectral_radius(self)
        if not rho < 1.0:
            b1, b2, b3 = observer_gains(self)
            names = "omega_o" if self.observer == "linear" else "beta1, beta2, beta3"
            raise ConfigError(
                f"{names} with h={h:g} give an unstable discrete observer: the small-error "
                f"linearisation has spectral radius {rho:.4g} >= 1 (beta = {b1:g}, {b2:g}, {b3:g}); "
                f"reduce the gains or h (Han's rule of thumb: beta1 = 1/h, beta2 ~ 1/(3h^2), beta3 ~ 1/(32h^3))")

    # -- construction helpers -------------------------------------------------
    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> "ControllerConfig":
        """Build from a mapping (YAML, ROS parameters); unknown keys, wrong types and bad values raise ConfigError."""
        if not isinstance(m, Mapping):
            raise ConfigError(f"controller configuration must be a mapping, got {type(m).__name__}")
        return cls(**_known(m))

    def replace(self, **changes: Any) -> "ControllerConfig":
        """A validated copy with some fields changed (unknown names raise ConfigError)."""
        return dc_replace(self, **_known(changes))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of all fields (JSON-friendly except that the limits may be inf)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def gains(self) -> tuple[float, float, float]:
        """The observer gains (β1, β2, β3) actually used by the selected observer."""
        return observer_gains(self)


def _known(values: Mapping[str, Any]) -> Mapping[str, Any]:
    """``values`` if every key names a controller parameter, else ConfigError listing the unknown ones."""
    unknown = sorted(str(k) for k in values if k not in _SPECS)
    if unknown:
        raise ConfigError(f"unknown controller parameter(s) {unknown}; known: {sorted(_SPECS)}")
    return values
