"""The gear pair driven by mesh tables, as :class:`~gear_sim.systems.ForcedSystem` s every analysis takes.

Dimensionless general form (docs/model.md, "Mesh tables"), θ = ωt the mesh phase::

    u'' + 2ξ u' + κ(θ) f(u) = fav - ω² ε''(θ)
    κ(θ) = 1 + k_scale δ(θ)          δ: the stiffness table's relative variation k/k0 - 1
    ε(θ) = e_scale e(θ)              e: the STE table (in units of b, or µm with e_scale = 1/b[µm])

The forcing channels are (q0, q1) = (κ(θ), -ω² ε''(θ)), so the field is as cheap as the cosine
model's and the sweep kernels tabulate them once per period as they do for it.  The table travels
in the parameter vector p = (xi, fav, omega, k_scale, e_scale, coefficients...):

* Fourier form, H harmonics (:func:`fourier_system`): k_c1, k_s1, ..., k_cH, k_sH, e_c1, ..., e_sH;
  harmonic n evaluated by the angle-addition recurrence from cos θ, sin θ; ε'' analytic.
* Resampled form, M knots (:func:`spline_system`): the periodic cubic spline of δ on θ_i = 2π i/M
  (k_y0..: knot values, k_m0..: Δ²/6 times the second derivatives, Δ = 2π/M) and ε'' at the knots
  (e_m0..; ε'' of a cubic spline is linear between knots).

One system per H (or M), module-level (``FOURIER_<H>``, ``SPLINE_<M>``, made on first use), so
that :func:`gear_sim.analysis.catalog.system_ref` names it for worker processes.  With one harmonic,
k_c1 = k1 and e_c1 = fe (the defaults of ``FOURIER_1``) it is the paper's model.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from gear_sim.model import GEAR_PAIR, backlash, backlash_slope, contact_regime
from gear_sim.params import GearParams
from gear_sim.systems import ForcedSystem

#: the parameters before the table's coefficients
BASE_NAMES = ("xi", "fav", "omega", "k_scale", "e_scale")
NB = len(BASE_NAMES)
_TWO_PI = 2.0 * math.pi


@nb.njit(cache=True)
def fourier_forcing(t, p):
    """(κ(θ), -ω² ε''(θ)) at time t of the Fourier form (H = (len(p) - 5) // 4 harmonics)."""
    H = (len(p) - 5) // 4
    th = p[2] * t
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = c1
    s = s1
    d = 0.0
    a = 0.0
    for n in range(1, H + 1):
        i = 5 + 2 * (n - 1)
        j = i + 2 * H
        d += p[i] * c + p[i + 1] * s
        a += (n * n) * (p[j] * c + p[j + 1] * s)
        c, s = c * c1 - s * s1, s * c1 + c * s1
    return 1.0 + p[3] * d, p[4] * p[2] * p[2] * a


@nb.njit(cache=True)
def spline_forcing(t, p):
    """(κ(θ), -ω² ε''(θ)) at time t of the resampled form (M = (len(p) - 5) // 3 knots)."""
    M = (len(p) - 5) // 3
    x = p[2] * t * (M / 6.283185307179586)
    x -= math.floor(x / M) * M
    i = int(x)
    if i >= M:
        i = M - 1
    r = x - i
    i1 = i + 1 if i + 1 < M else 0
    r1 = 1.0 - r
    d = (r1 * p[5 + i] + r * p[5 + i1] + (r1 * r1 * r1 - r1) * p[5 + M + i]
         + (r * r * r - r) * p[5 + M + i1])
    e2 = r1 * p[5 + 2 * M + i] + r * p[5 + 2 * M + i1]
    return 1.0 + p[3] * d, -p[4] * p[2] * p[2] * e2


@nb.njit(cache=True, inline="always")
def mesh_field(x1, x2, q0, q1, v, p):
    """Right-hand side (x1', x2') with q0 = κ(θ), q1 = -ω² ε''(θ) and control v (b0 = 1)."""
    return x2, -2.0 * p[0] * x2 - q0 * backlash(x1) + p[1] + q1 + v


@nb.njit(cache=True, inline="always")
def mesh_jacobian(x1, x2, q0, q1, v, p):
    """Jacobian of :func:`mesh_field` in (x1, x2): (j11, j12, j21, j22)."""
    return 0.0, 1.0, -q0 * backlash_slope(x1), -2.0 * p[0]


def _base_defaults() -> tuple[float, ...]:
    g = GearParams()
    return (g.xi, g.fav, g.omega, 1.0, 1.0)


def fourier_names(harmonics: int) -> tuple[str, ...]:
    n = range(1, harmonics + 1)
    return BASE_NAMES + tuple(f"k_{a}{i}" for i in n for a in "cs") + tuple(f"e_{a}{i}" for i in n for a in "cs")


def spline_names(points: int) -> tuple[str, ...]:
    return BASE_NAMES + tuple(f"{q}{i}" for q in ("k_y", "k_m", "e_m") for i in range(points))


def _system(name: str, forcing, names: tuple[str, ...], defaults: tuple[float, ...], what: str) -> ForcedSystem:
    return ForcedSystem(name=name, field=mesh_field, jacobian=mesh_jacobian, forcing=forcing, param_names=names,
                        defaults=defaults, frequency_param="omega", jacobian_trace=lambda p: -2.0 * p[0],
                        description=f"gear pair driven by mesh tables ({what}; docs/model.md)",
                        state_names=GEAR_PAIR.state_names, default_x0=GEAR_PAIR.default_x0,
                        regime=contact_regime, switching=GEAR_PAIR.switching)


def _cached(key: str, make) -> ForcedSystem:
    """The module attribute ``key`` (a system made once per size, so worker processes can name it)."""
    if key not in globals():
        globals()[key] = make()
    return globals()[key]


def fourier_system(harmonics: int) -> ForcedSystem:
    """The Fourier-form system of ``harmonics`` harmonics (``FOURIER_<H>``; defaults: the paper's cosines)."""
    if harmonics < 1:
        raise ValueError(f"harmonics must be >= 1, got {harmonics}")

    def make() -> ForcedSystem:
        g = GearParams()
        coef = np.zeros((2, harmonics, 2))
        coef[0, 0, 0], coef[1, 0, 0] = g.k1, g.fe
        return _system(f"gear_mesh_fourier{harmonics}", fourier_forcing, fourier_names(harmonics),
                       _base_defaults() + tuple(coef.ravel()), f"Fourier series, {harmonics} harmonics")
    return _cached(f"FOURIER_{int(harmonics)}", make)


def cosine_knots(amplitude: float, points: int) -> tuple[np.ndarray, np.ndarray]:
    """Knot values and second derivatives of amplitude·cos θ on ``points`` uniform knots."""
    theta = _TWO_PI * np.arange(points) / points
    return amplitude * np.cos(theta), -amplitude * np.cos(theta)


def spline_params(k_knots: tuple[np.ndarray, np.ndarray], e_second: np.ndarray) -> tuple[float, ...]:
    """The coefficients of the resampled form: knot values and second derivatives of δ, ε'' at the knots."""
    y, m = k_knots
    delta = _TWO_PI / y.size
    return tuple(np.concatenate([y, m * delta * delta / 6.0, e_second]))


def spline_system(points: int) -> ForcedSystem:
    """The resampled-form system of ``points`` knots (``SPLINE_<M>``; defaults: the paper's cosines)."""
    if points < 8:
        raise ValueError(f"points must be >= 8, got {points}")

    def make() -> ForcedSystem:
        g = GearParams()
        coef = spline_params(cosine_knots(g.k1, points), cosine_knots(g.fe, points)[1])
        return _system(f"gear_mesh_spline{points}", spline_forcing, spline_names(points),
                       _base_defaults() + coef, f"periodic cubic spline, {points} points")
    return _cached(f"SPLINE_{int(points)}", make)


def __getattr__(name: str) -> ForcedSystem:
    """``FOURIER_<H>`` and ``SPLINE_<M>`` on first use (a worker process resolving a system reference)."""
    kind, _, n = name.partition("_")
    if n.isdigit() and kind in ("FOURIER", "SPLINE"):
        return fourier_system(int(n)) if kind == "FOURIER" else spline_system(int(n))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
