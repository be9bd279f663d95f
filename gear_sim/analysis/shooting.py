"""Periodic orbits of any :class:`~gear_sim.systems.ForcedSystem` by shooting on the stroboscopic map
(docs/dynamics.md, "Periodic orbits by shooting").

:func:`shoot` solves P^n(x) - x = 0 by Newton's method, P the map x(t0) -> x(t0 + T); the Jacobian,
the monodromy matrix M = dP^n/dx, is integrated with the state (M' = J(x(t), t) M, the RK4 tableau of
:mod:`gear_sim.integrate`) in a kernel compiled for each system.  With ``locate_kinks`` every RK4
step that crosses a switching value of x1 (``ForcedSystem.switching``) is split at the crossing
(Newton on the step fraction), each piece integrated with the Jacobian of its own side; the field is
continuous there, so M needs no jump.  :func:`kink_error` compares with fixed steps.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from gear_sim.integrate import RK4_C, rk4_step_source
from gear_sim.kernels import kernel_header, kernel_spec, load_generated, param_tuple
from gear_sim.params import ParameterError, check_int

#: the shooting kernel of a system, after the kernels' header (:func:`gear_sim.kernels.kernel_header`)
SHOOTING_TEMPLATE = '''\
INSET = 1e-12  # how far inside its side a piece's Jacobian is read at a switching value


@nb.njit(cache=True, inline="always")
def _rates(t, y1, y2, a, b, c, d, p, lo, hi):
    q0, q1 = _forcing(t, p)
    f1, f2 = _field(y1, y2, q0, q1, 0.0, p)
    z = min(max(y1, lo), hi)
    j11, j12, j21, j22 = _jac(z, y2, q0, q1, 0.0, p)
    return f1, f2, j11 * a + j12 * c, j11 * b + j12 * d, j21 * a + j22 * c, j21 * b + j22 * d


@nb.njit(cache=True, inline="always")
def _rk4(t, dt, y1, y2, a, b, c, d, p, lo, hi):
{step}
    return n1, n2, na, nb_, nc, nd


@nb.njit(cache=True, inline="always")
def _region(x, S):
    r = 0
    for s in S:
        if x > s:
            r += 1
    return r


@nb.njit(cache=True, inline="always")
def _bounds(r, S):
    lo = -np.inf if r == 0 else S[r - 1] + INSET * (1.0 + abs(S[r - 1]))
    hi = np.inf if r == S.shape[0] else S[r] - INSET * (1.0 + abs(S[r]))
    return lo, hi


@nb.njit(cache=True)
def flow(p_row, x1, x2, N, n_periods, S, locate):
    """n_periods periods of N RK4 steps from (x1, x2) at t = 0, with the monodromy matrix.

    S: the sorted switching values of x1 (empty: none); locate: split the steps at their
    crossings.  Returns (x1, x2, M (2, 2), min x1, max x1, mean of x1², crossings):
    the extremes include those of each step's cubic Hermite interpolant.
    """
    p = ({ptuple})
    h = 2.0 * math.pi / p_row[{freq_index}] / N
    a = 1.0; b = 0.0; c = 0.0; d = 1.0
    lo0 = -np.inf; hi0 = np.inf
    umin = x1; umax = x1; sq = 0.0
    n_cross = 0
    r = _region(x1, S)
    q0, q1 = _forcing(0.0, p)
    m_prev, _ = _field(x1, x2, q0, q1, 0.0, p)
    for i in range(N * n_periods):
        t = i * h
        u_prev = x1
        if not locate:
            x1, x2, a, b, c, d = _rk4(t, h, x1, x2, a, b, c, d, p, lo0, hi0)
        else:
            rem = h
            for piece in range(16):
                lo, hi = _bounds(r, S)
                z1, z2, za, zb, zc, zd = _rk4(t, rem, x1, x2, a, b, c, d, p, lo, hi)
                rn = _region(z1, S)
                if rn == r:
                    x1, x2, a, b, c, d = z1, z2, za, zb, zc, zd
                    break
                up = rn > r
                s = S[r] if up else S[r - 1]
                # bracket [0, 1] of the step fraction theta with g = x1(theta) - s
                tl = 0.0; th = 1.0; gl = x1 - s
                theta = min(max(gl / (x1 - z1), 0.0), 1.0)
                w1, w2, wa, wb, wc, wd = z1, z2, za, zb, zc, zd
                for it in range(30):
                    w1, w2, wa, wb, wc, wd = _rk4(t, theta * rem, x1, x2, a, b, c, d, p, lo, hi)
                    g = w1 - s
                    if abs(g) <= 1e-14 * (1.0 + abs(s)):
                        break
                    if (g > 0.0) == (gl > 0.0):
                        tl = theta; gl = g
                    else:
                        th = theta
                    q0, q1 = _forcing(t + theta * rem, p)
                    dg, _ = _field(w1, w2, q0, q1, 0.0, p)
                    nt = theta - g / (rem * dg) if dg != 0.0 else -1.0
                    if not (tl < nt < th):
                        nt = 0.5 * (tl + th)
                    if th - tl < 1e-15:
                        break
                    theta = nt
                x1 = s; x2 = w2; a = wa; b = wb; c = wc; d = wd
                t += theta * rem
                rem -= theta * rem
                r = r + 1 if up else r - 1
                n_cross += 1
                if rem <= 0.0:
                    break
        q0, q1 = _forcing((i + 1) * h, p)
        m_next, _ = _field(x1, x2, q0, q1, 0.0, p)
        # extremum of the cubic Hermite interpolant of x1 over the step
        if m_prev * m_next < 0.0:
            cc = 3.0 * (x1 - u_prev) - 2.0 * h * m_prev - h * m_next
            dd = 2.0 * (u_prev - x1) + h * m_prev + h * m_next
            bb = h * m_prev
            if abs(dd) < 1e-300:
                sr = -bb / (2.0 * cc) if cc != 0.0 else 0.5
            else:
                disc = max(cc * cc - 3.0 * dd * bb, 0.0)
                r1 = (-cc + math.sqrt(disc)) / (3.0 * dd)
                r2 = (-cc - math.sqrt(disc)) / (3.0 * dd)
                sr = r1 if 0.0 <= r1 <= 1.0 else r2
            sr = min(max(sr, 0.0), 1.0)
            ue = u_prev + sr * (bb + sr * (cc + sr * dd))
            umin = min(umin, ue); umax = max(umax, ue)
        umin = min(umin, x1); umax = max(umax, x1)
        sq += 0.5 * (u_prev * u_prev + x1 * x1)
        m_prev = m_next
    M = np.empty((2, 2))
    M[0, 0] = a; M[0, 1] = b; M[1, 0] = c; M[1, 1] = d
    return x1, x2, M, umin, umax, sq / (N * n_periods), n_cross
'''


def _template_step() -> str:
    state = ("y1", "y2", "a", "b", "c", "d")
    out = ("n1", "n2", "na", "nb_", "nc", "nd")

    def rate(i: int, s: Sequence[str]) -> str:
        c = float(RK4_C[i])
        when = "t" if c == 0.0 else f"t + {c!r} * dt"
        return f"_rates({when}, {', '.join(s)}, p, lo, hi)"

    return "\n".join(rk4_step_source(state, out, "dt", rate, "", " " * 4))


_by_system: dict[int, tuple[Any, Any, np.ndarray]] = {}


def _kernel_and_switching(system: Any) -> tuple[Any, np.ndarray]:
    """The compiled ``flow`` of a system and its switching values, sorted (cached per system object)."""
    hit = _by_system.get(id(system))
    if hit is None or hit[0] is not system:  # keyed by id, checked by identity
        spec = kernel_spec(system)
        source = kernel_header(spec) + SHOOTING_TEMPLATE.format(
            step=_template_step(), ptuple=param_tuple("p_row[{}]", system.n_params), **spec)
        hit = (system, load_generated(f"gear_sim_shooting_{spec['name']}", source).flow,
               np.asarray(sorted(system.switching), dtype=np.float64))
        _by_system[id(system)] = hit
    return hit[1], hit[2]


@dataclass(frozen=True)
class ShootingSettings:
    """How orbits are computed.

    steps_per_period : RK4 steps per forcing period.
    locate_kinks : split the steps at the crossings of the system's switching values.
    tol : Newton stops when |P^n(x) - x| <= tol * (1 + |x|) (max-norm).
    max_iter : Newton iterations before :class:`ShootingError`.
    max_step : largest Newton step (max-norm) taken; longer ones are scaled down.
    """

    steps_per_period: int = 400
    locate_kinks: bool = True
    tol: float = 1e-10
    max_iter: int = 40
    max_step: float = 1.0

    def __post_init__(self) -> None:
        check_int("steps_per_period", self.steps_per_period, 4)
        if not (self.tol > 0 and math.isfinite(self.tol)):
            raise ParameterError(f"tol must be > 0, got {self.tol!r}")
        check_int("max_iter", self.max_iter, 1)
        if not self.max_step > 0:
            raise ParameterError(f"max_step must be > 0, got {self.max_step!r}")


class ShootingError(RuntimeError):
    """Newton's method did not converge; says where (parameters, point) and why (residual, step)."""

    def __init__(self, message: str, *, params: np.ndarray, x: np.ndarray, residual: float, step: float,
                 iterations: int) -> None:
        super().__init__(message)
        self.params, self.x, self.residual, self.step, self.iterations = params, x, residual, step, iterations


