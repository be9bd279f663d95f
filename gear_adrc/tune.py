"""Gains that meet the design targets in all five bands at once, by differential evolution (no ROS).

Targets, each in every band (ω of :data:`gear_adrc.closed_loop.BAND_OMEGAS`):

* teeth in mesh (u > 1) over the window, noise-free;
* peak-to-peak reduction against the uncontrolled plant >= ``reduction`` (noise-free);
* noise amplification <= ``noise_bound``: the RMS of the noise-driven part of v per unit noise std,
  ``sqrt(v_rms(noisy)^2 - v_rms(clean)^2) / noise_std``, at ``noise_std``;
* delay margin: with ``delay`` samples of transport delay the loop still stays in mesh.

:func:`tune` searches the gains (Han: log β1, log β2, log β3 and optionally α = α1 = α2 and
δ1, δ2; linear: log ωo) with :func:`scipy.optimize.differential_evolution` (``vectorized=True``:
the whole population is one batch of closed loops, 3 runs per band per candidate, on the
execution backend), seeded, so the same seed gives the same gains.  The winner is re-checked with
the Python reference loop :func:`gear_adrc.closed_loop.simulate`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from gear_adrc.closed_loop import BAND_OMEGAS, simulate
from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.design import DesignPoint, Problem, evaluate
from gear_adrc.metrics import compute_metrics
from gear_sim.params import GearParams, ParameterError


@dataclass(frozen=True)
class Targets:
    """What every band must meet (see the module docstring)."""

    reduction: float = 0.9
    probe_noise_std: float = 1e-3
    noise_bound: float = 2500.0
    delay: int = 2

    def __post_init__(self) -> None:
        if not 0.0 < self.reduction < 1.0:
            raise ParameterError(f"reduction target must be > 0 and < 1, got {self.reduction:g}")
        if not (self.probe_noise_std > 0 and math.isfinite(self.probe_noise_std)):
            raise ParameterError(f"probe_noise_std must be > 0 (the noise amplification needs noise), got "
                                 f"{self.probe_noise_std:g}")
        if not self.noise_bound > 0:
            raise ParameterError(f"noise bound must be > 0, got {self.noise_bound:g}")
        if int(self.delay) != self.delay or self.delay < 0:
            raise ParameterError(f"delay margin must be an integer >= 0 samples, got {self.delay!r}")


#: the searched parameters per observer: (name, low, high, log-scaled)
SEARCH_SPACE = {
    "han": (("beta1", 20.0, 199.0, True), ("beta2", 100.0, 2e4, True), ("beta3", 2e3, 1e6, True)),
    "han+fal": (("beta1", 20.0, 199.0, True), ("beta2", 100.0, 2e4, True), ("beta3", 2e3, 1e6, True),
                ("alpha", 0.3, 1.0, False), ("delta1", 0.005, 0.5, True), ("delta2", 0.01, 1.0, True)),
    "linear": (("omega_o", 3.0, 199.0, True),),
}


@dataclass
class BandCheck:
    """One band's numbers for a gain set."""

    omega: float
    in_mesh: bool
    ptp_reduction: float
    noise_amplification: float
    delay_in_mesh: bool
    v_rms: float
    u_min: float


@dataclass
class TuneResult:
    """The tuned gains, their per-band numbers from the batched loop and from ``simulate``, and the search."""

    config: ControllerConfig
    feasible: bool
    bands: list[BandCheck]
    recheck: list[BandCheck]
    recheck_feasible: bool
    score: float
    history_x: np.ndarray
    history: dict[str, np.ndarray]
    evaluations: int
    message: str
    targets: Targets
    meta: dict[str, Any] = field(default_factory=dict)


def _config_from(x: np.ndarray, space: Sequence[tuple], base: ControllerConfig) -> ControllerConfig:
    vals: dict[str, float] = {}
    for (name, _, _, log), xi in zip(space, x):
        v = float(10.0 ** xi) if log else float(xi)
        if name == "alpha":
            vals.update(alpha1=v, alpha2=v)
        else:
            vals[name] = v
    return base.replace(**vals)


def _checks(targets: Targets, red, mesh, amp, dmesh) -> tuple[float, bool]:
    """Penalised score (lower is better) and feasibility of one candidate from its per-band arrays."""
    viol = (np.sum(np.maximum(0.0, targets.reduction - red)) / 0.01
            + np.sum(~mesh) + np.sum(~dmesh)
            + np.sum(np.maximum(0.0, amp / targets.noise_bound - 1.0)) * 10.0)
    feasible = bool(viol == 0.0)
    worst_red = float(np.min(red))
    score = 10.0 * viol - worst_red + 0.05 * float(np.max(amp)) / targets.noise_bound
    return (score if np.isfinite(score) else 1e6), feasible


