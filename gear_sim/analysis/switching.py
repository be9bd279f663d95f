"""Branch switching: the branches born at a located period doubling or branch point.

Both start from the located orbit along the eigenvector e of the critical multiplier,
at constant parameter to first order (the tangent (e, 0) in (x1, x2, λ)), and are then
followed by :func:`~gear_sim.analysis.orbits.continue_orbit`:

* at a period doubling (a multiplier -1 of P^n) the period-2n orbit is a pitchfork of
  P^2n; its two halves are the same orbit shifted by n periods, so one direction is followed;
* at a symmetry-breaking pitchfork (a branch point: a multiplier +1 of P^n where the branch
  runs on in λ) the two directions ±e are two different orbits.  For the symmetric double
  well x'' + δx' + αx + βx³ = γ cos ωt (α < 0 < β), invariant under x(t) -> -x(t + T/2),
  they are the two asymmetric orbits, images of each other under that symmetry.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.analysis.orbits import Bifurcation, Branch, ContinuationSettings, continue_orbit
from gear_sim.analysis.shooting import ShootingSettings
from gear_sim.params import ParameterError


def _critical_tangent(bif: Bifurcation, multiplier: float) -> np.ndarray:
    """(e1, e2, 0): e the real eigenvector of the monodromy for the eigenvalue nearest ``multiplier``."""
    w, v = np.linalg.eig(bif.orbit.monodromy)
    e = np.real(v[:, int(np.argmin(np.abs(w - multiplier)))])
    return np.array([e[0], e[1], 0.0]) / np.linalg.norm(e)


def switch_period_doubling(system: Any, param: str, bif: Bifurcation, bounds: tuple[float, float], *,
                           settings: ContinuationSettings = ContinuationSettings(),
                           progress: Callable[[str], None] | None = None) -> Branch:
    """The period-2n branch born at a located period doubling, followed from there."""
    if bif.kind != "period doubling":
        raise ParameterError(f"bif must be a period doubling, got {bif.kind!r}")
    o = bif.orbit
    shooting = o.extra.get("shooting", ShootingSettings())
    seed = replace(o, period=2 * o.period, extra=dict(o.extra, shooting=shooting))
    seed.params = o.params.copy()
    seed.params[system.param_names.index(param)] = bif.value
    return continue_orbit(system, param, seed, bounds, settings=settings, directions=(1,),
                          tangent=_critical_tangent(bif, -1.0), progress=progress)


def switch_branch_point(system: Any, param: str, bif: Bifurcation, bounds: tuple[float, float], *,
                        settings: ContinuationSettings = ContinuationSettings(), directions: Sequence[int] = (1, -1),
                        progress: Callable[[str], None] | None = None) -> list[Branch]:
    """The branches born at a located branch point, one per direction (+1: along e, -1: along -e).

    Each :class:`~gear_sim.analysis.orbits.Branch` starts (row 0) at the branch point and is
    followed until it leaves ``bounds``.
    """
    if bif.kind != "branch point":
        raise ParameterError(f"bif must be a branch point, got {bif.kind!r}")
    if any(d not in (1, -1) for d in directions):
        raise ParameterError(f"directions must be +1 or -1, got {list(directions)}")
    tangent = _critical_tangent(bif, 1.0)
    return [continue_orbit(system, param, bif.orbit, bounds, settings=settings, directions=(1,),
                           tangent=d * tangent, progress=progress) for d in directions]


__all__ = ["switch_branch_point", "switch_period_doubling"]
