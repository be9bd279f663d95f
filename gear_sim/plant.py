"""The sampled gear pair plant (SPEC §3 sampling semantics), no ROS.

At sample k the plant is measured, y_k = u(t_k); the control v_k is then held
constant over [t_k, t_k + h) while the plant integrates that interval with
``substeps`` fixed RK4 steps (the generated held-input step of
:mod:`gear_sim.kernels`, from the one tableau in :mod:`gear_sim.integrate`).
The offline closed loop and the plant node both drive this class, so they
compute the same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR, gear_disturbance, param_tuple
from gear_sim.params import GearParams, ParameterError, check_finite, check_range


@dataclass(frozen=True)
class PlantTruth:
    """Ground truth at one sample: time t, x1 = u, x2 = u', x3 = lumped disturbance, applied v."""

    t: float
    x1: float
    x2: float
    x3: float
    v: float


class GearPlant:
    """Gear pair advanced one control sample at a time.

    Parameters
    ----------
    params : the dimensionless gear parameters.
    h : control sample time (dimensionless), > 0.
    substeps : RK4 steps per sample, >= 1.
    x0 : initial state (u, u').
    t0 : initial time.
    noise_std : standard deviation of the additive Gaussian measurement noise, >= 0.
    noise_seed : seed of that noise; sample k's noise is the k-th draw of
        ``numpy.random.default_rng(noise_seed).standard_normal()`` times noise_std.
    actuator_limit : |v| is clamped to this before it is applied (inf: no limit), > 0.
    """

    def __init__(self, params: GearParams | None = None, h: float = 0.01, substeps: int = 10,
                 x0: Sequence[float] = (1.2, 0.0), t0: float = 0.0, noise_std: float = 0.0,
                 noise_seed: int = 0, actuator_limit: float = float("inf")) -> None:
        self.params = params if params is not None else GearParams()
        self.h = check_range("h", h, 0.0, low_open=True)
        if int(substeps) != substeps or substeps < 1:
            raise ParameterError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        if len(x0) != 2:
            raise ParameterError(f"x0 must have 2 entries (u, u'), got {len(x0)}")
        self.x1 = check_finite("x0[0]", x0[0])
        self.x2 = check_finite("x0[1]", x0[1])
        self.t0 = check_finite("t0", t0)
        self.t = self.t0
        self.k = 0
        self.v_applied = 0.0
        self._held_step = kernels_for(GEAR_PAIR).rk4_held
        self._p = param_tuple(self.params)
        self._p_row = self.params.as_array()
        self.noise_std = check_range("noise_std", noise_std, 0.0)
        self.noise_seed = int(noise_seed)
        self._rng = np.random.default_rng(self.noise_seed)
        self._noise_k = -1
        self._noise = 0.0
        self.actuator_limit = self._check_limit(actuator_limit)
        self.clamped_count = 0

    @staticmethod
    def _check_limit(limit: float) -> float:
        try:
            lim = float(limit)
        except (TypeError, ValueError):
            raise ParameterError(f"actuator_limit must be a number > 0 (inf for none), got {limit!r}") from None
        if not lim > 0:
            raise ParameterError(f"actuator_limit must be > 0 (inf for none), got {lim:g}")
        return lim

    def set_actuator_limit(self, limit: float) -> None:
        self.actuator_limit = self._check_limit(limit)

    def set_params(self, params: GearParams) -> None:
        """Change the gear parameters; takes effect from the next :meth:`step`."""
        self.params = params
        self._p = param_tuple(params)
        self._p_row = params.as_array()

    def measure(self) -> float:
        """The measured displacement y_k = u(t_k) + noise_k (the same value if asked twice in a sample)."""
        if self.noise_std == 0.0:
            return self.x1
        if self._noise_k != self.k:
            self._noise = self.noise_std * float(self._rng.standard_normal())
            self._noise_k = self.k
        return self.x1 + self._noise

    def clamp(self, v: float) -> float:
        """v clamped to the actuator limit (counted in ``clamped_count`` when it bites)."""
        if v > self.actuator_limit:
            self.clamped_count += 1
            return self.actuator_limit
        if v < -self.actuator_limit:
            self.clamped_count += 1
            return -self.actuator_limit
        return v

    def disturbance(self) -> float:
        """The lumped disturbance x3 at the current time and state."""
        return float(gear_disturbance(self.x1, self.t, self._p))

    def truth(self) -> PlantTruth:
        return PlantTruth(self.t, self.x1, self.x2, self.disturbance(), self.v_applied)

    @property
    def state(self) -> np.ndarray:
        return np.array([self.x1, self.x2])

    def step(self, v: float = 0.0) -> None:
        """Clamp v to the actuator limit, hold it over [t_k, t_k + h), integrate; then t = t_{k+1}."""
        v = self.clamp(float(v))
        self.v_applied = v
        self.x1, self.x2 = self._held_step(self._p_row, self.x1, self.x2, self.t, self.h, self.substeps, v)
        self.k += 1
        self.t = self.t0 + self.k * self.h  # no accumulated round-off
