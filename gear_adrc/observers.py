"""Discrete extended state observers, one explicit-Euler update per sample (equations: docs/model.md,
the observers ``han``, ``linear`` and ``plain``: docs/adrc.md).

State (z1, z2, z3) estimates (x1, x2, x3) = (u, u', disturbance); ``v`` is the control applied
over the interval that just ended (v_{k-1}).  ``linear`` is :func:`han_update` with
α1 = α2 = 1 (fal(e, 1, δ) = e exactly) and Gao's bandwidth gains.

Each update is defined once, as a pure function of floats and the gains tuple ``g``
(:data:`gear_adrc.config.GAINS`, :func:`gear_adrc.config.observer_gains_tuple`) calling the one
:func:`gear_adrc.fal.fal_zoned` and the one backlash :func:`gear_sim.plain.unit_backlash`.  The observer
classes call them per sample (pure Python: a call into compiled code would cost more than the update,
see bench/bench_eso.py); the batched kernel calls the same functions compiled with numba
(:mod:`gear_adrc.compiled`).
"""
from __future__ import annotations

from typing import Callable

from gear_adrc.config import GAINS, ControllerConfig, observer_gains_tuple
from gear_adrc.fal import fal_zoned
from gear_sim.plain import unit_backlash

Z3 = tuple[float, float, float]


def innovation(z1: float, y: float, g: tuple) -> Z3:
    """The output error e = z1 - y and its two fal terms (fal(e, alpha1, delta1), fal(e, alpha2, delta2))."""
    h, b1, b2, b3, a1, a2, d1, d2, s1, s2, xi2, fav, b0 = g
    e = z1 - y
    return e, fal_zoned(e, a1, d1, s1), fal_zoned(e, a2, d2, s2)


def han_update(z1: float, z2: float, z3: float, y: float, v: float, g: tuple) -> Z3:
    """Han's model-assisted ESO: the new (z1, z2, z3) from measurement y_k and input v_{k-1}."""
    h, b1, b2, b3, a1, a2, d1, d2, s1, s2, xi2, fav, b0 = g
    e, fe1, fe2 = innovation(z1, y, g)
    return (z1 + h * (z2 - b1 * e),
            z2 + h * (z3 - b2 * fe1 - xi2 * z2 - unit_backlash(z1) + fav + b0 * v),
            z3 - h * b3 * fe2)


def plain_update(z1: float, z2: float, z3: float, y: float, v: float, g: tuple) -> Z3:
    """Han's ESO without the plant model: the new (z1, z2, z3)."""
    h, b1, b2, b3, a1, a2, d1, d2, s1, s2, xi2, fav, b0 = g
    e, fe1, fe2 = innovation(z1, y, g)
    return (z1 + h * (z2 - b1 * e),
            z2 + h * (z3 - b2 * fe1 + b0 * v),
            z3 - h * b3 * fe2)


#: the update of each observer kind
#: (the linear observer is Han's with α1 = α2 = 1: fal(e, 1, δ) is e exactly, in both branches)
UPDATES: dict[str, Callable[..., Z3]] = {"han": han_update, "linear": han_update, "plain": plain_update}


class ExtendedStateObserver:
    """One observer's state and gains; :meth:`update` advances it by one sample.

    Parameters
    ----------
    config : the gains and the nominal model (xi, fav; f is the unit backlash) of the
        observer ``config.observer``; default: the paper's ``ControllerConfig()``.

    Attributes
    ----------
    z1, z2, z3 : current estimates (floats).
    initialised : False until :meth:`reset` with y0 or the first :meth:`update`
        (which then starts from z1 = y, z2 = z3 = 0).
    g : the :data:`GAINS` tuple.
    update_fn : the kind's update function (:data:`UPDATES`), ``update_fn(z1, z2, z3, y, v, g)``.
    """

    kind = "han"
    __slots__ = ("z1", "z2", "z3", "initialised", "g", "update_fn")

    def __init__(self, config: ControllerConfig | None = None) -> None:
        c = config if config is not None else ControllerConfig()
        self.g = observer_gains_tuple(c, self.kind)
        self.update_fn = UPDATES[self.kind]
        self.z1 = 0.0
        self.z2 = 0.0
        self.z3 = 0.0
        self.initialised = False

    def reset(self, y0: float | None = None) -> None:
        """Re-initialise: z1 = y0 (or the next measurement if None), z2 = z3 = 0."""
        self.z2 = 0.0
        self.z3 = 0.0
        if y0 is None:
            self.z1 = 0.0
            self.initialised = False
        else:
            self.z1 = float(y0)
            self.initialised = True

    @property
    def z(self) -> tuple[float, float, float]:
        return (self.z1, self.z2, self.z3)

    def set_state(self, z: tuple[float, float, float]) -> None:
        """Overwrite the estimates (marks the observer initialised)."""
        self.z1, self.z2, self.z3 = (float(z[0]), float(z[1]), float(z[2]))
        self.initialised = True

    def update(self, y: float, v_applied: float) -> None:
        """One sample: measurement y_k, control v_{k-1} held over the interval just ended."""
        if not self.initialised:
            self.z1 = y
            self.initialised = True
        self.z1, self.z2, self.z3 = self.update_fn(self.z1, self.z2, self.z3, y, v_applied, self.g)


class HanESO(ExtendedStateObserver):
    """The paper's model-assisted nonlinear ESO (eq. 10) with Han's fal (:func:`han_update`)."""

    kind = "han"
    __slots__ = ()


class LinearESO(ExtendedStateObserver):
    """Model-assisted linear ESO with Gao's bandwidth parametrisation β = (3ωo, 3ωo², ωo³).

    Its error poles (small errors, exact for this linear observer up to the
    backlash kink) are at 1 - ωo h, so ωo h < 2 is required; ωo h = 1 is deadbeat.
    """

    kind = "linear"
    __slots__ = ()


class PlainESO(ExtendedStateObserver):
    """Han's nonlinear ESO without the plant model: z3 estimates the total right-hand side.

    ``z3 -> -2ξ x2 - f(x1) + fav + x3`` (everything except b0 v).
    """

    kind = "plain"
    __slots__ = ()


def make_observer(config: ControllerConfig) -> ExtendedStateObserver:
    """The observer selected by ``config.observer``, with the configured gains."""
    cls = _OBSERVER_CLASSES.get(config.observer)
    if cls is None:
        raise ValueError(f"observer must be one of 'han', 'linear', 'plain', got {config.observer!r}")
    return cls(config)


_OBSERVER_CLASSES: dict[str, type[ExtendedStateObserver]] = {c.kind: c for c in (HanESO, LinearESO, PlainESO)}

__all__ = ["GAINS", "UPDATES", "ExtendedStateObserver", "HanESO", "LinearESO", "PlainESO", "han_update",
           "make_observer", "observer_gains_tuple", "plain_update"]
