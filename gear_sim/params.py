"""Parameters of the gear pair model (docs/model.md, section 1) as validated value objects.

Dimensionless model (paper eq. 4), time τ = ω0 t written t::

    u'' + 2ξ u' + (1 + k1 cos ωt) f(u) = fav + fe ω² cos ωt

:class:`GearParams` holds (ξ, k1, fe, fav, ω), its fields generated from
:data:`GEAR_PARAMETERS`; :func:`from_physical` builds it
from the dimensional quantities and returns ω0 and the time scale too (through
:func:`nondimensionalise`, which :mod:`gear_sim.gearpair` uses as well).
"""
from __future__ import annotations

import math
from dataclasses import asdict, astuple, dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from gear_sim.spec import ParamSpec, spec_dataclass


class ParameterError(ValueError):
    """A parameter is out of its bound; the message names parameter, bound and value."""


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as float, or raise :class:`ParameterError` if it is not a finite real."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {v!r}")
    return v


def check_range(name: str, value: Any, low: float | None = None, high: float | None = None,
                low_open: bool = False, high_open: bool = False) -> float:
    """Validate ``low (<|<=) value (<|<=) high``; the error names the parameter, bound and value."""
    v = check_finite(name, value)
    if low is not None and (v <= low if low_open else v < low):
        op = ">" if low_open else ">="
        raise ParameterError(f"{name} must be {op} {low:g}, got {v:g}")
    if high is not None and (v >= high if high_open else v > high):
        op = "<" if high_open else "<="
        raise ParameterError(f"{name} must be {op} {high:g}, got {v:g}")
    return v


def check_int(name: str, value: Any, low: int) -> None:
    """Raise :class:`ParameterError` unless ``value`` is an integer >= ``low``; the error names both."""
    if int(value) != value or value < low:
        raise ParameterError(f"{name} must be an integer >= {low}, got {value!r}")


#: the gear pair's dimensionless parameters (docs/model.md, paper defaults); also the plant node's ROS parameters
GEAR_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("xi", float, 0.06, 0.0, None, description="damping ratio of the gear pair (>= 0)"),
    ParamSpec("k1", float, 0.06, 0.0, 1.0, max_inclusive=False,
              description="relative mesh stiffness fluctuation k1/k0, 0 <= k1 < 1"),
    ParamSpec("fe", float, 0.25, 0.0, None, description="static transmission error amplitude em/b (>= 0)"),
    ParamSpec("fav", float, 0.2, None, None, description="mean load Fav/(b k0) (dimensionless)"),
    ParamSpec("omega", float, 1.0, 0.0, None, min_inclusive=False,
              description="mesh frequency omega = omega_h/omega_0 (> 0); bands: 0.5, 0.8, 1.4, 1.6 (chaos), 2.0"),
)


@spec_dataclass(GEAR_PARAMETERS, error=ParameterError)
class GearParams:
    """Dimensionless gear pair parameters (paper defaults); fields and bounds from :data:`GEAR_PARAMETERS`.

    Attributes
    ----------
    xi : damping ratio ξ, >= 0.
    k1 : relative stiffness fluctuation k1/k0, 0 <= k1 < 1 (the stiffness stays positive).
    fe : transmission error amplitude em/b, >= 0.
    fav : mean load Fav/(b k0), finite.
    omega : mesh frequency ω = ωh/ω0, > 0.
    """

    @property
    def period(self) -> float:
        """Forcing period T = 2π/ω (dimensionless time)."""
        return 2.0 * math.pi / self.omega

    def with_(self, **changes: float) -> "GearParams":
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)

    def as_array(self) -> np.ndarray:
        """Parameter vector ``[xi, k1, fe, fav, omega]`` used by the compiled kernels, shape (5,)."""
        return np.array(astuple(self), dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "GearParams":
        """Build from a mapping; unknown keys are an error that names them."""
        known = set(cls.SPECS)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f"unknown gear parameter(s) {unknown}; known: {sorted(known)}")
        return cls(**dict(values))


def equivalent_mass(Ip: float, Ig: float, Rp: float, Rg: float) -> float:
    """Equivalent mass along the line of action me = Ip Ig / (Ip Rg² + Ig Rp²) [kg] of inertias
    Ip, Ig [kg m²] on base radii Rp, Rg [m]."""
    return Ip * Ig / (Ip * Rg ** 2 + Ig * Rp ** 2)


