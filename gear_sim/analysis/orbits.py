"""Pseudo-arclength continuation of periodic orbits of any ForcedSystem, with their bifurcations.

The unknowns are y = (x1, x2, λ): the orbit's section point and one parameter.  A
branch is a curve of solutions of G(x, λ) = P^n(x; λ) - x = 0 (2 equations);
each step predicts along the unit tangent τ (the null vector of [M - I | G_λ],
the cross product of its two rows, M from the variational equation, G_λ by
central differences) and corrects by Newton's method on G = 0 together with
τ·(y - y_prev) = Δs.  So folds are passed, and stable and unstable orbits are
followed alike.

Test functions, evaluated at every point, whose sign changes mark a bifurcation
between two points.  It is then located by Newton's method on G = 0 and the test
function (:func:`gear_sim.analysis.locate.locate_point`) from the nearer point;
should that fail, by the Illinois (regula falsi) method on the arclength until the
parameter is known to ``locate_tol``:

* fold:            det(M - I) = (1 - μ1)(1 - μ2)   (a multiplier through +1);
* period doubling: det(M + I) = (1 + μ1)(1 + μ2)   (through -1);
* Neimark-Sacker:  det M - 1 while the multipliers are a complex pair (for a
  planar system of constant divergence, such as the three built in, det M is
  exp(∫ div) < 1, so it cannot occur there);
* grazing:         min x1 - s and max x1 - s for each switching value s.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.locate import locate_point
from gear_sim.analysis.shooting import (PeriodicOrbit, ShootingError, ShootingSettings, flow, orbit_from_flow,
                                        shoot)
from gear_sim.params import ParameterError

KINDS = ("fold", "period doubling", "neimark-sacker", "grazing")


@dataclass(frozen=True)
class ContinuationSettings:
    """How a branch is followed.

    ds : first arclength step (in (x1, x2, λ) space); ds_min, ds_max : its bounds.
    max_points : points per direction before stopping.
    newton_tol : corrector tolerance on |G| (max-norm); max_newton : corrector iterations.
    locate_tol : bifurcations are located until λ is known to this and the test function
        (a multiplier's distance from ±1, times the other's from it) is below it.
    fd_step : relative step of the central difference G_λ.
    """

    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.05
    max_points: int = 2000
    newton_tol: float = 1e-10
    max_newton: int = 8
    locate_tol: float = 1e-8
    fd_step: float = 1e-6

    def __post_init__(self) -> None:
        if not 0 < self.ds_min <= self.ds <= self.ds_max:
            raise ParameterError(f"need 0 < ds_min <= ds <= ds_max, got {self.ds_min!r}, {self.ds!r}, "
                                 f"{self.ds_max!r}")
        if int(self.max_points) != self.max_points or self.max_points < 1:
            raise ParameterError(f"max_points must be an integer >= 1, got {self.max_points!r}")
        for name in ("newton_tol", "locate_tol", "fd_step"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass
class Bifurcation:
    """A located bifurcation: its kind, the orbit there and (for grazing) the switching value touched."""

    kind: str
    value: float
    orbit: PeriodicOrbit
    detail: str = ""
    index: int = 0  # the branch point after which it lies
    newton_total: int = 0  # Newton iterations of the branch's continuation until it was located


@dataclass
class Branch:
    """Points along a branch, in arclength order (the start point is row ``start``).

    values (n,), points (n, 2), multipliers (n, 2) complex, stable (n,) bool,
    x1_min/x1_max/x1_rms (n,), regimes (n,) list; bifurcations located on it; ``stops``
    says why each direction ended.
    """

    system: str
    param_name: str
    period: int
    orbits: list[PeriodicOrbit]
    bifurcations: list[Bifurcation]
    start: int = 0
    stops: dict = field(default_factory=dict)
    newton_iterations: int = 0

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(o, name) for o in self.orbits])

    @property
    def values(self) -> np.ndarray:
        return np.array([o.extra["value"] for o in self.orbits])

    @property
    def stable(self) -> np.ndarray:
        return np.array([o.stable for o in self.orbits])

    def rows(self) -> list[dict]:
        """One dict per point: the branch table (CSV/JSON)."""
        out = []
        for o in self.orbits:
            m = o.multipliers
            out.append({self.param_name: o.extra["value"], "x1": o.x[0], "x2": o.x[1], "period": o.period,
                        "x1_max": o.x1_max, "x1_min": o.x1_min, "x1_rms": o.x1_rms,
                        "mu1_re": m[0].real, "mu1_im": m[0].imag, "mu2_re": m[1].real, "mu2_im": m[1].imag,
                        "stable": bool(o.stable), "regime": o.regime})
        return out


def indicators(o: PeriodicOrbit, switching: Sequence[float]) -> np.ndarray:
    """(fold, period doubling, Neimark-Sacker, grazing min/max per switching value) of an orbit."""
    M = o.monodromy
    det = float(np.linalg.det(M))
    tr = float(np.trace(M))
    complex_pair = tr * tr < 4.0 * det
    g = [1.0 - tr + det, 1.0 + tr + det, det - 1.0 if complex_pair else np.nan]
    for s in switching:
        g += [o.x1_min - s, o.x1_max - s]
    return np.array(g)


def _kind_of(k: int, switching: Sequence[float]) -> tuple[str, str]:
    if k < 3:
        return KINDS[k], ""
    s = switching[(k - 3) // 2]
    return "grazing", f"{'min' if (k - 3) % 2 == 0 else 'max'} x1 = {s:g}"


def _null_vector(A: np.ndarray) -> np.ndarray:
    """The unit null vector of a 2 x 3 matrix: the cross product of its rows."""
    a, b = A[0], A[1]
    t = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    return t / math.sqrt(t @ t)


class _Problem:
    """G(x, λ) and its Jacobian for one system, parameter and period."""

    def __init__(self, system: Any, base: np.ndarray, index: int, period: int, shooting: ShootingSettings,
                 fd_step: float) -> None:
        self.system, self.base, self.index, self.period = system, base, index, period
        self.shooting, self.fd_step = shooting, fd_step
        self.newton = 0

    def params(self, lam: float) -> np.ndarray:
        p = self.base.copy()
        p[self.index] = lam
        return p

    def g_lambda(self, y: np.ndarray) -> np.ndarray:
        """G_λ (2,) at y by central differences."""
        lam = float(y[2])
        d = self.fd_step * (1.0 + abs(lam))
        fp = flow(self.system, self.params(lam + d), y[:2], self.period, self.shooting).x
        fm = flow(self.system, self.params(lam - d), y[:2], self.period, self.shooting).x
        return (fp - fm) / (2 * d)

    def evaluate(self, y: np.ndarray, g_lam: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, Any]:
        """G (2,), the 2 x 3 Jacobian [M - I | G_λ] (G_λ as given, else fresh), and the flow at y."""
        f = flow(self.system, self.params(float(y[2])), y[:2], self.period, self.shooting)
        g_lam = self.g_lambda(y) if g_lam is None else g_lam
        return f.x - y[:2], np.column_stack([f.monodromy - np.eye(2), g_lam]), f

    def orbit(self, y: np.ndarray, f: Any, iterations: int, residual: float) -> PeriodicOrbit:
        o = orbit_from_flow(self.system, self.params(float(y[2])), y[:2], self.period, f, iterations, residual,
                            self.shooting)
        o.extra.update(value=float(y[2]), shooting=self.shooting)
        return o

    def correct(self, y0: np.ndarray, tau: np.ndarray, anchor: np.ndarray, ds: float, tol: float,
                max_iter: int) -> tuple[np.ndarray, np.ndarray, PeriodicOrbit] | None:
        """Newton on (G = 0, τ·(y - anchor) = ds) from y0; returns (y, tangent, orbit) or None."""
        y = y0.copy()
        g_lam = None  # G_λ of the first iterate serves the later ones (a chord in λ); fresh once converged
        for it in range(max_iter + 1):
            G, A, f = self.evaluate(y, g_lam)
            g_lam = A[:, 2]
            self.newton += 1
            res = float(np.max(np.abs(G)))
            if not np.isfinite(res):
                return None
            arc = float(tau @ (y - anchor)) - ds
            if res <= tol * (1.0 + float(np.max(np.abs(y[:2])))) and abs(arc) <= 1e-9 * (1.0 + abs(ds)):
                if it:
                    A[:, 2] = self.g_lambda(y)
                t = _null_vector(A)
                if t @ tau < 0:
                    t = -t
                return y, t, self.orbit(y, f, it, res)
            if it == max_iter:
                return None
            J = np.vstack([A, tau])
            try:
                dy = np.linalg.solve(J, -np.concatenate([G, [arc]]))
            except np.linalg.LinAlgError:
                return None
            y = y + dy
        return None


def _locate(prob: _Problem, ya: np.ndarray, ta: np.ndarray, sa: float, gb: float, s_b: float, k: int,
            settings: ContinuationSettings, switching: Sequence[float]) -> PeriodicOrbit | None:
    """Illinois iteration on the arclength σ from point a for the zero of test function k."""
    lo, hi = 0.0, s_b
    glo, ghi = sa, gb
    lam_lo, lam_hi = float(ya[2]), np.nan
    best = None
    side = 0
    for _ in range(60):
        sig = hi - ghi * (hi - lo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not (min(lo, hi) < sig < max(lo, hi)):
            sig = 0.5 * (lo + hi)
        r = prob.correct(ya + sig * ta, ta, ya, sig, settings.newton_tol, settings.max_newton + 4)
        if r is None:
            return best
        y, _, o = r
        g = indicators(o, switching)[k]
        best = o
        if not np.isfinite(g):
            return best
        if abs(g) <= settings.locate_tol and abs(y[2] - lam_lo) < settings.locate_tol \
                and not abs(y[2] - lam_hi) >= settings.locate_tol:
            return best
        if (g > 0) == (glo > 0):
            lo, glo, lam_lo = sig, g, float(y[2])
            if side == -1:
                ghi *= 0.5
            side = -1
        else:
            hi, ghi, lam_hi = sig, g, float(y[2])
            if side == 1:
                glo *= 0.5
            side = 1
        if (abs(lam_hi - lam_lo) < settings.locate_tol and abs(g) <= settings.locate_tol) or g == 0.0 \
                or abs(hi - lo) < 1e-14:
            return best
    return best


def _locate_direct(system: Any, param: str, near: PeriodicOrbit, bracket: tuple[float, float], k: int,
                   switching: Sequence[float], settings: ContinuationSettings) -> PeriodicOrbit | None:
    """Test function k's zero by Newton on (G = 0, g_k = 0) from the bracket's point nearer to it,
    if that converges within the bracket's width of the bracket (else None: Illinois takes over)."""
    kind, _ = _kind_of(k, switching)
    if kind == "neimark-sacker":
        return None
    extra = {}
    if kind == "grazing":
        extra = dict(side="min" if (k - 3) % 2 == 0 else "max", switching=switching[(k - 3) // 2])
    try:
        f = locate_point(system, param, near, kind, tol=min(settings.newton_tol, settings.locate_tol), **extra)
    except ShootingError:
        return None
    lo, hi = min(bracket), max(bracket)
    return f.orbit if lo - (hi - lo) <= f.value <= hi + (hi - lo) else None


def continue_orbit(system: Any, param: str, orbit: PeriodicOrbit, bounds: tuple[float, float], *,
                   settings: ContinuationSettings = ContinuationSettings(), directions: Sequence[int] = (1, -1),
                   tangent: np.ndarray | None = None, progress: Callable[[str], None] | None = None) -> Branch:
    """Follow the branch through ``orbit`` in parameter ``param`` until it leaves ``bounds`` (both ways).

    orbit : a solved orbit (:func:`gear_sim.analysis.shooting.shoot`); its period and shooting
        settings (``orbit.extra['shooting']``, else the defaults) are kept.
    tangent : the first direction (x1, x2, λ) (e.g. the eigenvector at a period doubling);
        default the branch's own tangent, oriented so that direction +1 increases λ.
    Returns a :class:`Branch` with the located bifurcations.
    """
    if param not in system.param_names:
        raise ParameterError(f"unknown parameter {param!r} for {system.name}; known: {list(system.param_names)}")
    lo, hi = float(min(bounds)), float(max(bounds))
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError(f"bounds must be two finite, different numbers, got {bounds!r}")
    index = system.param_names.index(param)
    shooting = orbit.extra.get("shooting", ShootingSettings())
    prob = _Problem(system, orbit.params.copy(), index, orbit.period, shooting, settings.fd_step)
    sw = tuple(sorted(system.switching))
    y0 = np.array([orbit.x[0], orbit.x[1], orbit.params[index]])
    G, A, f = prob.evaluate(y0)
    t0 = _null_vector(A) if tangent is None else np.asarray(tangent, float)
    t0 = t0 / np.linalg.norm(t0)
    if tangent is None and t0[2] < 0:
        t0 = -t0
    first = prob.orbit(y0, f, orbit.iterations, float(np.max(np.abs(G))))
    sides: dict[int, tuple[list, list]] = {}
    stops = {}
    for direction in directions:
        pts, bifs = [], []
        y, tau, o = y0.copy(), direction * t0, first
        g = indicators(o, sw)
        ds = settings.ds
        while len(pts) < settings.max_points:
            r = prob.correct(y + ds * tau, tau, y, ds, settings.newton_tol, settings.max_newton)
            if r is None:
                ds *= 0.5
                if ds < settings.ds_min:
                    stops[direction] = f"corrector failed at {param} = {y[2]:.6g} with ds < {settings.ds_min:g}"
                    break
                continue
            yn, tn, on = r
            gn = indicators(on, sw)
            for k in np.flatnonzero(np.isfinite(g) & np.isfinite(gn) & (np.sign(g) * np.sign(gn) < 0)):
                b = _locate_direct(system, param, o if abs(g[k]) < abs(gn[k]) else on, (y[2], yn[2]), int(k), sw,
                                   settings)
                if b is None:
                    b = _locate(prob, y, tau, g[k], gn[k], ds, int(k), settings, sw)
                if b is not None:
                    kind, detail = _kind_of(int(k), sw)
                    bifs.append(Bifurcation(kind, b.extra["value"], b, detail, len(pts), prob.newton))
                    if progress:
                        progress(f"{kind} at {param} = {b.extra['value']:.8g} {detail}".rstrip())
            pts.append(on)
            y, tau, o, g = yn, tn, on, gn
            ds = min(ds * 1.3, settings.ds_max) if on.iterations <= 3 else max(ds * 0.7, settings.ds_min)
            if not lo <= y[2] <= hi:
                stops[direction] = f"left [{lo:g}, {hi:g}] at {param} = {y[2]:.6g}"
                break
        else:
            stops[direction] = f"max_points = {settings.max_points} reached at {param} = {y[2]:.6g}"
        if progress:
            progress(f"direction {direction:+d}: {len(pts)} points, {len(bifs)} bifurcations; {stops[direction]}")
        sides[direction] = (pts, bifs)
    back_pts, back_bifs = sides.get(-1, ([], []))
    fwd_pts, fwd_bifs = sides.get(1, ([], []))
    orbits = back_pts[::-1] + [first] + fwd_pts
    start = len(back_pts)
    bifs = [replace(b, index=start - 1 - b.index) for b in back_bifs[::-1]] + \
           [replace(b, index=start + b.index) for b in fwd_bifs]
    return Branch(system.name, param, orbit.period, orbits, bifs, start, stops, prob.newton)


def find_orbit(system: Any, params: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None, *,
               period: int = 1, settings: ShootingSettings = ShootingSettings(),
               settle_periods: int = 0) -> PeriodicOrbit:
    """:func:`shoot` after ``settle_periods`` periods of forward integration from x0 (a seed off the orbit)."""
    p = system.param_vector(params) if not isinstance(params, np.ndarray) else params
    x = np.array(system.default_x0 if x0 is None else x0, dtype=float)
    if settle_periods:
        x = flow(system, p, x, settle_periods, settings).x
    o = shoot(system, p, x, period=period, settings=settings)
    o.extra["shooting"] = settings
    return o


def switch_period_doubling(system: Any, param: str, bif: Bifurcation, bounds: tuple[float, float], *,
                           settings: ContinuationSettings = ContinuationSettings(),
                           progress: Callable[[str], None] | None = None) -> Branch:
    """The period-2n branch born at a located period doubling, followed from there.

    The new branch leaves the period-n one along the eigenvector of the multiplier -1
    (a pitchfork of P^2n); that is the first predictor's direction.
    """
    if bif.kind != "period doubling":
        raise ParameterError(f"bif must be a period doubling, got {bif.kind!r}")
    o = bif.orbit
    w, v = np.linalg.eig(o.monodromy)
    e = np.real(v[:, int(np.argmin(np.abs(w + 1.0)))])
    shooting = o.extra.get("shooting", ShootingSettings())
    index = system.param_names.index(param)
    seed = replace(o, period=2 * o.period, extra=dict(o.extra, shooting=shooting))
    seed.params = o.params.copy()
    seed.params[index] = bif.value
    tangent = np.array([e[0], e[1], 0.0])
    # one direction: the other half of the pitchfork is the same orbit shifted by n periods
    return continue_orbit(system, param, seed, bounds, settings=settings, directions=(1,), tangent=tangent,
                          progress=progress)


def stderr_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


__all__ = ["Bifurcation", "Branch", "ContinuationSettings", "ShootingError", "continue_orbit", "find_orbit",
           "switch_period_doubling", "indicators", "stderr_progress"]
