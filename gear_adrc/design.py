"""Design settings and the evaluation of many closed loops with their uncontrolled baselines (no ROS).

A *design point* is one closed-loop run: the plant (:class:`GearParams`), the controller
(:class:`ControllerConfig`) and the disturbances of ``simulate`` (noise, delay, actuator
limit).  A :class:`Problem` is the base point with how it is run (duration, settling time,
switch-on, integration, backend): the one object every design tool takes, as one system is
handed to every analysis.  :data:`SETTINGS` names the knobs a gain map, a Monte Carlo study
or the tuner may turn, each with its bound; :func:`apply_settings` turns a base point and
values into a point; :func:`evaluate` runs many points of a problem with :mod:`gear_adrc.batch`
on its backend, together with the uncontrolled run of every distinct plant (for the
peak-to-peak reduction), and returns :class:`Evaluation`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from gear_adrc.batch import BatchResult, lane_settings, run_lane_settings
from gear_adrc.closed_loop import X0
from gear_adrc.config import PARAMETERS, ConfigError, ControllerConfig
from gear_sim.execution import Backend
from gear_sim.params import GEAR_PARAMETERS, GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS
from gear_sim.spec import by_name

_C = by_name(PARAMETERS)
_P = by_name(GEAR_PARAMETERS)


class SettingError(ParameterError):
    """An unknown setting, or a value outside its bound (the message names both)."""


@dataclass(frozen=True)
class Setting:
    """A knob of a design point: where it acts (``controller``, ``plant``, ``disturbance``) and its bounds."""

    name: str
    kind: str
    low: float | None
    high: float | None = None
    low_inclusive: bool = True
    high_inclusive: bool = True
    integer: bool = False
    description: str = ""

    def check(self, value: float, label: str | None = None) -> float:
        """``value`` if within the bounds, else SettingError naming the setting and the bound."""
        who = label or self.name
        v = float(value)
        if math.isnan(v):
            raise SettingError(f"{who}: must be a number, got nan")
        if self.low is not None and (v < self.low if self.low_inclusive else v <= self.low):
            raise SettingError(f"{who}: must be {'>=' if self.low_inclusive else '>'} {self.low:g}, got {v:g}")
        if self.high is not None and (v > self.high if self.high_inclusive else v >= self.high):
            raise SettingError(f"{who}: must be {'<=' if self.high_inclusive else '<'} {self.high:g}, got {v:g}")
        if self.integer and v != round(v):
            raise SettingError(f"{who}: must be a whole number of samples, got {v:g}")
        return v


def _from_spec(spec, kind: str, name: str | None = None, description: str | None = None) -> Setting:
    return Setting(name or spec.name, kind, spec.min, spec.max, spec.min_inclusive, spec.max_inclusive,
                   description=description or spec.description)


#: every setting a map, a Monte Carlo study or the tuner may vary, by name
SETTINGS: dict[str, Setting] = {s.name: s for s in (
    *(_from_spec(_C[n], "controller") for n in ("beta1", "beta2", "beta3", "omega_o", "alpha1", "alpha2",
                                                 "delta1", "delta2", "h")),
    _from_spec(_C["alpha1"], "controller", "alpha", "both fal exponents alpha1 = alpha2"),
    _from_spec(_C["delta1"], "controller", "delta", "both fal linear zones delta1 = delta2"),
    *(_from_spec(_P[n], "plant") for n in ("omega", "fe", "fav", "xi", "k1")),
    Setting("noise_std", "disturbance", 0.0, description="measurement noise std (units of u)"),
    Setting("delay", "disturbance", 0.0, integer=True, description="transport delay of the control (samples)"),
    Setting("actuator_limit", "disturbance", 0.0, low_inclusive=False, description="|v| clamp in the plant"),
    Setting("mismatch", "disturbance", -1.0, low_inclusive=False,
            description="model error: the plant's xi and fav are (1 + mismatch) times the observer's model"),
)}


def setting(name: str, label: str | None = None) -> Setting:
    """The :class:`Setting` called ``name`` (SettingError listing the known names otherwise)."""
    s = SETTINGS.get(name)
    if s is None:
        raise SettingError(f"{label or 'setting'}: unknown setting {name!r}; known: {', '.join(SETTINGS)}")
    return s


@dataclass(frozen=True)
class DesignPoint:
    """One closed-loop run: plant, controller and the disturbances of ``simulate``."""

    plant: GearParams
    config: ControllerConfig
    noise_std: float = PLANT_DEFAULTS["noise_std"]
    noise_seed: int = PLANT_DEFAULTS["noise_seed"]
    delay: int = 0
    actuator_limit: float = PLANT_DEFAULTS["actuator_limit"]


@dataclass(frozen=True)
class Problem:
    """A design problem: the base point and how every run of it goes.

    base : the plant, the controller and the disturbances.
    duration : time units per run (n = round(duration / h) samples for the run's h).
    settle_time : the metrics cover t >= settle_time.
    control_on_time : the control law switches on at the first t_k >= this (inf: never).
    substeps, x0 : the plant's RK4 steps per sample and initial state (None: the plant's default).
    backend : where the batched runs go (None: this process); the results do not depend on it.
    """

    base: DesignPoint
    duration: float
    settle_time: float
    control_on_time: float = 0.0
    substeps: int = PLANT_DEFAULTS["substeps"]
    x0: tuple[float, float] | None = None
    backend: Backend | None = None


def apply_settings(base: DesignPoint, values: dict[str, float]) -> DesignPoint:
    """``base`` with the named settings changed (validated: ConfigError/ParameterError if the result
    is not a valid plant or controller, e.g. unstable observer gains)."""
    ctl: dict[str, Any] = {}
    plant: dict[str, float] = {}
    point = base
    mismatch = None
    for name, value in values.items():
        s = setting(name)
        v = float(value)
        if name == "alpha":
            ctl.update(alpha1=v, alpha2=v)
        elif name == "delta":
            ctl.update(delta1=v, delta2=v)
        elif s.kind == "controller":
            ctl[name] = v
        elif s.kind == "plant":
            plant[name] = v
        elif name == "delay":
            point = replace(point, delay=int(round(v)))
        elif name == "mismatch":
            mismatch = v
        else:
            point = replace(point, **{name: v})
    config = point.config.replace(**ctl) if ctl else point.config
    p = point.plant.with_(**plant) if plant else point.plant
    if mismatch is not None:
        p = p.with_(xi=config.xi * (1.0 + mismatch), fav=config.fav * (1.0 + mismatch))
    return replace(point, plant=p, config=config)


@dataclass
class Evaluation:
    """Metrics of R design points (``result``: :class:`BatchResult`) with their baselines.

    baseline_ptp : (R,) peak-to-peak of u of the same plant without control.
    ptp_reduction : (R,) 1 - u_ptp / baseline_ptp.
    """

    result: BatchResult
    baseline_ptp: np.ndarray
    ptp_reduction: np.ndarray
    baseline_mesh_fraction: np.ndarray = field(default_factory=lambda: np.empty(0))

    def metric(self, name: str) -> np.ndarray:
        if name == "ptp_reduction":
            return self.ptp_reduction
        if name == "baseline_ptp":
            return self.baseline_ptp
        return self.result.metric(name)


def evaluate(problem: Problem, points: Sequence[DesignPoint], *, chunk: int = 256,
             progress: Callable[[int], None] | None = None, baselines: dict | None = None) -> Evaluation:
    """Run every point with the problem's settings and the uncontrolled run of each distinct (plant, h).

    ``baselines``: a dict kept between calls (key: plant vector and h) to reuse the uncontrolled runs.
    ``progress(n)``: called with the number of controlled runs as chunks finish.
    """
    pb = problem
    duration, settle_time, substeps, backend = pb.duration, pb.settle_time, pb.substeps, pb.backend
    x0 = tuple(pb.x0) if pb.x0 is not None else X0
    R = len(points)
    hs = np.array([p.config.h for p in points])
    parts: list[tuple[np.ndarray, BatchResult]] = []
    cache = baselines if baselines is not None else {}
    base_ptp = np.empty(R)
    base_mesh = np.empty(R)
    for h in np.unique(hs):
        idx = np.flatnonzero(hs == h)
        n = int(round(duration / h))
        if n < 2 or not settle_time < n * h:
            raise ParameterError(f"duration {duration:g} with h = {h:g} leaves no samples after the settling "
                                 f"time {settle_time:g}")
        pts = [points[i] for i in idx]
        keys = [(tuple(p.plant.as_array()), float(h)) for p in pts]
        todo = sorted({k for k in keys if k not in cache})
        if todo:
            bl = lane_settings([GearParams(**dict(zip(("xi", "k1", "fe", "fav", "omega"), k[0]))) for k in todo],
                               ControllerConfig(h=float(h)), x0=x0, control_on_time=math.inf)
            br = run_lane_settings(bl, n, settle_time=settle_time, substeps=substeps, backend=backend, chunk=chunk)
            for i, k in enumerate(todo):
                cache[k] = (float(br.u_ptp[i]), float(br.mesh_fraction[i]))
        lanes = lane_settings([p.plant for p in pts], [p.config for p in pts], x0=x0,
                              noise_std=np.array([p.noise_std for p in pts]),
                              noise_seed=np.array([p.noise_seed for p in pts], dtype=np.int64),
                              delay_samples=np.array([p.delay for p in pts], dtype=np.int64),
                              actuator_limit=np.array([p.actuator_limit for p in pts]),
                              control_on_time=pb.control_on_time)
        res = run_lane_settings(lanes, n, settle_time=settle_time, substeps=substeps, backend=backend,
                                chunk=chunk, progress=progress)
        parts.append((idx, res))
        for j, k in zip(idx, keys):
            base_ptp[j], base_mesh[j] = cache[k]
    if len(parts) == 1:
        result = parts[0][1]
    else:
        order = np.concatenate([i for i, _ in parts])       # the points' positions in the merged runs
        result = BatchResult.concatenate([r for _, r in parts]).take(np.argsort(order))
    with np.errstate(divide="ignore", invalid="ignore"):
        red = 1.0 - result.u_ptp / base_ptp
    return Evaluation(result, base_ptp, red, base_mesh)


def try_points(base: DesignPoint, values: Sequence[dict[str, float]]) -> tuple[list[DesignPoint | None], list[str]]:
    """:func:`apply_settings` for each set of values; an invalid one gives None and its reason."""
    pts: list[DesignPoint | None] = []
    why: list[str] = []
    for v in values:
        try:
            pts.append(apply_settings(base, v))
            why.append("")
        except (ConfigError, ParameterError) as exc:
            pts.append(None)
            why.append(str(exc))
    return pts, why


__all__ = ["SETTINGS", "Setting", "SettingError", "DesignPoint", "Evaluation", "Problem", "apply_settings", "evaluate",
           "setting", "try_points"]
