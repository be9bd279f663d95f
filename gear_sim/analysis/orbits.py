"""Pseudo-arclength continuation of periodic orbits of any ForcedSystem, with their bifurcations
(docs/dynamics.md, "Periodic orbits by shooting": "Continuation").

A branch solves G(x, λ) = P^n(x; λ) - x = 0 (:mod:`gear_sim.analysis.arclength`), so folds are
passed and stable and unstable orbits are followed alike.  The test functions of an orbit
(:func:`indicators`: det(M - I), det(M + I), det M - 1 for a complex pair, min/max x1 - s per
switching value s) change sign between two points at a bifurcation (:data:`KINDS`; a multiplier
through +1 is a fold where the branch turns back in λ, a branch point where it runs on).  It is
located by Newton's method on G = 0 and the test function
(:func:`gear_sim.analysis.locate.locate_point`), else by the Illinois method on the arclength
(on λ, each iterate solved at fixed λ, for a branch point, where that Newton system is singular).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.arclength import BranchProblem, null_vector
from gear_sim.analysis.locate import FD_STEP, NEWTON_TOL, locate_point
from gear_sim.analysis.shooting import PeriodicOrbit, ShootingError, ShootingSettings, flow, shoot
from gear_sim.params import ParameterError, check_int

KINDS = ("fold", "period doubling", "neimark-sacker", "grazing", "branch point")


@dataclass(frozen=True)
class ContinuationSettings:
    """How a branch is followed (arclength in (x1, x2, λ) space).

    The step grows by 1.3 after a corrector of at most 3 iterations and shrinks by 0.7 after a
    longer one, within [ds_min, ds_max]; a corrector that fails halves it.
    """

    ds: float = 0.01
    """first arclength step"""
    ds_min: float = 1e-6
    """smallest step: the corrector failing below it ends the direction"""
    ds_max: float = 0.05
    """largest step"""
    max_points: int = 2000
    """points per direction before stopping"""
    newton_tol: float = NEWTON_TOL
    """corrector tolerance on |G| (max-norm)"""
    max_newton: int = 8
    """corrector iterations per step"""
    locate_tol: float = 1e-8
    """bifurcations are located until λ is known to this and the multiplier crossing ±1 (or the
    test function) is within it"""
    fd_step: float = FD_STEP
    """relative step of the central difference G_λ"""

    def __post_init__(self) -> None:
        if not 0 < self.ds_min <= self.ds <= self.ds_max:
            raise ParameterError(f"need 0 < ds_min <= ds <= ds_max, got {self.ds_min!r}, {self.ds!r}, "
                                 f"{self.ds_max!r}")
        check_int("max_points", self.max_points, 1)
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


def _closeness(o: PeriodicOrbit, k: int, g: float) -> float:
    """How far the orbit is from test function k's zero: the nearest multiplier's distance from
    +1 (fold, branch point) or -1 (period doubling), else |g|."""
    if k < 2:
        return float(np.min(np.abs(o.multipliers - (1.0 if k == 0 else -1.0))))
    return abs(g)


def _locate(prob: BranchProblem, ya: np.ndarray, ta: np.ndarray, sa: float, gb: float, s_b: float, k: int,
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
        near = _closeness(o, k, g) <= settings.locate_tol
        if near and abs(y[2] - lam_lo) < settings.locate_tol \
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
        if (abs(lam_hi - lam_lo) < settings.locate_tol and near) or g == 0.0 \
                or abs(hi - lo) < 1e-14:
            return best
    return best


def _locate_branch_point(prob: BranchProblem, ya: np.ndarray, yb: np.ndarray, ga: float, gb: float,
                         settings: ContinuationSettings) -> PeriodicOrbit | None:
    """Illinois iteration on λ between branch points a and b whose det(M - I) differ in sign.

    Each iterate is solved at fixed λ by Newton in x (:func:`shoot`) from the secant between the
    bracket's two orbits: the branch runs on in λ there, and the secant's error, quadratic in the
    bracket's width, stays inside the shrinking region where Newton keeps to this branch (a
    corrector along the arclength is singular at the point itself)."""
    lo, hi = (ya, ga), (yb, gb)
    best = None
    side = 0
    for _ in range(60):
        (y0, g0), (y1, g1) = lo, hi
        lam = y1[2] - g1 * (y1[2] - y0[2]) / (g1 - g0) if g1 != g0 else 0.5 * (y0[2] + y1[2])
        if not min(y0[2], y1[2]) < lam < max(y0[2], y1[2]):
            lam = 0.5 * (y0[2] + y1[2])
        x = y0[:2] + (lam - y0[2]) / (y1[2] - y0[2]) * (y1[:2] - y0[:2])
        try:
            o = shoot(prob.system, prob.params(lam), x, period=prob.period, settings=prob.shooting)
        except ShootingError:
            return best
        o.extra.update(value=float(lam), shooting=prob.shooting)
        best = o
        g = float(indicators(o, ())[0])
        y = np.array([o.x[0], o.x[1], lam])
        if (g > 0) == (g0 > 0):
            lo, hi = (y, g), (y1, g1 * 0.5 if side == -1 else g1)
            side = -1
        else:
            lo, hi = (y0, g0 * 0.5 if side == 1 else g0), (y, g)
            side = 1
        if g == 0.0 or (_closeness(o, 0, g) <= settings.locate_tol
                        and abs(hi[0][2] - lo[0][2]) < settings.locate_tol):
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
        default the branch's own tangent, oriented so that direction +1 increases λ.  With a
        tangent (a branch switched onto at a bifurcation point) the test functions that vanish
        at the start mark no bifurcation on the first step.
    Returns a :class:`Branch` with the located bifurcations.
    """
    index = system.param_index(param)
    lo, hi = float(min(bounds)), float(max(bounds))
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError(f"bounds must be two finite, different numbers, got {bounds!r}")
    shooting = orbit.extra.get("shooting", ShootingSettings())
    prob = BranchProblem(system, orbit.params.copy(), index, orbit.period, shooting, settings.fd_step)
    sw = tuple(sorted(system.switching))
    y0 = np.array([orbit.x[0], orbit.x[1], orbit.params[index]])
    G, A, f = prob.evaluate(y0)
    t0 = null_vector(A) if tangent is None else np.asarray(tangent, float)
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
        if tangent is not None:
            g[np.abs(g) <= 10 * settings.locate_tol] = np.nan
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
                kind, detail = _kind_of(int(k), sw)
                b = None
                if k == 0 and tau[2] * tn[2] > 0:  # a multiplier through +1, the branch runs on in λ
                    kind = "branch point"
                    b = _locate_branch_point(prob, y, yn, g[0], gn[0], settings)
                else:
                    b = _locate_direct(system, param, o if abs(g[k]) < abs(gn[k]) else on, (y[2], yn[2]), int(k),
                                       sw, settings)
                if b is None:
                    b = _locate(prob, y, tau, g[k], gn[k], ds, int(k), settings, sw)
                if b is not None:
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


__all__ = ["Bifurcation", "Branch", "ContinuationSettings", "ShootingError", "continue_orbit", "find_orbit",
           "indicators"]
