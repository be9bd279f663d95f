"""Discrete extended state observers (SPEC §3), one ``update(y, v_applied)`` per sample.

State (z1, z2, z3) estimates (x1, x2, x3) = (u, u', disturbance).  Each
update is one explicit-Euler step of the observer with sample time h, all
right-hand sides taken at the old estimates (paper eq. 10)::

    e  = z1 - y
    z1 <- z1 + h (z2 - β1 e)
    z2 <- z2 + h (z3 - β2 fal(e, α1, δ1) - 2ξ z2 - f(z1) + fav + b0 v)
    z3 <- z3 + h (-β3 fal(e, α2, δ2))

``v`` is the control applied over the interval that just ended (v_{k-1}).

* :class:`HanESO`: the paper's model-assisted nonlinear observer above.
* :class:`LinearESO`: the same model-assisted structure, linear error
  feedback (fal -> e) with Gao's bandwidth gains β = 3ωo, 3ωo², ωo³.
* :class:`PlainESO`: Han's nonlinear observer without the plant model
  (``z2 <- z2 + h (z3 - β2 fal(e, α1, δ1) + b0 v)``): z3 then estimates the
  whole right-hand side ``-2ξ x2 - f(x1) + fav + x3``.

They are written in plain float arithmetic with the one :func:`gear_adrc.fal.fal`
and the one backlash :func:`gear_sim.model.unit_backlash` (pure Python: a call
into compiled code would cost more than the update; see bench/bench_eso.py).
:func:`han_eso_update_nb` is the same update compiled with numba (``fal_nb``,
``backlash``: the same functions compiled), :func:`han_eso_update_numpy` a
naive numpy-vector form (the benchmark's baseline).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from gear_adrc.config import ControllerConfig, observer_gains
from gear_adrc.fal import fal, fal_nb
from gear_sim.model import backlash, unit_backlash


class ExtendedStateObserver:
    """Common state handling of the observers.

    Attributes
    ----------
    z1, z2, z3 : current estimates (floats).
    initialised : False until :meth:`reset` with y0 or the first :meth:`update`
        (which then starts from z1 = y, z2 = z3 = 0).
    """

    kind = "base"
    __slots__ = ("z1", "z2", "z3", "initialised", "h", "b0")

    def __init__(self, h: float, b0: float) -> None:
        self.h = float(h)
        self.b0 = float(b0)
        self.z1 = 0.0
        self.z2 = 0.0
        self.z3 = 0.0
        self.initialised = False

    def reset(self, y0: float | None = None, z2: float = 0.0, z3: float = 0.0) -> None:
        """Re-initialise: z1 = y0 (or the next measurement if None), z2, z3 given (default 0)."""
        self.z2 = float(z2)
        self.z3 = float(z3)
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

    def update(self, y: float, v_applied: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


def _set_fal_gains(obs: ExtendedStateObserver, c: ControllerConfig) -> None:
    """The gains of the nonlinear observers (Han's, the plain one) from a config."""
    obs.b1, obs.b2, obs.b3 = float(c.beta1), float(c.beta2), float(c.beta3)
    obs.a1, obs.a2 = float(c.alpha1), float(c.alpha2)
    obs.d1, obs.d2 = float(c.delta1), float(c.delta2)


class HanESO(ExtendedStateObserver):
    """The paper's model-assisted nonlinear ESO (eq. 10) with Han's fal.

    Parameters
    ----------
    config : the gains (h, beta1..3, alpha1/2, delta1/2, b0) and the nominal model
        (xi, fav; f is the unit backlash); default: the paper's ``ControllerConfig()``.
    """

    kind = "han"
    __slots__ = ("b1", "b2", "b3", "a1", "a2", "d1", "d2", "xi2", "fav")

    def __init__(self, config: ControllerConfig | None = None) -> None:
        c = config if config is not None else ControllerConfig()
        super().__init__(c.h, c.b0)
        _set_fal_gains(self, c)
        self.xi2 = 2.0 * float(c.xi)
        self.fav = float(c.fav)

    def update(self, y: float, v_applied: float) -> None:
        """One sample: measurement y_k, control v_{k-1} held over the interval just ended."""
        if not self.initialised:
            self.z1 = y
            self.initialised = True
        z1 = self.z1
        z2 = self.z2
        e = z1 - y
        fe1 = fal(e, self.a1, self.d1)
        fe2 = fal(e, self.a2, self.d2)
        fz = unit_backlash(z1)
        h = self.h
        self.z1 = z1 + h * (z2 - self.b1 * e)
        self.z2 = z2 + h * (self.z3 - self.b2 * fe1 - self.xi2 * z2 - fz + self.fav + self.b0 * v_applied)
        self.z3 = self.z3 - h * self.b3 * fe2


class LinearESO(ExtendedStateObserver):
    """Model-assisted linear ESO with Gao's bandwidth parametrisation β = (3ωo, 3ωo², ωo³).

    Its error poles (small errors, exact for this linear observer up to the
    backlash kink) are at 1 - ωo h, so ωo h < 2 is required; ωo h = 1 is deadbeat.
    """

    kind = "linear"
    __slots__ = ("b1", "b2", "b3", "omega_o", "xi2", "fav")

    def __init__(self, config: ControllerConfig | None = None) -> None:
        """Gains from ``config`` (h, omega_o, b0) and its nominal model (xi, fav); default the paper's."""
        c = config if config is not None else ControllerConfig()
        super().__init__(c.h, c.b0)
        w = float(c.omega_o)
        self.omega_o = w
        self.b1, self.b2, self.b3 = 3.0 * w, 3.0 * w * w, w * w * w
        self.xi2 = 2.0 * float(c.xi)
        self.fav = float(c.fav)

    def update(self, y: float, v_applied: float) -> None:
        """One sample: measurement y_k, control v_{k-1}."""
        if not self.initialised:
            self.z1 = y
            self.initialised = True
        z1 = self.z1
        z2 = self.z2
        e = z1 - y
        fz = unit_backlash(z1)
        h = self.h
        self.z1 = z1 + h * (z2 - self.b1 * e)
        self.z2 = z2 + h * (self.z3 - self.b2 * e - self.xi2 * z2 - fz + self.fav + self.b0 * v_applied)
        self.z3 = self.z3 - h * self.b3 * e


class PlainESO(ExtendedStateObserver):
    """Han's nonlinear ESO without the plant model: z3 estimates the total right-hand side.

    ``z3 -> -2ξ x2 - f(x1) + fav + x3`` (everything except b0 v).
    """

    kind = "plain"
    __slots__ = ("b1", "b2", "b3", "a1", "a2", "d1", "d2")

    def __init__(self, config: ControllerConfig | None = None) -> None:
        """Gains from ``config`` (h, beta1..3, alpha1/2, delta1/2, b0); default the paper's."""
        c = config if config is not None else ControllerConfig()
        super().__init__(c.h, c.b0)
        _set_fal_gains(self, c)

    def update(self, y: float, v_applied: float) -> None:
        """One sample: measurement y_k, control v_{k-1}."""
        if not self.initialised:
            self.z1 = y
            self.initialised = True
        z1 = self.z1
        z2 = self.z2
        e = z1 - y
        fe1 = fal(e, self.a1, self.d1)
        fe2 = fal(e, self.a2, self.d2)
        h = self.h
        self.z1 = z1 + h * (z2 - self.b1 * e)
        self.z2 = z2 + h * (self.z3 - self.b2 * fe1 + self.b0 * v_applied)
        self.z3 = self.z3 - h * self.b3 * fe2


def make_observer(config: ControllerConfig) -> ExtendedStateObserver:
    """The observer selected by ``config.observer``, with the configured gains."""
    cls = _OBSERVER_CLASSES.get(config.observer)
    if cls is None:
        raise ValueError(f"observer must be one of 'han', 'linear', 'plain', got {config.observer!r}")
    return cls(config)


_OBSERVER_CLASSES: dict[str, type[ExtendedStateObserver]] = {c.kind: c for c in (HanESO, LinearESO, PlainESO)}


# -- alternative implementations of the Han update (benchmark / cross-check) --------------

@nb.njit(cache=True)
def han_eso_update_nb(z1, z2, z3, y, v, h, b1, b2, b3, a1, a2, d1, d2, xi, fav, b0):
    """Compiled Han ESO update; returns the new (z1, z2, z3).  Same arithmetic as :meth:`HanESO.update`."""
    e = z1 - y
    fe1 = fal_nb(e, a1, d1)
    fe2 = fal_nb(e, a2, d2)
    fz = backlash(z1)
    n1 = z1 + h * (z2 - b1 * e)
    n2 = z2 + h * (z3 - b2 * fe1 - 2.0 * xi * z2 - fz + fav + b0 * v)
    n3 = z3 - h * b3 * fe2
    return n1, n2, n3


def han_eso_update_numpy(z: np.ndarray, y: float, v: float, config: ControllerConfig) -> np.ndarray:
    """Naive numpy form of the Han update: z (shape (3,)) -> new z (shape (3,)).

    Written as a matrix-vector product plus a vector of nonlinear terms, the way
    one would prototype it in numpy; used as the baseline in bench/bench_eso.py.
    """
    c = config
    e = z[0] - y
    fe = np.where(np.abs(e) <= np.array([c.delta1, c.delta2]),
                  e * np.array([c.delta1, c.delta2]) ** (np.array([c.alpha1, c.alpha2]) - 1.0),
                  np.sign(e) * np.abs(e) ** np.array([c.alpha1, c.alpha2]))
    a = np.array([[0.0, 1.0, 0.0], [0.0, -2.0 * c.xi, 1.0], [0.0, 0.0, 0.0]])
    fz = np.maximum(z[0] - 1.0, 0.0) + np.minimum(z[0] + 1.0, 0.0)
    corr = np.array([-c.beta1 * e, -c.beta2 * fe[0] - fz + c.fav + c.b0 * v, -c.beta3 * fe[1]])
    return z + c.h * (a @ z + corr)


__all__ = ["ExtendedStateObserver", "HanESO", "LinearESO", "PlainESO", "make_observer",
           "han_eso_update_nb", "han_eso_update_numpy", "observer_gains"]