def _amplification(v_rms_noisy: float, v_rms_clean: float, targets: Targets) -> float:
    """The noise amplification: the RMS of the noise-driven part of v per unit noise std (inf if not finite)."""
    amp2 = v_rms_noisy ** 2 - v_rms_clean ** 2
    return math.sqrt(max(amp2, 0.0)) / targets.probe_noise_std if np.isfinite(amp2) else math.inf


def evaluate_gains(problem: Problem, configs: Sequence[ControllerConfig], targets: Targets, *,
                   omegas: Sequence[float], baselines: dict,
                   progress: Callable[[int], None] | None = None) -> list[list[BandCheck]]:
    """Per config and band the target numbers, from 3 batched runs per band (clean, noisy, delayed) of
    the problem's plant at each ω."""
    plant = problem.base.plant
    pts = []
    for c in configs:
        for om in omegas:
            p = plant.with_(omega=float(om))
            pts += [DesignPoint(p, c), DesignPoint(p, c, noise_std=targets.probe_noise_std, noise_seed=7),
                    DesignPoint(p, c, delay=int(targets.delay))]
    ev = evaluate(problem, pts, baselines=baselines, chunk=128, progress=progress)
    r = ev.result
    out = []
    k = 0
    for _ in configs:
        bands = []
        for om in omegas:
            clean, noisy, late = k, k + 1, k + 2
            amp = math.inf if r.diverged[noisy] else _amplification(r.v_rms[noisy], r.v_rms[clean], targets)
            bands.append(BandCheck(float(om), bool(r.in_mesh[clean]), float(ev.ptp_reduction[clean]), amp,
                                   bool(r.in_mesh[late]), float(r.v_rms[clean]), float(r.u_min[clean])))
            k += 3
        out.append(bands)
    return out


def _arrays(bands: list[BandCheck]):
    red = np.array([b.ptp_reduction for b in bands])
    red = np.where(np.isfinite(red), red, -1.0)
    return (red, np.array([b.in_mesh for b in bands]), np.array([b.noise_amplification for b in bands]),
            np.array([b.delay_in_mesh for b in bands]))


def recheck(problem: Problem, config: ControllerConfig, targets: Targets, *,
            omegas: Sequence[float]) -> list[BandCheck]:
    """The same numbers from the Python reference loop :func:`simulate` (independent of the batch)."""
    plant, duration, settle_time = problem.base.plant, problem.duration, problem.settle_time
    out = []
    for om in omegas:
        p = plant.with_(omega=float(om))
        n = int(round(duration / config.h))
        clean = simulate(p, config, n, control_on_time=0.0)
        base = simulate(p, config, n, control_on_time=math.inf)
        m = compute_metrics(clean, settle_time, base)
        noisy = compute_metrics(simulate(p, config, n, control_on_time=0.0, noise_std=targets.probe_noise_std,
                                         noise_seed=7), settle_time)
        late = compute_metrics(simulate(p, config, n, control_on_time=0.0, delay_samples=int(targets.delay)),
                               settle_time)
        amp = _amplification(noisy.v_rms, m.v_rms, targets)
        out.append(BandCheck(float(om), m.always_in_mesh, float(m.ptp_reduction), amp, late.always_in_mesh,
                             m.v_rms, m.u_min))
    return out


#: what :attr:`TuneResult.history` holds of every evaluated gain set
HISTORY = ("score", "feasible", "worst_reduction", "noise_amp", "all_mesh", "delay_ok", "valid")
#: the problem :func:`tune` solves by default: the paper's plant and controller, 200 time units, metrics after 100
DEFAULT_PROBLEM = Problem(DesignPoint(GearParams(), ControllerConfig()), duration=200.0, settle_time=100.0)


