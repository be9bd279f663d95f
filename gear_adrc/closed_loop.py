"""Offline closed loop: gear plant + observer + control law with the sampling of docs/model.md (no ROS).

At every sample k = 0 .. n_samples::

    y_k = plant.measure()              # u(t_k) + seeded noise
    v_k = controller.step(y_k)         # observer update with v_{k-1}, then the law
    plant.step(v_k)                    # interlock, clamp, hold over [t_k, t_k + h), RK4   (k < n_samples)

With ``delay_samples = n > 0`` the plant receives v_{k-n} instead (zeros at
first) while the controller still believes its own v_{k-1} was applied: an
unmodelled transport delay.  The ROS lockstep loop makes exactly the same
calls in the same order, so it reproduces these arrays.
"""
from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.controller import Controller
from gear_sim.model import backlash_array
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS as _PD
from gear_sim.plant import GearPlant

INF = float("inf")

#: the plant's initial state (u, u') a run starts from by default
X0 = (_PD["initial_u"], _PD["initial_du"])
#: column order of :meth:`ClosedLoopResult.table`
COLUMNS = ("t", "y", "x1", "x2", "x3", "v", "v_cmd", "z1", "z2", "z3")


def delayed(z: np.ndarray) -> np.ndarray:
    """``z`` one row later (row k holds row k - 1, row 0 NaN): an estimate made from y_{k-1} at the
    sample t_k it refers to."""
    out = np.full_like(z, np.nan)
    out[1:] = z[:-1]
    return out


