"""The gear pair over its backlash: a system in which one parameter carries the backlash.

With the length scale b (the half backlash, docs/model.md) both fe = em/b and fav = F/(b k0) scale as
1/b, so a sweep over the backlash is not a sweep of one parameter of the gear pair: it runs along the
ray fav = r fe of the (fe, fav) plane, with r = fav/fe = F/(k0 em) independent of b.
:data:`GEAR_PAIR_BACKLASH` is the gear pair with parameters (xi, k1, fe, load_ratio, omega) and
fav = load_ratio * fe::

    x2' = -2ξ x2 - (1 + k1 cos ωt) f(x1) + r fe + fe ω² cos ωt + v

so that sweeping fe at fixed r is sweeping the backlash, 2b = 2 em / fe, and the input torque moves
r alone (a map over torque x backlash is a rectangle in (r, fe)).  At each fe it computes what the gear
pair computes with fav = r * fe, bit for bit.  With em = 0 (no STE) fe is 0 at every backlash and the
backlash moves fav alone: that sweep is one of the gear pair itself (:func:`backlash_param`).
"""
from __future__ import annotations

import dataclasses

import numba as nb

from gear_sim.model import GEAR_PAIR, backlash

#: the parameters, in tuple order
PARAM_NAMES = ("xi", "k1", "fe", "load_ratio", "omega")


@nb.njit(cache=True, inline="always")
def backlash_axis_field(x1, x2, q0, q1, v, p):
    """Right-hand side (x1', x2') of the gear pair with fav = load_ratio * fe and control v (b0 = 1)."""
    return x2, (-2.0 * p[0] * x2 - (1.0 + p[1] * q0) * backlash(x1)
                + p[3] * p[2] + p[2] * p[4] * p[4] * q0 + v)


#: the gear pair's system with the backlash field and parameters: its Jacobian (xi and k1 are p[0], p[1] in
#: both), forcing, regime, switching and states are the gear pair's own
GEAR_PAIR_BACKLASH = dataclasses.replace(
    GEAR_PAIR,
    name="gear_pair_backlash",
    field=backlash_axis_field,
    param_names=PARAM_NAMES,
    defaults=(0.06, 0.06, 0.25, 0.8, 0.5),
    description="gear pair over its backlash: fav = load_ratio * fe, both ∝ 1/b (docs/units.md)",
)


def backlash_param(ste_amplitude_m: float, static_force_N: float) -> str:
    """The parameter a backlash axis moves: 'fe' (of :data:`GEAR_PAIR_BACKLASH`) when the pair has an STE,
    else 'fav' (of the gear pair); ValueError when neither the STE nor the torque is > 0 (then the
    dimensionless model does not depend on the backlash)."""
    if ste_amplitude_m > 0:
        return "fe"
    if static_force_N != 0:
        return "fav"
    raise ValueError("the backlash moves neither fe (the STE amplitude is 0) nor fav (the torque is 0): the "
                     "dimensionless model does not depend on it")


def params_of(base: dict, load_ratio: float) -> dict:
    """The parameters of :data:`GEAR_PAIR_BACKLASH` of a gear pair's ``base`` (xi, k1, fe, omega) and r."""
    return dict(xi=base["xi"], k1=base["k1"], fe=base["fe"], load_ratio=float(load_ratio), omega=base["omega"])
