"""The equations of a branch of periodic orbits and the pseudo-arclength corrector.

The unknowns are y = (x1, x2, λ): the orbit's section point and one parameter; the
branch is the curve G(x, λ) = P^n(x; λ) - x = 0.  Its 2 x 3 Jacobian is [M - I | G_λ]:
M the monodromy matrix from the variational equation, G_λ by central differences of the
compiled flow.  A step from y_prev along the unit tangent τ corrects the prediction by
Newton's method on G = 0 together with τ·(y - y_prev) = Δs.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from gear_sim.analysis.shooting import PeriodicOrbit, ShootingSettings, flow, orbit_from_flow


def null_vector(A: np.ndarray) -> np.ndarray:
    """The unit null vector of a 2 x 3 matrix: the cross product of its rows."""
    t = np.cross(A[0], A[1])
    return t / math.sqrt(t @ t)


class BranchProblem:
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
                t = null_vector(A)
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