@dataclass
class Flow:
    """One shot: end point (2,), monodromy (2, 2), min/max/RMS of x1 over it, kink crossings."""

    x: np.ndarray
    monodromy: np.ndarray
    x1_min: float
    x1_max: float
    x1_rms: float
    crossings: int


def flow(system: Any, p: np.ndarray, x0: Sequence[float], n_periods: int = 1,
         settings: ShootingSettings = ShootingSettings()) -> Flow:
    """Integrate n_periods forcing periods from x0 at t = 0 with the variational equation."""
    k, S = _kernel_and_switching(system)
    x1, x2, M, lo, hi, sq, nc = k(np.asarray(p, dtype=np.float64), float(x0[0]), float(x0[1]),
                                  int(settings.steps_per_period), int(n_periods), S,
                                  settings.locate_kinks and S.size > 0)
    return Flow(np.array([x1, x2]), M, float(lo), float(hi), float(math.sqrt(sq)), int(nc))


@dataclass
class PeriodicOrbit:
    """A period-n orbit: its section point x (2,) at t = 0 (mod nT), parameters, multipliers.

    multipliers : the monodromy matrix's eigenvalues (complex, shape (2,)), largest modulus first.
    x1_min, x1_max, x1_rms : extremes and RMS of x1 over the orbit (cubic Hermite between steps).
    regime : the system's label of the motion (e.g. contact state), or ''.
    iterations, residual : what Newton took and left.
    """

    system: str
    params: np.ndarray
    x: np.ndarray
    period: int
    monodromy: np.ndarray
    multipliers: np.ndarray
    x1_min: float
    x1_max: float
    x1_rms: float
    regime: str
    iterations: int
    residual: float
    located: bool = True
    crossings: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


