"""Periodically forced two-dimensional systems, as the analysis functions take them.

A :class:`ForcedSystem` is three module-level numba ``njit`` functions:

``forcing(t, p) -> (q0, q1)``
    two T-periodic forcing channels (e.g. cos ωt, sin ωt);
``field(x1, x2, q0, q1, v, p) -> (dx1, dx2)``
    the right-hand side with the forcing channels and an input v held by the caller;
``jacobian(x1, x2, q0, q1, v, p) -> (j11, j12, j21, j22)``
    its derivative in (x1, x2);

with ``p`` a tuple of floats named by ``param_names``, one of which
(``frequency_param``) is the forcing frequency ω so that T = 2π/ω.  The
analysis compiles its kernels against these functions (``gear_sim.kernels``),
so they must be importable by module and name.  The gear pair
(:data:`gear_sim.model.GEAR_PAIR`) and the forced Duffing oscillator
(:data:`DUFFING`) are two instances; :func:`gear_sim.analysis.catalog.get_system`
finds the built-in ones by name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numba as nb
import numpy as np

from gear_sim.params import ParameterError, check_finite


@dataclass(frozen=True)
class ForcedSystem:
    """A periodically forced planar system; see the module docstring for the contract."""

    name: str
    field: Any
    jacobian: Any
    forcing: Any
    param_names: tuple[str, ...]
    defaults: tuple[float, ...]
    # regime(extremes) -> label of the motion's regime (e.g. contact state) from
    # (min x1, max x1, min x2, max x2) over the recorded window; optional
    frequency_param: str = "omega"
    jacobian_trace: Callable[[Sequence[float]], float] | None = None
    description: str = ""
    state_names: tuple[str, str] = ("u", "u'")
    default_x0: tuple[float, float] = (0.0, 0.0)
    regime: Callable[[Sequence[float]], str] | None = None
    # values of x1 where the field's slope jumps (its kinks); shooting locates the crossings within each step
    switching: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if len(self.param_names) != len(self.defaults):
            raise ValueError("param_names and defaults must have the same length")
        if self.frequency_param not in self.param_names:
            raise ValueError(f"frequency_param {self.frequency_param!r} is not in param_names")

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def frequency_index(self) -> int:
        return self.param_names.index(self.frequency_param)

    def param_vector(self, values: Mapping[str, float] | Any = None, **overrides: float) -> np.ndarray:
        """Parameter vector, shape (n_params,), from defaults, a mapping/dataclass and keywords."""
        vals = dict(zip(self.param_names, self.defaults))
        if values is not None:
            if not isinstance(values, Mapping):
                values = {n: getattr(values, n) for n in self.param_names}
            vals.update(values)
        vals.update(overrides)
        unknown = sorted(set(vals) - set(self.param_names))
        if unknown:
            raise ParameterError(f"unknown parameter(s) {unknown} for {self.name}; known: {list(self.param_names)}")
        out = np.array([check_finite(n, vals[n]) for n in self.param_names], dtype=np.float64)
        if out[self.frequency_index] <= 0:
            raise ParameterError(f"{self.frequency_param} must be > 0, got {out[self.frequency_index]:g}")
        return out

    def param_index(self, name: str) -> int:
        """The index of parameter ``name``; the error names the known ones."""
        if name not in self.param_names:
            raise ParameterError(f"unknown parameter {name!r} for {self.name}; known: {list(self.param_names)}")
        return self.param_names.index(name)

    def param_grid(self, name: str, values: Sequence[float], base: Mapping[str, float] | Any = None) -> np.ndarray:
        """Parameter matrix, shape (len(values), n_params), varying ``name`` over ``values``."""
        index = self.param_index(name)
        grid = np.tile(self.param_vector(base), (len(values), 1))
        grid[:, index] = np.asarray(values, dtype=np.float64)
        if np.any(grid[:, self.frequency_index] <= 0):
            raise ParameterError(f"{self.frequency_param} must be > 0 over the whole grid")
        return grid

    def period(self, p: Sequence[float]) -> float:
        """Forcing period T = 2π/ω of parameter vector p."""
        return 2.0 * math.pi / float(p[self.frequency_index])


@nb.njit(cache=True, inline="always")
def harmonic_forcing(omega, t):
    """The forcing channels (cos ωt, sin ωt) of a system forced at frequency ω, at time t."""
    wt = omega * t
    return math.cos(wt), math.sin(wt)


# --- forced Duffing oscillator: x'' + δ x' + α x + β x³ = γ cos ωt -------------

@nb.njit(cache=True)
def duffing_forcing(t, p):
    return harmonic_forcing(p[4], t)


@nb.njit(cache=True, inline="always")
def duffing_field(x1, x2, q0, q1, v, p):
    return x2, -p[0] * x2 - p[1] * x1 - p[2] * x1 * x1 * x1 + p[3] * q0 + v


@nb.njit(cache=True, inline="always")
def duffing_jacobian(x1, x2, q0, q1, v, p):
    return 0.0, 1.0, -p[1] - 3.0 * p[2] * x1 * x1, -p[0]


DUFFING = ForcedSystem(
    name="duffing",
    field=duffing_field,
    jacobian=duffing_jacobian,
    forcing=duffing_forcing,
    param_names=("delta", "alpha", "beta", "gamma", "omega"),
    defaults=(0.3, -1.0, 1.0, 0.5, 1.2),
    frequency_param="omega",
    jacobian_trace=lambda p: -p[0],
    description="forced Duffing oscillator x'' + δx' + αx + βx³ = γ cos ωt",
    state_names=("x", "x'"),
)
"""Forced Duffing oscillator; (δ, α, β, γ, ω) = (0.3, -1, 1, 0.5, 1.2) is the classic chaotic case."""


@nb.njit(cache=True)
def linear_forcing(t, p):
    return harmonic_forcing(p[3], t)


@nb.njit(cache=True, inline="always")
def linear_field(x1, x2, q0, q1, v, p):
    return x2, -2.0 * p[0] * x2 - p[1] * x1 + p[2] * q0 + v


@nb.njit(cache=True, inline="always")
def linear_jacobian(x1, x2, q0, q1, v, p):
    return 0.0, 1.0, -p[1], -2.0 * p[0]


LINEAR_OSCILLATOR = ForcedSystem(
    name="linear_oscillator",
    field=linear_field,
    jacobian=linear_jacobian,
    forcing=linear_forcing,
    param_names=("zeta", "k", "a", "omega"),
    defaults=(0.05, 1.0, 1.0, 0.7),
    frequency_param="omega",
    jacobian_trace=lambda p: -2.0 * p[0],
    description="forced linear oscillator x'' + 2ζx' + kx = a cos ωt (analytic reference)",
    state_names=("x", "x'"),
)
"""Forced damped linear oscillator: exponents are known in closed form (both -ζ when underdamped)."""
