"""Bifurcation points of periodic orbits located directly by Newton's method, and their curves
over a second parameter.

A point of kind

* ``fold``: G(x, λ) = P^n(x; λ) - x = 0 and det(M - I) = 0 (a multiplier +1);
* ``period doubling``: G = 0 and det(M + I) = 0 (a multiplier -1);
* ``grazing``: G = 0 and min x1 - s = 0 (``side='min'``) or max x1 - s = 0 (``'max'``), s a
  switching value;

is a regular solution of three equations in (x1, x2, λ).  :func:`locate_point` solves them
by Newton's method: M from the variational equation, the λ column and the gradient of the
third equation by central differences of the compiled flow.  So from an orbit near the
point Newton converges quadratically (a fold 0.01 away in 5 iterations).

:func:`point_curve` follows such a point over a second parameter μ (natural continuation:
each μ starts from the point at the previous one, predicted linearly); the curves of
folds bound the coexistence region in the (λ, μ) plane.  A curve that turns back in μ (a
cusp) ends there, with the reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.analysis.arclength import BranchProblem
from gear_sim.analysis.shooting import PeriodicOrbit, ShootingError, ShootingSettings, flow
from gear_sim.params import ParameterError

POINT_KINDS = ("fold", "period doubling", "grazing")
#: residual tolerance (max-norm) of Newton's method on the orbit's equations
NEWTON_TOL = 1e-10
#: relative step of the central differences in the parameter
FD_STEP = 1e-6


@dataclass
class Point:
    """A located point: its kind, parameter value, the orbit there, Newton iterations, residual."""

    kind: str
    value: float
    orbit: PeriodicOrbit
    iterations: int
    residual: float


def _residual(prob: BranchProblem, y: np.ndarray, kind: str, side: str, s: float) -> tuple[np.ndarray, Any]:
    f = flow(prob.system, prob.params(float(y[2])), y[:2], prob.period, prob.shooting)
    M = f.monodromy
    if kind == "fold":
        g = (M[0, 0] - 1.0) * (M[1, 1] - 1.0) - M[0, 1] * M[1, 0]
    elif kind == "period doubling":
        g = (M[0, 0] + 1.0) * (M[1, 1] + 1.0) - M[0, 1] * M[1, 0]
    else:
        g = (f.x1_min if side == "min" else f.x1_max) - s
    return np.array([f.x[0] - y[0], f.x[1] - y[1], g]), f


def locate_point(system: Any, param: str, orbit: PeriodicOrbit, kind: str = "fold", *, side: str = "min",
                 switching: float | None = None, tol: float = NEWTON_TOL, max_iter: int = 20, fd_step: float = FD_STEP,
                 max_step: float = 0.05) -> Point:
    """The point of ``kind`` nearest ``orbit`` on its branch in parameter ``param``.

    side, switching : for grazing, which extreme of x1 touches which value (default: the
        system's switching value nearest that extreme).
    tol : stop when every residual is below it and the last step (max-norm) below ``100 * tol``.
    max_step : the largest Newton step taken (max-norm); longer ones are scaled down.
    Raises :class:`ShootingError` naming the last residual and step if Newton does not converge.
    """
    index = system.param_index(param)
    if kind not in POINT_KINDS:
        raise ParameterError(f"kind must be one of {POINT_KINDS}, got {kind!r}")
    if side not in ("min", "max"):
        raise ParameterError(f"side must be 'min' or 'max', got {side!r}")
    s = 0.0
    if kind == "grazing":
        if switching is None:
            if not system.switching:
                raise ParameterError(f"{system.name} has no switching values to graze")
            extreme = orbit.x1_min if side == "min" else orbit.x1_max
            switching = min(system.switching, key=lambda v: abs(v - extreme))
        s = float(switching)
    prob = BranchProblem(system, orbit.params.copy(), index, orbit.period,
                         orbit.extra.get("shooting", ShootingSettings()), fd_step)
    y = np.array([orbit.x[0], orbit.x[1], orbit.params[index]])
    step = float("nan")
    res = float("nan")
    for it in range(max_iter + 1):
        F, f = _residual(prob, y, kind, side, s)
        res = float(np.max(np.abs(F)))
        if not np.isfinite(res):
            break
        if res <= tol and it > 0 and step <= 100 * tol:
            return Point(kind, float(y[2]), prob.orbit(y, f, it, res), it, res)
        if it == max_iter:
            break
        J = np.empty((3, 3))
        for k in range(3):
            h = fd_step * (1.0 + abs(y[k]))
            e = np.zeros(3)
            e[k] = h
            J[:, k] = (_residual(prob, y + e, kind, side, s)[0] - _residual(prob, y - e, kind, side, s)[0]) / (2 * h)
        J[:2, :2] = f.monodromy - np.eye(2)  # the exact monodromy for the state columns of G
        try:
            dy = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            break
        step = float(np.max(np.abs(dy)))
        if step > max_step:
            dy *= max_step / step
        y = y + dy
    ps = ", ".join(f"{n}={v:.6g}" for n, v in zip(system.param_names, prob.base) if n != param)
    raise ShootingError(f"{system.name} {kind} in {param} near {param} = {y[2]:.8g} ({ps}), x = ({y[0]:.6g}, "
                        f"{y[1]:.6g}): Newton did not converge in {it} iterations: last residual {res:.3g}, "
                        f"last step {step:.3g} (tol {tol:g})", params=prob.base, x=y[:2], residual=res, step=step,
                        iterations=it)


def locate_fold(system: Any, param: str, orbit: PeriodicOrbit, **kw: Any) -> Point:
    """:func:`locate_point` for a fold."""
    return locate_point(system, param, orbit, "fold", **kw)


@dataclass
class PointCurve:
    """A point of ``kind`` followed over ``other``: values of ``other`` (m,), of ``param`` (m,),
    the points, and why it stopped (empty if it reached the last value)."""

    kind: str
    param: str
    other: str
    other_values: np.ndarray
    values: np.ndarray
    points: list[Point] = field(default_factory=list)
    stop: str = ""
    label: str = ""   # which point it starts from (set by the caller)
    detail: str = ""  # e.g. 'min x1 = 1' for grazing


def point_curve(system: Any, param: str, other: str, other_values: Sequence[float], start: Point, *,
                side: str = "min", switching: float | None = None, tol: float = NEWTON_TOL,
                progress: Callable[[str], None] | None = None) -> PointCurve:
    """Follow the located ``start`` (at ``other`` = other_values[0]) over ``other_values``."""
    if other not in system.param_names or other == param:
        raise ParameterError(f"other must be a parameter of {system.name} other than {param!r}, got {other!r}")
    mus = np.asarray(other_values, dtype=float)
    if mus.ndim != 1 or mus.size < 2 or not np.all(np.isfinite(mus)):
        raise ParameterError(f"other_values must be at least two finite numbers, got shape {mus.shape}")
    jo, jp = system.param_names.index(other), system.param_names.index(param)
    if abs(start.orbit.params[jo] - mus[0]) > 1e-12 * (1 + abs(mus[0])):
        raise ParameterError(f"start must lie at {other} = other_values[0] = {mus[0]:g}, "
                             f"it is at {start.orbit.params[jo]:g}")
    if switching is None and start.kind == "grazing":
        switching = min(system.switching, key=lambda v: abs(v - (start.orbit.x1_min if side == "min"
                                                                  else start.orbit.x1_max)))
    pts = [start]
    stop = ""
    for i in range(1, len(mus)):
        a = pts[-1].orbit
        y = np.array([a.x[0], a.x[1], a.params[jp]])
        if len(pts) > 1:  # linear predictor from the last two points
            b = pts[-2].orbit
            r = (mus[i] - mus[i - 1]) / (mus[i - 1] - mus[i - 2])
            y = y + r * (y - np.array([b.x[0], b.x[1], b.params[jp]]))
        p = a.params.copy()
        p[jo], p[jp] = mus[i], y[2]
        seed = PeriodicOrbit(a.system, p, y[:2], a.period, a.monodromy, a.multipliers, a.x1_min, a.x1_max, a.x1_rms,
                             a.regime, 0, np.nan, extra=dict(shooting=a.extra.get("shooting", ShootingSettings())))
        try:
            pts.append(locate_point(system, param, seed, start.kind, side=side, switching=switching, tol=tol))
        except ShootingError as exc:
            stop = f"stopped at {other} = {mus[i]:g}: {exc}"
            break
        if progress and i % 20 == 0:
            progress(f"{start.kind} curve: {other} = {mus[i]:.6g}, {param} = {pts[-1].value:.8g}")
    n = len(pts)
    return PointCurve(start.kind, param, other, mus[:n], np.array([q.value for q in pts]), pts, stop)