@dataclass(frozen=True)
class PhysicalGearParams:
    """Dimensional gear pair quantities (SI units), paper eq. 1-3.

    Ip, Ig [kg m²] inertias; Rp, Rg [m] base radii; k0 [N/m] mean mesh stiffness;
    k1 [N/m] stiffness fluctuation amplitude; C [N s/m] mesh damping; b [m] half
    backlash (2b total); em [m] transmission error amplitude; Tp, Tg [N m]
    input and load torques; omega_h [rad/s] mesh frequency.
    """

    Ip: float
    Ig: float
    Rp: float
    Rg: float
    k0: float
    k1: float
    C: float
    b: float
    em: float
    Tp: float
    Tg: float
    omega_h: float

    def __post_init__(self) -> None:
        for name in ("Ip", "Ig", "Rp", "Rg", "k0", "b", "omega_h"):
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0, low_open=True))
        for name in ("C", "em"):
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0))
        k1 = check_range("k1", self.k1, 0.0)
        if k1 >= self.k0:
            raise ParameterError(f"k1 must be < k0 = {self.k0:g} (stiffness stays positive), got {k1:g}")
        object.__setattr__(self, "k1", k1)
        for name in ("Tp", "Tg"):
            object.__setattr__(self, name, check_finite(name, getattr(self, name)))

    @property
    def equivalent_mass(self) -> float:
        """me = Ip Ig / (Ip Rg² + Ig Rp²) [kg]."""
        return equivalent_mass(self.Ip, self.Ig, self.Rp, self.Rg)

    @property
    def mean_force(self) -> float:
        """Fav = me (Rp Tp / Ip + Rg Tg / Ig) [N]."""
        return self.equivalent_mass * (self.Rp * self.Tp / self.Ip + self.Rg * self.Tg / self.Ig)


@dataclass(frozen=True)
class Nondimensionalisation:
    """Result of :func:`from_physical`.

    params : the dimensionless :class:`GearParams`.
    omega0 : natural frequency sqrt(k0/me) [rad/s]; dimensionless time τ = ω0 t.
    time_scale : 1/ω0 [s], the physical duration of one unit of τ.
    length_scale : b [m]; u = x/b.
    equivalent_mass : me [kg].
    mean_force : Fav [N].
    """

    params: GearParams
    omega0: float
    time_scale: float
    length_scale: float
    equivalent_mass: float
    mean_force: float = field(default=0.0)

    def to_seconds(self, tau: float | np.ndarray) -> float | np.ndarray:
        """Dimensionless time τ to seconds."""
        return tau * self.time_scale

    def to_metres(self, u: float | np.ndarray) -> float | np.ndarray:
        """Dimensionless displacement u to metres along the line of action."""
        return u * self.length_scale


def nondimensionalise(*, me: float, k0: float, k1: float, C: float, b: float, em: float, force: float,
                      omega_h: float) -> Nondimensionalisation:
    """The dimensionless set and the scales from the equivalent-mass quantities (the one converter).

    me [kg], k0 and k1 [N/m], C [N s/m], b [m] half backlash, em [m], force Fav [N], omega_h [rad/s]:
    ω0 = sqrt(k0/me), ξ = C/(2 me ω0), k1 -> k1/k0, fe = em/b, fav = Fav/(b k0), ω = ωh/ω0.
    """
    omega0 = math.sqrt(k0 / me)
    params = GearParams(
        xi=C / (2.0 * me * omega0),
        k1=k1 / k0,
        fe=em / b,
        fav=force / (b * k0),
        omega=omega_h / omega0,
    )
    return Nondimensionalisation(params=params, omega0=omega0, time_scale=1.0 / omega0,
                                 length_scale=b, equivalent_mass=me, mean_force=force)


def from_physical(phys: PhysicalGearParams | None = None, **quantities: float) -> Nondimensionalisation:
    """Dimensionless parameters, ω0 and the time scale from the physical quantities.

    Either pass a :class:`PhysicalGearParams` or its fields as keywords; see :func:`nondimensionalise`.
    """
    if phys is None:
        phys = PhysicalGearParams(**quantities)
    elif quantities:
        raise TypeError("pass either a PhysicalGearParams or keyword quantities, not both")
    return nondimensionalise(me=phys.equivalent_mass, k0=phys.k0, k1=phys.k1, C=phys.C, b=phys.b, em=phys.em,
                             force=phys.mean_force, omega_h=phys.omega_h)
