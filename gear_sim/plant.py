"""The sampled gear pair plant (the sampling of docs/model.md, section 4), no ROS.

At sample k the plant is measured, y_k = u(t_k); the control v_k is then held
constant over [t_k, t_k + h) while the plant integrates that interval with
``substeps`` fixed RK4 steps (:func:`gear_sim.plain.held_step`, from the one tableau in
:mod:`gear_sim.integrate`, compiled by :func:`gear_sim.kernels.plant_step`).  The plant carries the
excitation's phase (cos ωt, sin ωt) from node to node by angle addition and re-anchors it exactly
every :data:`gear_sim.plain.PHASE_ANCHOR_SAMPLES` samples and when ω changes (see :mod:`gear_sim.plain`).
Before ``control_enable_time`` (the actuator interlock) the plant applies
v = 0 whatever it is given; otherwise |v| is clamped to ``actuator_limit``.
The offline closed loop and the plant node both drive this class, so they
compute the same numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from gear_sim import plain
from gear_sim.params import GearParams, ParameterError, check_finite
from gear_sim.plain import INITIAL_STATE
from gear_sim.spec import INF, ParamSpec, by_name, coerce, defaults


@dataclass(frozen=True)
class PlantTruth:
    """Ground truth at one sample: time t, x1 = u, x2 = u', x3 = lumped disturbance, applied v."""

    t: float
    x1: float
    x2: float
    x3: float
    v: float


#: the sampled plant's settings (the plant node declares them as ROS parameters, docs/ros.md)
PLANT_SETTINGS: tuple[ParamSpec, ...] = (
    ParamSpec("h", float, 0.01, 0.0, 1.0, min_inclusive=False, read_only=True,
              description="sample time (dimensionless time units); must equal the controller's h"),
    ParamSpec("substeps", int, 10, 1, 10000, read_only=True, description="RK4 steps per sample"),
    *INITIAL_STATE,
    ParamSpec("noise_std", float, 0.0, 0.0, None,
              description="standard deviation of the Gaussian noise added to the measured displacement (units of u)"),
    ParamSpec("noise_seed", int, 0, 0, 2 ** 31 - 1, read_only=True,
              description="seed of the measurement noise (numpy default_rng); same seed, same noise"),
    ParamSpec("actuator_limit", float, INF, 0.0, None, min_inclusive=False,
              description="|v| is clamped to this before it is applied (inf: no limit); clamps are counted"),
    ParamSpec("control_enable_time", float, 0.0, 0.0, None,
              description="actuator interlock: before this simulation time the plant applies v = 0 whatever "
                          "arrives (0: apply whatever arrives); the controller's observer cannot see this gate"),
)

_SPECS = by_name(PLANT_SETTINGS)
#: name -> default of :data:`PLANT_SETTINGS`
PLANT_DEFAULTS = defaults(PLANT_SETTINGS)
_D = PLANT_DEFAULTS


def _check(name: str, value: Any) -> Any:
    return coerce(_SPECS[name], value, ros=False, error=ParameterError)


