"""The per-run inputs of the batched closed loop (:mod:`gear_adrc.batch`): plants, controllers, options.

:func:`lane_settings` turns per-run (or shared) plants, controller configs and the options of
:func:`gear_adrc.closed_loop.simulate` into the arrays the kernel reads
(:mod:`gear_adrc.batch_kernel`: columns by name); :func:`noise_array` is the plant's seeded
measurement noise for every run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from gear_adrc.batch_kernel import G_COLUMNS, K_COLUMNS, OBSERVER_CODES
from gear_adrc.config import ControllerConfig
from gear_adrc.law import law_gains
from gear_adrc.observers import observer_gains_tuple
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS as _PD


@dataclass
class LaneSettings:
    """The kernel's inputs for R runs (arrays, picklable): see :func:`lane_settings`."""

    PL: np.ndarray          # (R, 5) plant parameters
    G: np.ndarray           # (R, len(G_COLUMNS))
    K: np.ndarray           # (R, len(K_COLUMNS)) int64: observer code, delay, 1 if the observer integrates the applied input
    h: np.ndarray           # (R,)
    noise_std: np.ndarray   # (R,)
    noise_seed: np.ndarray  # (R,) int64
    extra: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.h)

    def take(self, idx: np.ndarray) -> "LaneSettings":
        return LaneSettings(self.PL[idx], self.G[idx], self.K[idx], self.h[idx], self.noise_std[idx],
                            self.noise_seed[idx])


def _per_run(name: str, value: Any, n: int, dtype: Any = float) -> np.ndarray:
    a = np.asarray(value, dtype=dtype)
    if a.ndim == 0:
        return np.full(n, a, dtype=dtype)
    if a.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have one entry per run ({n}), got shape {a.shape}")
    return a


def _as_list(name: str, value: Any, n: int | None, cls: type) -> list:
    if isinstance(value, cls):
        return [value] * (n or 1)
    out = list(value)
    for v in out:
        if not isinstance(v, cls):
            raise TypeError(f"{name} must hold {cls.__name__} objects, got {type(v).__name__}")
    return out


def lane_settings(plants: GearParams | Sequence[GearParams], configs: ControllerConfig | Sequence[ControllerConfig],
                  *, x0: Sequence[float] = (_PD["initial_u"], _PD["initial_du"]),
                  noise_std: Any = _PD["noise_std"], noise_seed: Any = _PD["noise_seed"],
                  actuator_limit: Any = _PD["actuator_limit"], control_enable_time: Any = _PD["control_enable_time"],
                  delay_samples: Any = 0, control_on_time: Any = None) -> LaneSettings:
    """Per-run kernel inputs from per-run (or shared) plants, configs and the options of ``simulate``.

    ``plants`` and ``configs``: one object (shared) or a sequence, one per run (equal lengths).
    Scalars apply to every run, arrays of shape (R,) give one value per run.
    ``control_on_time``: None keeps each config's ``enabled``/``enable_time``; a time (inf: never).
    """
    n_p = None if isinstance(plants, GearParams) else len(plants)
    n_c = None if isinstance(configs, ControllerConfig) else len(configs)
    if n_p is not None and n_c is not None and n_p != n_c:
        raise ParameterError(f"plants and configs must have the same length, got {n_p} and {n_c}")
    n = n_p or n_c or 1
    for name, val in (("noise_std", noise_std), ("noise_seed", noise_seed), ("actuator_limit", actuator_limit),
                      ("control_enable_time", control_enable_time), ("delay_samples", delay_samples),
                      ("control_on_time", control_on_time)):
        a = np.asarray(val if val is not None else 0.0, dtype=float)
        if a.ndim == 1 and n_p is None and n_c is None:
            n = len(a)
            break
    ps = _as_list("plants", plants, n, GearParams)
    cs = _as_list("configs", configs, n, ControllerConfig)
    if len(ps) != n or len(cs) != n:
        raise ParameterError(f"expected {n} plants and configs, got {len(ps)} and {len(cs)}")
    std = _per_run("noise_std", noise_std, n)
    if np.any(~(std >= 0)) or np.any(~np.isfinite(std)):
        raise ParameterError(f"noise_std must be finite and >= 0, got {std[~(std >= 0) | ~np.isfinite(std)][0]!r}")
    seed = _per_run("noise_seed", noise_seed, n, np.int64)
    lim = _per_run("actuator_limit", actuator_limit, n)
    if np.any(~(lim > 0)):
        raise ParameterError(f"actuator_limit must be > 0 (inf: none), got {lim[~(lim > 0)][0]!r}")
    cet = _per_run("control_enable_time", control_enable_time, n)
    if np.any(~(cet >= 0)):
        raise ParameterError(f"control_enable_time must be >= 0, got {cet[~(cet >= 0)][0]!r}")
    dl = np.asarray(delay_samples)
    if np.any(dl != np.round(dl)) or np.any(dl < 0):
        raise ParameterError(f"delay_samples must be integers >= 0, got {delay_samples!r}")
    delay = _per_run("delay_samples", dl, n, np.int64)
    on = None if control_on_time is None else _per_run("control_on_time", control_on_time, n)
    if on is not None and np.any(~(on >= 0)):
        raise ParameterError(f"control_on_time must be >= 0 (inf: never), got {on[~(on >= 0)][0]!r}")
    PL = np.array([p.as_array() for p in ps]).reshape(n, 5)
    G = np.empty((n, len(G_COLUMNS)))
    K = np.empty((n, len(K_COLUMNS)), dtype=np.int64)
    h = np.empty(n)
    for i, c in enumerate(cs):
        if on is None:
            t_on = c.enable_time if c.enabled else math.inf
        else:
            t_on = float(on[i])
        G[i] = (*observer_gains_tuple(c), *law_gains(c), t_on, lim[i], cet[i], float(x0[0]), float(x0[1]))
        K[i] = (OBSERVER_CODES[c.observer], delay[i], 1 if c.observer_input == "applied" else 0)
        h[i] = c.h
    return LaneSettings(PL, G, K, h, std, seed)


def noise_array(noise_std: np.ndarray, noise_seed: np.ndarray, n_samples: int) -> np.ndarray:
    """The measurement noise of each run, shape (R, n_samples + 1): sample k of run i is the k-th
    ``numpy.random.default_rng(noise_seed[i]).standard_normal()`` times noise_std[i] (GearPlant's)."""
    out = np.zeros((len(noise_std), n_samples + 1))
    for i, (s, seed) in enumerate(zip(noise_std, noise_seed)):
        if s != 0.0:
            out[i] = s * np.random.default_rng(int(seed)).standard_normal(n_samples + 1)
    return out


__all__ = ["LaneSettings", "lane_settings", "noise_array"]
