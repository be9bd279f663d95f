"""Classification of a steady motion: period-n, quasi-periodic, chaotic."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numba as nb
import numpy as np

#: kinds of motion
PERIODIC = "periodic"
QUASI_PERIODIC = "quasi-periodic"
CHAOTIC = "chaotic"
UNRESOLVED = "unresolved"   # not periodic up to max_period, but λ1 < 0: still converging
APERIODIC = "aperiodic"     # not periodic, no exponent to tell chaos from quasi-periodicity


@dataclass(frozen=True)
class MotionClass:
    """kind (see module constants), period n (0 unless periodic), regime label (system-specific)."""

    kind: str
    period: int = 0
    regime: str = ""
    max_exponent: float = float("nan")

    @property
    def label(self) -> str:
        base = f"period-{self.period}" if self.kind == PERIODIC else self.kind
        return f"{base}, {self.regime}" if self.regime else base

    def same_motion(self, other: "MotionClass") -> bool:
        return (self.kind, self.period, self.regime) == (other.kind, other.period, other.regime)


def detect_period(points: np.ndarray, max_period: int = 32, rtol: float = 1e-4, atol: float = 1e-6) -> int:
    """Smallest n <= max_period with x_{k+n} = x_k for every recorded section point, else 0.

    points : section points, shape (m, 2); tolerance ``atol + rtol * scale`` with
    scale the size of the set of points (and of its location).
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    m = pts.shape[0]
    if m < 2:
        return 0
    if pts.ndim == 2 and pts.shape[1] == 2:
        n = _first_period(pts, int(max_period), float(rtol), float(atol))
        if n >= 0:
            return int(n)
    # not finite (or not planar): numpy's rules for NaN and inf
    scale = float(np.max(np.ptp(pts, axis=0))) + float(np.max(np.abs(pts)))
    tol = atol + rtol * max(scale, 1.0)
    for n in range(1, min(max_period, m // 2) + 1):
        if np.max(np.abs(pts[n:] - pts[:-n])) <= tol:
            return n
    return 0


@nb.njit(cache=True)
def _first_period(pts, max_period, rtol, atol):
    """:func:`detect_period` of finite points (m, 2), compiled (a map classifies thousands of cells):
    the same tolerance and tests, in the same floating-point operations; -1 if a value is not finite."""
    m = pts.shape[0]
    lo0 = hi0 = pts[0, 0]
    lo1 = hi1 = pts[0, 1]
    big = 0.0
    for k in range(m):
        a = pts[k, 0]
        b = pts[k, 1]
        if not (math.isfinite(a) and math.isfinite(b)):
            return -1
        lo0 = min(lo0, a); hi0 = max(hi0, a); lo1 = min(lo1, b); hi1 = max(hi1, b)
        big = max(big, abs(a), abs(b))
    scale = max(hi0 - lo0, hi1 - lo1) + big
    tol = atol + rtol * max(scale, 1.0)
    for n in range(1, min(max_period, m // 2) + 1):
        ok = True
        for k in range(n, m):
            if not (abs(pts[k, 0] - pts[k - n, 0]) <= tol and abs(pts[k, 1] - pts[k - n, 1]) <= tol):
                ok = False
                break
        if ok:
            return n
    return 0


def classify_motion(points: np.ndarray, exponents: Sequence[float] | None = None,
                    extremes: Sequence[float] | None = None,
                    regime: Callable[[Sequence[float]], str] | None = None, *,
                    max_period: int = 32, lyap_tol: float = 5e-3, rtol: float = 1e-4) -> MotionClass:
    """Classify from section points (m, 2), optional exponents (λ1, λ2) and extremes.

    periodic if the section repeats with some n <= max_period; otherwise chaotic if
    λ1 > lyap_tol, quasi-periodic if |λ1| <= lyap_tol, unresolved if λ1 < -lyap_tol
    (a slowly converging orbit), aperiodic if there is no exponent.
    """
    n = detect_period(points, max_period=max_period, rtol=rtol)
    lam = float(exponents[0]) if exponents is not None else float("nan")
    reg = regime(extremes) if (regime is not None and extremes is not None) else ""
    if n:
        return MotionClass(PERIODIC, n, reg, lam)
    if exponents is None:
        return MotionClass(APERIODIC, 0, reg, lam)
    if lam > lyap_tol:
        return MotionClass(CHAOTIC, 0, reg, lam)
    if lam >= -lyap_tol:
        return MotionClass(QUASI_PERIODIC, 0, reg, lam)
    return MotionClass(UNRESOLVED, 0, reg, lam)


def classify_diagram(diagram: Any, regime: Callable[[Sequence[float]], str] | None = None,
                     **kwargs: Any) -> list[MotionClass]:
    """Classify every parameter value of an :class:`~gear_sim.analysis.orbit.OrbitDiagram`."""
    exps = diagram.exponents
    return [classify_motion(diagram.points[i], None if exps is None else exps[i], diagram.extremes[i],
                            regime, **kwargs) for i in range(len(diagram.values))]