class GearPlant:
    """Gear pair advanced one control sample at a time.

    The settings and their defaults are :data:`PLANT_SETTINGS` (x0 = (initial_u, initial_du)).

    Parameters
    ----------
    params : the dimensionless gear parameters.
    h : control sample time (dimensionless), in (0, 1].
    substeps : RK4 steps per sample, >= 1.
    x0 : initial state (u, u').
    t0 : initial time.
    noise_std : standard deviation of the additive Gaussian measurement noise, >= 0.
    noise_seed : seed of that noise; sample k's noise is the k-th draw of
        ``numpy.random.default_rng(noise_seed).standard_normal()`` times noise_std.
    actuator_limit : |v| is clamped to this before it is applied (inf: no limit), > 0.
    control_enable_time : actuator interlock: while t_k < control_enable_time the plant
        applies v = 0 whatever it is given (counted in ``interlocked_count`` when v != 0).
    compiled : True: step with the compiled kernel (numba, :mod:`gear_sim.kernels`); False: with the
        same arithmetic in plain Python (:func:`gear_sim.plain.held_step`, bit for bit the same
        states), so that a process stepping one sample at a time never loads numba.
    """

    def __init__(self, params: GearParams | None = None, h: float = _D["h"], substeps: int = _D["substeps"],
                 x0: Sequence[float] = (_D["initial_u"], _D["initial_du"]), t0: float = 0.0,
                 noise_std: float = _D["noise_std"], noise_seed: int = _D["noise_seed"],
                 actuator_limit: float = _D["actuator_limit"],
                 control_enable_time: float = _D["control_enable_time"], *, compiled: bool = True) -> None:
        self.params = params if params is not None else GearParams()
        self.h = _check("h", h)
        self.substeps = _check("substeps", substeps)
        if len(x0) != 2:
            raise ParameterError(f"x0 must have 2 entries (u, u'), got {len(x0)}")
        self.x1 = check_finite("x0[0]", x0[0])
        self.x2 = check_finite("x0[1]", x0[1])
        self.t0 = check_finite("t0", t0)
        self.t = self.t0
        self.k = 0
        self.v_applied = 0.0
        self.compiled = bool(compiled)
        if self.compiled:
            from gear_sim.kernels import plant_step

            self._held_step = plant_step()
        else:
            self._held_step = plain.held_step
        self._set_phase(self.params)
        self.noise_std = _check("noise_std", noise_std)
        self.noise_seed = _check("noise_seed", noise_seed)
        self._rng = np.random.default_rng(self.noise_seed)
        self._noise_k = -1
        self._noise = 0.0
        self.actuator_limit = _check("actuator_limit", actuator_limit)
        self.control_enable_time = _check("control_enable_time", control_enable_time)
        self.clamped_count = 0
        self.interlocked_count = 0
        # (k, step parameters, v applied, integrated state) of :meth:`prepare`: what held_step was given
        self._prepared: Optional[tuple] = None
        self.prepared_steps = 0  # steps that took the result of :meth:`prepare`

    @classmethod
    def from_settings(cls, params: GearParams, settings: Mapping[str, Any], *, compiled: bool = True) -> "GearPlant":
        """A plant from a mapping holding every :data:`PLANT_SETTINGS` name (other keys are ignored)."""
        s = settings
        return cls(params, h=s["h"], substeps=s["substeps"], x0=(s["initial_u"], s["initial_du"]),
                   noise_std=s["noise_std"], noise_seed=s["noise_seed"], actuator_limit=s["actuator_limit"],
                   control_enable_time=s["control_enable_time"], compiled=compiled)

    def _set_phase(self, params: GearParams) -> None:
        """Take ``params`` (the step's tuple of floats) and re-anchor the excitation phase at t."""
        self._p = tuple(float(x) for x in params.as_array())
        w = self._p[4]
        self._rot = plain.phase_rotation(w, self.h, self.substeps)
        self._pc, self._ps = plain.phase_anchor(w, self.t)

    def set_actuator_limit(self, limit: float) -> None:
        self.actuator_limit = _check("actuator_limit", limit)

    def set_control_enable_time(self, t: float) -> None:
        """Move the interlock; takes effect from the next :meth:`step`."""
        self.control_enable_time = _check("control_enable_time", t)

    def set_params(self, params: GearParams) -> None:
        """Change the gear parameters; takes effect from the next :meth:`step`."""
        self.params = params
        self._set_phase(params)

    def measure(self) -> float:
        """The measured displacement y_k = u(t_k) + noise_k (the same value if asked twice in a sample)."""
        if self.noise_std == 0.0:
            return self.x1
        if self._noise_k != self.k:
            self._noise = self.noise_std * float(self._rng.standard_normal())
            self._noise_k = self.k
        return self.x1 + self._noise

    def interlocked(self) -> bool:
        """True while the actuator interlock holds v at 0 (t_k < control_enable_time, round-off tolerant)."""
        return self.t < self.control_enable_time - 1e-9 * self.h

    def actuation(self, v: float) -> float:
        """The value the actuator applies for the command v at this sample: 0 under the interlock,
        else v clamped to ±actuator_limit.  Counts nothing (:meth:`step` does)."""
        return self._actuate(v, False)

    def _actuate(self, v: float, count: bool) -> float:
        if self.interlocked():
            if count and v != 0.0:
                self.interlocked_count += 1
            return 0.0
        lim = self.actuator_limit
        if v > lim:
            self.clamped_count += count
            return lim
        if v < -lim:
            self.clamped_count += count
            return -lim
        return v

    def disturbance(self) -> float:
        """The lumped disturbance x3 at the current time and state."""
        return plain.disturbance_cos(self.x1, self._pc, self._p)

    def truth(self) -> PlantTruth:
        return PlantTruth(self.t, self.x1, self.x2, self.disturbance(), self.v_applied)

    @property
    def phase(self) -> tuple[float, float]:
        """The excitation phase (cos ωt, sin ωt) the plant carries at the current time t_k."""
        return self._pc, self._ps

    @property
    def state(self) -> np.ndarray:
        return np.array([self.x1, self.x2])

    def prepare(self, v: float) -> None:
        """Integrate sample k under the command v ahead of time, changing nothing: :meth:`step` at the
        same sample takes this result where the integration's inputs are the same (the gear parameters,
        and the v applied after the interlock and the clamp, to the bit) instead of integrating again.

        A real-time plant prepares when the answer to y_k arrives, before the tick that applies it, so
        that at the tick y_{k+1} goes out without waiting for the integration.
        """
        a = self._actuate(float(v), False)
        self._prepared = (self.k, self._p, a, self._held_step(self._p, self.x1, self.x2, self._pc, self._ps,
                                                              *self._rot, self.h, self.substeps, a))

    def step(self, v: float = 0.0) -> None:
        """Apply the interlock and the actuator clamp to v (both counted), hold the result over
        [t_k, t_k + h) (it is :attr:`v_applied`), integrate (or take what :meth:`prepare` integrated for
        this v); then t = t_{k+1}."""
        v = self._actuate(float(v), True)
        self.v_applied = v
        pre, self._prepared = self._prepared, None
        # set_params replaces the parameter tuple (and re-anchors the phase): the same object, the same step
        if (pre is not None and pre[0] == self.k and pre[1] is self._p and pre[2] == v
                and math.copysign(1.0, pre[2]) == math.copysign(1.0, v)):
            self.x1, self.x2, self._pc, self._ps = pre[3]
            self.prepared_steps += 1
        else:
            self.x1, self.x2, self._pc, self._ps = self._held_step(self._p, self.x1, self.x2, self._pc, self._ps,
                                                                   *self._rot, self.h, self.substeps, v)
        self.k += 1
        self.t = self.t0 + self.k * self.h  # no accumulated round-off
        if self.k % plain.PHASE_ANCHOR_SAMPLES == 0:
            self._pc, self._ps = plain.phase_anchor(self._p[4], self.t)