def multipliers_of(M: np.ndarray) -> np.ndarray:
    """Eigenvalues of a 2 x 2 monodromy matrix, largest modulus first, as complex numbers."""
    half_tr = 0.5 * (M[0, 0] + M[1, 1])
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    root = cmath.sqrt(half_tr * half_tr - det)
    a, b = half_tr + root, half_tr - root
    return np.array([a, b] if abs(a) >= abs(b) else [b, a], dtype=complex)


def orbit_from_flow(system: Any, p: np.ndarray, x: np.ndarray, period: int, f: Flow, iterations: int,
                    residual: float, settings: ShootingSettings) -> PeriodicOrbit:
    regime = system.regime((f.x1_min, f.x1_max, np.nan, np.nan)) if system.regime else ""
    return PeriodicOrbit(system.name, np.asarray(p, float).copy(), np.asarray(x, float).copy(), int(period),
                         f.monodromy, multipliers_of(f.monodromy), f.x1_min, f.x1_max, f.x1_rms, regime,
                         iterations, residual, bool(settings.locate_kinks and system.switching), f.crossings)


def shoot(system: Any, params: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None, *,
          period: int = 1, settings: ShootingSettings = ShootingSettings()) -> PeriodicOrbit:
    """The period-``period`` orbit through (near) x0, by Newton's method on P^n(x) - x.

    params : a mapping/dataclass of parameters (defaults otherwise) or a full vector (n_params,).
    x0 : the starting guess (default: the system's ``default_x0``).
    Raises :class:`ShootingError` (with the last residual and step) if Newton does not converge.
    """
    check_int("period", period, 1)
    if isinstance(params, np.ndarray):
        p = np.asarray(params, dtype=np.float64)
        if p.shape != (system.n_params,):
            raise ParameterError(f"params must have shape ({system.n_params},), got {p.shape}")
    else:
        p = system.param_vector(params)
    x = np.array(system.default_x0 if x0 is None else x0, dtype=np.float64)
    if x.shape != (2,) or not np.all(np.isfinite(x)):
        raise ParameterError(f"x0 must be two finite numbers, got {x0!r}")
    step = float("nan")
    res = float("inf")
    for it in range(settings.max_iter + 1):
        f = flow(system, p, x, period, settings)
        F = f.x - x
        res = float(np.max(np.abs(F)))
        if not np.isfinite(res):
            raise ShootingError(_where(system, p, x, period) + f": the flow diverged (not finite) at Newton "
                                f"iteration {it}; last step {step:.3g}", params=p, x=x, residual=res, step=step,
                                iterations=it)
        if res <= settings.tol * (1.0 + float(np.max(np.abs(x)))):
            return orbit_from_flow(system, p, x, period, f, it, res, settings)
        if it == settings.max_iter:
            break
        J = f.monodromy - np.eye(2)
        try:
            dx = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            raise ShootingError(_where(system, p, x, period) + f": M - I is singular (a multiplier is 1), "
                                f"residual {res:.3g}", params=p, x=x, residual=res, step=step,
                                iterations=it) from None
        step = float(np.max(np.abs(dx)))
        if step > settings.max_step:
            dx *= settings.max_step / step
        x = x + dx
    raise ShootingError(_where(system, p, x, period) + f": Newton did not converge in {settings.max_iter} "
                        f"iterations: last residual {res:.3g}, last step {step:.3g} (tol {settings.tol:g})",
                        params=p, x=x, residual=res, step=step, iterations=settings.max_iter)