@dataclass
class ClosedLoopResult:
    """One closed-loop run, one row per sample k = 0 .. n_samples (arrays of shape (n_samples + 1,)).

    Attributes
    ----------
    t : sample times t_k = k h.
    y : measured displacement y_k (truth + noise).
    x1, x2, x3 : true u, u' and lumped disturbance at t_k.
    v : control applied to the plant over [t_k, t_k + h) (after delay, the actuator interlock and clamp).
    v_cmd : control the controller returned at sample k.
    z1, z2, z3 : the controller's estimates after its update with y_k.  Being an
        explicit-Euler prediction they refer to t_{k+1}; :meth:`estimates` aligns them.
    control_on_time : first time the control law acts (inf: never).
    meta : the run's settings (JSON-friendly).
    """

    t: np.ndarray
    y: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    v: np.ndarray
    v_cmd: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    plant_params: GearParams
    config: ControllerConfig
    control_on_time: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return len(self.t) - 1

    @property
    def h(self) -> float:
        return self.config.h

    def estimates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Estimates aligned with the truth rows: row k = the estimate of x(t_k) made from y_{k-1}.

        Row 0 is NaN (no estimate precedes the first measurement).  Shapes (n_samples + 1,).
        """
        e1, e2, e3 = (delayed(z) for z in (self.z1, self.z2, self.z3))
        return e1, e2, e3

    def extended_state(self) -> np.ndarray:
        """The true value of what z3 estimates, shape (n_samples + 1,).

        For 'han' and 'linear' that is the disturbance x3 (with a model mismatch the
        observer's z3 also absorbs 2(ξ_obs - ξ) x2 + fav - fav_obs, which then shows
        as estimation error); for 'plain' it is the whole right-hand side
        ``-2ξ x2 - f(x1) + fav + x3`` of the plant.
        """
        if self.config.observer != "plain":
            return self.x3
        p = self.plant_params
        f = backlash_array(self.x1)
        return -2.0 * p.xi * self.x2 - f + p.fav + self.x3

    def errors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Estimation errors ẑ_i(t_k) - x_i(t_k), aligned as :meth:`estimates` (row 0 NaN).

        The third is against :meth:`extended_state` (x3, or the total for 'plain').
        """
        e1, e2, e3 = self.estimates()
        return e1 - self.x1, e2 - self.x2, e3 - self.extended_state()

    def controlled(self) -> np.ndarray:
        """Boolean mask of samples where the control law is on (t_k >= control_on_time), shape (n+1,)."""
        return self.t + 1e-9 * self.h >= self.control_on_time

    def table(self) -> np.ndarray:
        """All arrays as columns in :data:`COLUMNS` order, shape (n_samples + 1, 10)."""
        return np.column_stack([getattr(self, c) for c in COLUMNS])

    def save_csv(self, path: str | Path) -> Path:
        """Write the columns of :meth:`table` with a header line; returns the path."""
        path = Path(path)
        np.savetxt(path, self.table(), delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.10g")
        return path

    def save_npz(self, path: str | Path) -> Path:
        """Arrays plus the settings (as JSON text under ``meta``)."""
        path = Path(path)
        np.savez_compressed(path, **{c: getattr(self, c) for c in COLUMNS},
                            meta=np.array(json.dumps(_json_safe(self.meta))))
        return path


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return "inf" if obj > 0 else ("-inf" if obj < 0 else "nan")
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def simulate(plant_params: GearParams, config: ControllerConfig, n_samples: int, *,
             substeps: int = _PD["substeps"], x0: Sequence[float] = X0,
             noise_std: float = _PD["noise_std"], noise_seed: int = _PD["noise_seed"],
             actuator_limit: float = _PD["actuator_limit"], control_enable_time: float = _PD["control_enable_time"],
             delay_samples: int = 0, control_on_time: float | None = None, progress: Any = None) -> ClosedLoopResult:
    """Run plant + observer + control law for ``n_samples`` sample intervals.

    Parameters
    ----------
    plant_params : the gear pair the plant simulates (may differ from the observer's model
        ``config.xi``, ``config.fav``: model mismatch).
    config : the controller; its ``h`` is the sample time of the loop.
    n_samples : number of sample intervals (rows: n_samples + 1), >= 1.
    substeps : RK4 steps of the plant per sample, >= 1.
    x0 : initial plant state (u, u').
    noise_std, noise_seed : seeded Gaussian measurement noise (std in units of u).
    actuator_limit : |v| clamp in the plant (> 0, inf: none).
    control_enable_time : the plant's actuator interlock: before this time it applies v = 0
        whatever the controller commands, as the plant node does.  The observer integrates
        the input the plant applied (after interlock, clamp and delay) with the config's
        ``observer_input="applied"`` (default), the control it sent with ``"commanded"``.
    delay_samples : extra transport delay of the control, in samples (>= 0).
    control_on_time : if given, the control law switches on at the first t_k >= this
        (overrides ``config.enabled``/``enable_time``; inf: never); None keeps the config's.
    progress : optional object with ``update(n)`` called every 1000 samples.

    Returns
    -------
    ClosedLoopResult
    """
    if not isinstance(config, ControllerConfig):
        raise TypeError(f"config must be a ControllerConfig, got {type(config).__name__}")
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 1:
        raise ParameterError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    n = int(n_samples)
    if isinstance(delay_samples, bool) or int(delay_samples) != delay_samples or delay_samples < 0:
        raise ParameterError(f"delay_samples must be an integer >= 0, got {delay_samples!r}")
    delay = int(delay_samples)
    if control_on_time is not None:
        on = float(control_on_time)
        if math.isnan(on) or on < 0:
            raise ConfigError(f"control_on_time must be >= 0 (inf: never), got {control_on_time!r}")
        config = config.replace(enabled=False) if math.isinf(on) else config.replace(enabled=True, enable_time=on)
    on_time = config.enable_time if config.enabled else INF

    plant = GearPlant(plant_params, h=config.h, substeps=substeps, x0=x0, noise_std=noise_std,
                      noise_seed=noise_seed, actuator_limit=actuator_limit, control_enable_time=control_enable_time)
    ctl = Controller(config)
    rows = np.empty((n + 1, len(COLUMNS)))
    pipe: deque[float] = deque([0.0] * delay)
    v_app = None  # applied over the interval before sample k (the observer integrates it, observer_input)
    for k in range(n + 1):
        y = plant.measure()
        x1, x2, t = plant.x1, plant.x2, plant.t
        x3 = plant.disturbance()
        v_cmd = ctl.step(y, v_app)
        if delay:
            pipe.append(v_cmd)
            v_out = pipe.popleft()
        else:
            v_out = v_cmd
        if k < n:
            plant.step(v_out)
            v_app = plant.v_applied
        else:  # the last row: what would be applied next
            v_app = plant.actuation(v_out)
        z1, z2, z3 = ctl.z
        rows[k] = (t, y, x1, x2, x3, v_app, v_cmd, z1, z2, z3)
        if progress is not None and k % 1000 == 999:
            progress.update(1000)
    if progress is not None and (n + 1) % 1000:
        progress.update((n + 1) % 1000)

    cols = {c: rows[:, i].copy() for i, c in enumerate(COLUMNS)}
    meta = {
        "plant": plant_params.to_dict(),
        "controller": config.to_dict(),
        "n_samples": n, "h": config.h, "substeps": int(substeps), "x0": [float(x0[0]), float(x0[1])],
        "noise_std": float(noise_std), "noise_seed": int(noise_seed), "actuator_limit": float(actuator_limit),
        "control_enable_time": plant.control_enable_time, "delay_samples": delay, "control_on_time": on_time,
        "actuator_clamped_samples": plant.clamped_count, "actuator_interlocked_samples": plant.interlocked_count,
        "controller_limited_samples": ctl.limited_count,
    }
    return ClosedLoopResult(plant_params=plant_params, config=config, control_on_time=on_time, meta=meta, **cols)


def simulate_pair(plant_params: GearParams, config: ControllerConfig, n_samples: int,
                  **kwargs: Any) -> tuple[ClosedLoopResult, ClosedLoopResult]:
    """The run as asked, and the same run without control (``control_on_time=inf``): (controlled, baseline)."""
    kwargs = dict(kwargs)
    controlled = simulate(plant_params, config, n_samples, **kwargs)
    kwargs["control_on_time"] = INF
    baseline = simulate(plant_params, config, n_samples, **kwargs)
    return controlled, baseline


#: the five representative mesh frequencies of the paper's bands (docs/model.md)
BAND_OMEGAS: tuple[float, ...] = (0.5, 0.8, 1.4, 1.6, 2.0)


def band_of(omega: float) -> int:
    """Band number 1..5 (docs/model.md) for a mesh frequency ω (paper's edges 0.64, 1.0, 1.5, 1.75)."""
    for i, edge in enumerate((0.64, 1.0, 1.5, 1.75)):
        if omega < edge:
            return i + 1
    return 5
