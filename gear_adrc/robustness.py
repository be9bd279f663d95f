"""Monte Carlo robustness of one controller over the bands: seeded random plants, noise, delay (no ROS).

For each band's ω, ``runs`` closed loops are drawn: the plant's ξ, fav, k1 and fe each
multiplied by (1 + U(-f, f)) for the given fractions f (the observer keeps its nominal model),
a noise seed, and a delay drawn from 0 .. ``delay_max`` samples on top of the fixed one.  Run i of
band b uses ``numpy.random.default_rng([seed, b, i])``, so a draw depends only on (seed, b, i),
never on the backend or the worker count.  :func:`monte_carlo` returns :class:`Robustness`:
every run's draw and metrics, per band the probability of staying in mesh, the distribution of
each metric and the worst case with its draw.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from gear_adrc.closed_loop import BAND_OMEGAS, band_of
from gear_adrc.design import DesignPoint, Problem, SettingError, evaluate
from gear_sim.analysis.table import Column, write_table

#: the plant parameters a Monte Carlo study may perturb (relative, ± fraction)
MISMATCH_PARAMS = ("xi", "fav", "k1", "fe")
#: metrics summarised per band
SUMMARY_METRICS = ("ptp_reduction", "mesh_fraction", "separations", "v_rms", "u_min", "err_max_3", "err_rms_3")
QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)


@dataclass
class Robustness:
    """Draws and metrics of every run (arrays of shape (runs x bands,), band-major) and a per-band summary."""

    omegas: tuple[float, ...]
    band: np.ndarray
    draws: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    in_mesh: np.ndarray
    diverged: np.ndarray
    summary: list[dict[str, Any]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def save_csv(self, path: str | Path) -> Path:
        """One row per run: band, the draws, the metrics, in_mesh, diverged."""
        floats = [Column(k, np.asarray(v, float).tolist())
                  for d in (self.draws, self.metrics) for k, v in d.items()]
        return write_table(path, [Column("band", np.asarray(self.band, np.int64), "d"), *floats,
                                  *(Column(k, np.asarray(getattr(self, k), np.int64), "d")
                                    for k in ("in_mesh", "diverged"))])

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, band=self.band, in_mesh=self.in_mesh, diverged=self.diverged,
                            **{f"draw_{k}": v for k, v in self.draws.items()}, **self.metrics,
                            meta=np.array(json.dumps(self.meta, default=str)))
        return path

    def save_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(dict(summary=self.summary, meta=self.meta), indent=2, default=_num) + "\n")
        return path


def _num(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    return str(o)


def draw_points(base: DesignPoint, omegas: Sequence[float], runs: int, seed: int, *,
                mismatch: dict[str, float], delay_max: int = 0) -> tuple[list[DesignPoint], dict[str, np.ndarray]]:
    """The seeded random design points, band-major (runs of band 1 first), and their draws."""
    for name, f in mismatch.items():
        if name not in MISMATCH_PARAMS:
            raise SettingError(f"mismatch {name}: unknown plant parameter; known: {', '.join(MISMATCH_PARAMS)}")
        if not (0.0 <= f < 1.0):
            raise SettingError(f"mismatch {name}: the fraction must be >= 0 and < 1, got {f:g}")
    if int(runs) != runs or runs < 1:
        raise SettingError(f"runs: must be an integer >= 1, got {runs}")
    if int(delay_max) != delay_max or delay_max < 0:
        raise SettingError(f"delay_max: must be an integer >= 0, got {delay_max}")
    pts: list[DesignPoint] = []
    for b, om in enumerate(omegas, start=1):
        for i in range(int(runs)):
            rng = np.random.default_rng([int(seed), b, i])
            u = rng.uniform(-1.0, 1.0, len(MISMATCH_PARAMS))
            vals = {}
            for name, ui in zip(MISMATCH_PARAMS, u):
                nominal = getattr(base.plant, name)
                vals[name] = nominal * (1.0 + mismatch.get(name, 0.0) * ui)
            vals["k1"] = min(vals["k1"], 0.999)
            extra = int(rng.integers(0, int(delay_max) + 1))
            nseed = int(rng.integers(0, 2 ** 31 - 1))
            plant = base.plant.with_(omega=float(om), **vals)
            pts.append(DesignPoint(plant, base.config, noise_std=base.noise_std, noise_seed=nseed,
                                   delay=base.delay + extra, actuator_limit=base.actuator_limit))
    draws = {k: [getattr(p.plant, k) for p in pts] for k in ("omega", *MISMATCH_PARAMS)}
    draws.update(delay=[p.delay for p in pts], noise_seed=[p.noise_seed for p in pts])
    return pts, {k: np.asarray(v, dtype=float) for k, v in draws.items()}


def monte_carlo(problem: Problem, runs: int, seed: int, *, mismatch: dict[str, float], delay_max: int = 0,
                omegas: Sequence[float] = BAND_OMEGAS, chunk: int = 64,
                progress: Callable[[int], None] | None = None) -> Robustness:
    """``runs`` seeded random closed loops per band around the problem's base point (see the module docstring)."""
    base = problem.base
    pts, draws = draw_points(base, omegas, runs, seed, mismatch=mismatch, delay_max=delay_max)
    ev = evaluate(problem, pts, chunk=chunk, progress=progress)
    band = np.repeat(np.array([band_of(w) for w in omegas]), int(runs))
    metrics = {n: np.asarray(ev.metric(n), dtype=float) for n in SUMMARY_METRICS}
    in_mesh = ev.result.in_mesh
    summary = []
    for om in omegas:
        sel = np.flatnonzero(np.isclose(draws["omega"], om))
        red = metrics["ptp_reduction"][sel]
        # worst: a diverged run, else one out of mesh with the lowest u_min, else the lowest reduction
        score = np.where(ev.result.diverged[sel], -np.inf,
                         np.where(in_mesh[sel], red, metrics["u_min"][sel] - 10.0))
        w = sel[int(np.argmin(np.nan_to_num(score, nan=-np.inf)))]
        dist = {n: dict(zip(("min", "p05", "median", "p95", "max"),
                            (float(q) for q in np.nanquantile(metrics[n][sel], QUANTILES))))
                if np.isfinite(metrics[n][sel]).any() else {} for n in SUMMARY_METRICS}
        summary.append(dict(band=int(band_of(om)), omega=float(om), runs=len(sel),
                            p_in_mesh=float(np.mean(in_mesh[sel])), p_diverged=float(np.mean(ev.result.diverged[sel])),
                            p_reduction_90=float(np.mean(in_mesh[sel] & (red >= 0.9))),
                            distribution=dist,
                            worst=dict(run=int(w - sel[0]), draw={k: float(v[w]) for k, v in draws.items()},
                                       metrics={n: float(metrics[n][w]) for n in SUMMARY_METRICS},
                                       in_mesh=bool(in_mesh[w]), diverged=bool(ev.result.diverged[w]))))
    meta = dict(runs_per_band=int(runs), seed=int(seed), mismatch=dict(mismatch), delay_max=int(delay_max),
                base_delay=base.delay, noise_std=base.noise_std, actuator_limit=base.actuator_limit,
                duration=problem.duration, settle_time=problem.settle_time, controller=base.config.to_dict())
    return Robustness(tuple(float(w) for w in omegas), band, draws, metrics, in_mesh, ev.result.diverged,
                      summary, meta)


