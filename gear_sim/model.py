"""The dimensionless gear pair (docs/model.md) as compiled right-hand side and Jacobian.

State x = (x1, x2) = (u, u'); time is dimensionless (τ = ω0 t, written t).
Parameter tuple p = (xi, k1, fe, fav, omega) (see :meth:`GearParams.as_array`).
Forcing channels (q0, q1) = (cos ωt, sin ωt); the control v enters as b0*v with b0 = 1::

    x1' = x2
    x2' = -2ξ x2 - (1 + k1 q0) f(x1) + fav + fe ω² q0 + v

Every function here is a numba ``njit`` function and also callable from Python.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from gear_sim.params import GEAR_PARAMETERS, GearParams
from gear_sim.plain import INITIAL_STATE, unit_backlash  # noqa: F401 (defined there, numba-free)
from gear_sim.spec import names
from gear_sim.systems import ForcedSystem, harmonic_forcing
from gear_sim.ufunc import LazyUfunc

#: the order of the parameter tuple p: that of :data:`gear_sim.params.GEAR_PARAMETERS`
PARAM_NAMES = names(GEAR_PARAMETERS)

#: :func:`unit_backlash` compiled (numba njit, inlined into the field and the kernels)
backlash = nb.njit(cache=True, inline="always")(unit_backlash)
#: :func:`unit_backlash` as a numpy ufunc (any shape)
backlash_array = LazyUfunc(["float64(float64)"], unit_backlash)


@nb.njit(cache=True, inline="always")
def backlash_slope(u):
    """df/du: 1 outside the backlash, 0 inside (at |u| = 1 the inner value 0 is used)."""
    return 1.0 if (u > 1.0 or u < -1.0) else 0.0


@nb.njit(cache=True)
def gear_forcing(t, p):
    """Forcing channels of the gear pair at time t: (cos ωt, sin ωt)."""
    return harmonic_forcing(p[4], t)


@nb.njit(cache=True, inline="always")
def gear_field(x1, x2, q0, q1, v, p):
    """Right-hand side (x1', x2') of the gear pair with control v (b0 = 1)."""
    return x2, (-2.0 * p[0] * x2 - (1.0 + p[1] * q0) * backlash(x1)
                + p[3] + p[2] * p[4] * p[4] * q0 + v)


@nb.njit(cache=True, inline="always")
def gear_jacobian(x1, x2, q0, q1, v, p):
    """Jacobian of :func:`gear_field` in (x1, x2): (j11, j12, j21, j22)."""
    return 0.0, 1.0, -(1.0 + p[1] * q0) * backlash_slope(x1), -2.0 * p[0]


@nb.njit(cache=True, inline="always")
def gear_disturbance_cos(x1, c, p):
    """The lumped disturbance x3 given c = cos ωt (a caller that already has the forcing channel)."""
    return p[2] * p[4] * p[4] * c - p[1] * c * backlash(x1)


@nb.njit(cache=True, inline="always")
def gear_disturbance(x1, t, p):
    """The lumped disturbance x3 = fe ω² cos ωt - k1 cos(ωt) f(x1) (docs/model.md)."""
    return gear_disturbance_cos(x1, math.cos(p[4] * t), p)


def param_tuple(params: GearParams) -> tuple[float, float, float, float, float]:
    """The tuple p the compiled functions take (in :data:`PARAM_NAMES` order)."""
    return tuple(getattr(params, n) for n in PARAM_NAMES)


def rhs(t: float, x: np.ndarray, params: GearParams, v: float = 0.0) -> np.ndarray:
    """Right-hand side dx/dt at time t for state x (shape (2,)), in the scipy ``fun(t, y)`` layout."""
    p = param_tuple(params)
    q0, q1 = gear_forcing(t, p)
    return np.array(gear_field(float(x[0]), float(x[1]), q0, q1, float(v), p))


def jacobian(t: float, x: np.ndarray, params: GearParams, v: float = 0.0) -> np.ndarray:
    """Jacobian d(rhs)/dx at time t, shape (2, 2)."""
    p = param_tuple(params)
    q0, q1 = gear_forcing(t, p)
    return np.array(gear_jacobian(float(x[0]), float(x[1]), q0, q1, float(v), p)).reshape(2, 2)


def contact_regime(extremes) -> str:
    """Contact state of a steady motion from (min u, max u, min u', max u') over it.

    'in mesh' (u > 1 throughout), 'single-sided impact' (the teeth separate,
    u <= 1, but never hit the back side), 'double-sided impact' (u <= -1 too).
    """
    umin = float(extremes[0])
    if umin > 1.0:
        return "in mesh"
    if umin > -1.0:
        return "single-sided impact"
    return "double-sided impact"


GEAR_PAIR = ForcedSystem(
    name="gear_pair",
    field=gear_field,
    jacobian=gear_jacobian,
    forcing=gear_forcing,
    param_names=PARAM_NAMES,
    defaults=tuple(s.default for s in GEAR_PARAMETERS),
    frequency_param="omega",
    jacobian_trace=lambda p: -2.0 * p[0],
    description="gear pair with backlash, mesh stiffness and transmission error (docs/model.md)",
    state_names=("u", "u'"),
    default_x0=(INITIAL_STATE[0].default, INITIAL_STATE[1].default),
    regime=contact_regime,
    switching=(-1.0, 1.0),
)
"""The gear pair as a :class:`ForcedSystem` for the analysis functions."""