def _where(system: Any, p: np.ndarray, x: np.ndarray, period: int) -> str:
    ps = ", ".join(f"{n}={v:.6g}" for n, v in zip(system.param_names, p))
    return f"{system.name} period-{period} orbit at {ps}, x = ({x[0]:.6g}, {x[1]:.6g})"


def cycle_is_unstable(system: Any, p: np.ndarray, points: np.ndarray, steps_per_period: int, tol: float) -> bool:
    """Whether a cycle found by forward integration (its n section points, shape (n, 2)) is an
    unstable periodic orbit: Newton from its first point converges to within ``tol`` of it and a
    multiplier lies outside the unit circle.  False when Newton fails (no verdict)."""
    pts = np.asarray(points, dtype=np.float64)
    try:
        o = shoot(system, np.asarray(p, dtype=np.float64), pts[0], period=len(pts),
                  settings=ShootingSettings(steps_per_period=int(steps_per_period), max_iter=10))
    except ShootingError:
        return False
    return bool(np.max(np.abs(o.x - pts[0])) <= tol and np.max(np.abs(o.multipliers)) > 1.0)


@dataclass
class KinkError:
    """How far the fixed-step orbit lies from the kink-located one (same steps per period)."""

    located: PeriodicOrbit
    fixed: PeriodicOrbit
    point_error: float        # max-norm distance of the section points
    multiplier_error: float   # largest distance between the sorted multipliers


def kink_error(system: Any, params: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None, *,
               period: int = 1, settings: ShootingSettings = ShootingSettings()) -> KinkError:
    """Solve the orbit with and without locating the kinks and compare them."""
    from dataclasses import replace
    loc = shoot(system, params, x0, period=period, settings=replace(settings, locate_kinks=True))
    fix = shoot(system, loc.params, loc.x, period=period, settings=replace(settings, locate_kinks=False))
    return KinkError(loc, fix, float(np.max(np.abs(loc.x - fix.x))),
                     float(np.max(np.abs(loc.multipliers - fix.multipliers))))