def tune(targets: Targets, problem: Problem = DEFAULT_PROBLEM, *, observer: str | None = None,
         tune_fal: bool = False, omegas: Sequence[float] = BAND_OMEGAS, seed: int = 0, popsize: int = 10,
         maxiter: int = 25, progress: Callable[[int], None] | None = None) -> TuneResult:
    """Search the gains around the problem's controller, for its plant at each ω (see the module docstring);
    the best set found is returned even if infeasible."""
    from scipy.optimize import differential_evolution

    if observer is None:  # the observer of the base configuration (default: the paper's)
        observer = problem.base.config.observer
    if observer not in ("han", "linear"):
        raise ParameterError(f"observer to tune must be 'han' or 'linear', got {observer!r}")
    key = "han+fal" if (observer == "han" and tune_fal) else observer
    space = SEARCH_SPACE[key]
    base = problem.base.config.replace(observer=observer)
    bounds = [(math.log10(lo), math.log10(hi)) if log else (lo, hi) for _, lo, hi, log in space]
    baselines: dict = {}
    hist_x: list[np.ndarray] = []
    hist: dict[str, list] = {k: [] for k in HISTORY}

    def objective(X: np.ndarray) -> np.ndarray:
        X = X.T if X.ndim == 2 else X.reshape(1, -1)
        configs, idx = [], []
        for i, x in enumerate(X):
            try:
                configs.append(_config_from(x, space, base))
                idx.append(i)
            except (ConfigError, ParameterError):
                pass
        checks = evaluate_gains(problem, configs, targets, omegas=omegas, baselines=baselines) if configs else []
        rows = {}   # the HISTORY row of each valid candidate; an invalid one scores 1e3
        for i, bands in zip(idx, checks):
            red, mesh, amp, dmesh = _arrays(bands)
            rows[i] = (*_checks(targets, red, mesh, amp, dmesh), float(red.min()), float(np.max(amp)),
                       bool(mesh.all()), bool(dmesh.all()), True)
        for i, x in enumerate(X):
            hist_x.append(np.array(x))
            for k, v in zip(HISTORY, rows.get(i, (1e3, False, math.nan, math.nan, False, False, False))):
                hist[k].append(v)
        if progress is not None:
            progress(len(X))
        return np.array(hist["score"][-len(X):], dtype=float)

    res = differential_evolution(objective, bounds, seed=seed, popsize=popsize, maxiter=maxiter, tol=1e-6,
                                 polish=False, vectorized=True, updating="deferred", init="sobol")
    try:
        best_cfg = _config_from(res.x, space, base)
    except (ConfigError, ParameterError):  # the optimiser's point makes no valid observer: the best valid one
        valid = np.asarray(hist["valid"])
        if not valid.any():
            raise ParameterError("no gain set in the search space gives a valid (stable) observer") from None
        best = int(np.argmin(np.where(valid, np.asarray(hist["score"]), np.inf)))
        best_cfg = _config_from(hist_x[best], space, base)
    bands = evaluate_gains(replace(problem, backend=None), [best_cfg], targets, omegas=omegas,
                           baselines=baselines)[0]
    score, feasible = _checks(targets, *_arrays(bands))
    again = recheck(problem, best_cfg, targets, omegas=omegas)
    _, again_ok = _checks(targets, *_arrays(again))
    return TuneResult(best_cfg, feasible, bands, again, again_ok, score, np.array(hist_x),
                      {k: np.asarray(v) for k, v in hist.items()}, len(hist_x), str(res.message), targets,
                      dict(space=[s[0] for s in space], seed=seed, popsize=popsize, maxiter=maxiter,
                           duration=problem.duration, settle_time=problem.settle_time, omegas=list(omegas)))


def tuned_yaml(result: TuneResult, *, comment: str = "") -> str:
    """The tuned controller as a ROS 2 parameter file in the style of msg_configs/*.yaml (controller section)."""
    import yaml

    c = result.config
    keys = ("observer", "h", "b0", "alpha1", "alpha2", "delta1", "delta2", "beta1", "beta2", "beta3", "omega_o",
            "xi", "fav", "kp", "kd", "setpoint", "enabled", "enable_time")
    params = {k: getattr(c, k) for k in keys}
    for k, v in params.items():
        if isinstance(v, float):
            params[k] = float(f"{v:.10g}")
    lines = [f"# tuned by gear-adrc tune{': ' + comment if comment else ''}",
             "# A ROS 2 parameter file for the controller node (docs/ros.md):",
             "#   gear-controller --ros-args --params-file THIS_FILE",
             "# next to a plant started from a band file, e.g. msg_configs/band5.yaml.",
             "# per band (omega: in mesh, peak-to-peak reduction, noise amplification, in mesh with the delay):"]
    for b in result.recheck:
        lines.append(f"#   {b.omega:g}: {b.in_mesh}, {100 * b.ptp_reduction:.1f} %, {b.noise_amplification:.1f}, "
                     f"{b.delay_in_mesh}")
    body = yaml.safe_dump({"controller": {"ros__parameters": params}}, sort_keys=False, default_flow_style=False)
    return "\n".join(lines) + "\n" + body


__all__ = ["BandCheck", "SEARCH_SPACE", "Targets", "TuneResult", "evaluate_gains", "recheck", "tune", "tuned_yaml"]
