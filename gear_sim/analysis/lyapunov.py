"""Lyapunov exponents of periodically forced planar systems from the tangent
dynamics (variational equation integrated with the same RK4 steps), with
Gram-Schmidt renormalisation once per forcing period."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.orbit import OrbitDiagram, SweepSettings, orbit_diagram, sweep_params
from gear_sim.execution import Backend


@dataclass(frozen=True)
class LyapunovSpectrum:
    """Both exponents (λ1 >= λ2, per unit dimensionless time) and their expected sum.

    expected_sum is the time-average of the Jacobian's trace when the system
    knows it (-2ξ for the gear pair), else NaN; ``sum_error`` is the built-in check.
    """

    exponents: np.ndarray
    expected_sum: float
    n_periods: int

    @property
    def max(self) -> float:
        return float(self.exponents[0])

    @property
    def sum(self) -> float:
        return float(self.exponents.sum())

    @property
    def sum_error(self) -> float:
        return abs(self.sum - self.expected_sum)


def lyapunov_spectrum(system: Any, params: Mapping[str, float] | Any = None, *,
                      x0: Sequence[float] | None = None, steps_per_period: int = 400,
                      n_transient: int = 300, n_periods: int = 500) -> LyapunovSpectrum:
    """The two Lyapunov exponents of the steady motion at one parameter set."""
    p = system.param_vector(params)
    settings = SweepSettings(steps_per_period, n_transient, 1, n_periods)
    _, _, exps = sweep_params(system, p[None, :], x0=x0, settings=settings, workers=1)
    expected = float(system.jacobian_trace(p)) if system.jacobian_trace is not None else float("nan")
    return LyapunovSpectrum(exponents=exps[0], expected_sum=expected, n_periods=n_periods)


def max_lyapunov(system: Any, params: Mapping[str, float] | Any = None, **kwargs: Any) -> float:
    """Maximal Lyapunov exponent λ1 (see :func:`lyapunov_spectrum` for the keywords)."""
    return lyapunov_spectrum(system, params, **kwargs).max


def lyapunov_sweep(system: Any, param_name: str, values: Sequence[float], *,
                   base: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None,
                   steps_per_period: int = 400, n_transient: int = 300, n_periods: int = 300,
                   n_record: int = 100, workers: int | None = None, backend: Backend | None = None,
                   progress: Callable[[int], None] | None = None) -> OrbitDiagram:
    """Exponents over a parameter sweep (with the section points, for classification)."""
    return orbit_diagram(system, param_name, values, base=base, x0=x0, steps_per_period=steps_per_period,
                         n_transient=n_transient, n_record=min(n_record, n_periods), lyapunov=True,
                         n_lyap=n_periods, workers=workers, backend=backend, progress=progress)
