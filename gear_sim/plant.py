"""The sampled gear pair plant (SPEC §3 sampling semantics), no ROS.

At sample k the plant is measured, y_k = u(t_k); the control v_k is then held
constant over [t_k, t_k + h) while the plant integrates that interval with
``substeps`` fixed RK4 steps.  The offline closed loop and the plant node both
drive this class, so they compute the same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gear_sim.model import gear_disturbance, gear_rk4_held, param_tuple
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
    """

    def __init__(self, params: GearParams | None = None, h: float = 0.01, substeps: int = 10,
                 x0: Sequence[float] = (1.2, 0.0), t0: float = 0.0) -> None:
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
        self._p = param_tuple(self.params)

    def set_params(self, params: GearParams) -> None:
        """Change the gear parameters; takes effect from the next :meth:`step`."""
        self.params = params
        self._p = param_tuple(params)

    def measure(self) -> float:
        """The measured displacement y_k = u(t_k) (noise-free)."""
        return self.x1

    def disturbance(self) -> float:
        """The lumped disturbance x3 at the current time and state."""
        return float(gear_disturbance(self.x1, self.t, self._p))

    def truth(self) -> PlantTruth:
        return PlantTruth(self.t, self.x1, self.x2, self.disturbance(), self.v_applied)

    @property
    def state(self) -> np.ndarray:
        return np.array([self.x1, self.x2])

    def step(self, v: float = 0.0) -> None:
        """Hold v over [t_k, t_k + h) and integrate; afterwards t = t_{k+1}."""
        v = float(v)
        self.v_applied = v
        self.x1, self.x2, _ = gear_rk4_held(self.x1, self.x2, self.t, self.h, self.substeps, v, self._p)
        self.k += 1
        self.t = self.t0 + self.k * self.h  # no accumulated round-off

    def run_open_loop(self, n_samples: int) -> np.ndarray:
        """Advance n_samples with v = 0; returns the truth rows (t, x1, x2, x3, v), shape (n+1, 5)."""
        rows = np.empty((n_samples + 1, 5))
        for i in range(n_samples + 1):
            tr = self.truth()
            rows[i] = (tr.t, tr.x1, tr.x2, tr.x3, 0.0)
            if i < n_samples:
                self.step(0.0)
        return rows