def format_summary(r: Robustness) -> str:
    """A text table: per band P(in mesh), the reduction's distribution, the worst case and its draw."""
    lines = [f"{'band':>4} {'omega':>5} {'runs':>5} {'P(mesh)':>8} {'P(>=90%)':>8} {'red min':>8} {'p05':>7} "
             f"{'median':>7} {'v_rms p95':>9}  worst case (draw)"]
    for s in r.summary:
        d = s["distribution"].get("ptp_reduction", {})
        v = s["distribution"].get("v_rms", {})
        w = s["worst"]
        dr = w["draw"]
        lines.append(
            f"{s['band']:>4} {s['omega']:>5.2f} {s['runs']:>5} {100 * s['p_in_mesh']:>7.1f}% "
            f"{100 * s['p_reduction_90']:>7.1f}% {100 * d.get('min', math.nan):>7.1f}% {100 * d.get('p05', math.nan):>6.1f}% "
            f"{100 * d.get('median', math.nan):>6.1f}% {v.get('p95', math.nan):>9.3f}  "
            f"run {w['run']}: red {100 * w['metrics']['ptp_reduction']:.1f}%, u_min {w['metrics']['u_min']:.3f}"
            f"{', DIVERGED' if w['diverged'] else ''} (xi {dr['xi']:.4f}, fav {dr['fav']:.4f}, k1 {dr['k1']:.4f}, "
            f"fe {dr['fe']:.4f}, delay {int(dr['delay'])}, noise seed {int(dr['noise_seed'])})")
    return "\n".join(lines)


__all__ = ["MISMATCH_PARAMS", "Robustness", "draw_points", "format_summary", "monte_carlo"]
