"""Benchmark of the periodic-orbit continuation (issue 28).

Reports, in one run (CPU seconds of this process beside the wall clock: the machine is shared):
  * a branch of the gear pair of about 1000 points (S-curve, omega in [0.5, 0.8] and on, in-mesh
    start at 0.66, 400 RK4 steps per period, kinks located): time and points per second; target
    <= 10 s per 1000 points; against the baseline, in the same run, of 1000 fixed-step flows of
    one period with the monodromy (the kernel alone: what the Python around it costs);
  * a fold located to 1e-6 in omega from a point 0.01 below it on the upper branch: Newton
    iterations of locate_fold, target <= 20, and the corrector evaluations the continuation
    spends to bracket and locate it;
  * a two-parameter fold curve: the upper fold followed over fe in [0.25, 0.35] at 200 values
    (locate_point at each), target <= 30 s;
  * a branch point: the double well's symmetry-breaking pitchfork (gamma ~ 1.2163 at omega = 1)
    located on the continuation, the multiplier's distance from +1, and the two branches born
    there with the distance of one from the mirror image of the other;
  * the kink error: how far the fixed-step orbit and multipliers lie from the located ones at
    several steps per period.

Usage: python bench/bench_orbits.py [--points 1000] [--curve-points 200] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gear_sim.analysis.locate import locate_fold, point_curve
from gear_sim.analysis.orbits import ContinuationSettings, continue_orbit, find_orbit
from gear_sim.analysis.shooting import ShootingSettings, flow, kink_error, shoot
from gear_sim.analysis.switching import switch_branch_point
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR
from gear_sim.systems import DUFFING


def clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def since(t: tuple[float, float]) -> tuple[float, float]:
    w, c = clock()
    return w - t[0], c - t[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--curve-points", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = {}
    o = find_orbit(GEAR_PAIR, dict(omega=0.66), (1.3, 0.0))
    continue_orbit(GEAR_PAIR, "omega", o, (0.655, 0.665))  # compile / load the kernels
    ds = 0.001
    t = clock()
    br = continue_orbit(GEAR_PAIR, "omega", o, (0.3, 1.2),
                        settings=ContinuationSettings(ds=ds, ds_max=ds, max_points=args.points // 2))
    wall, cpu = since(t)
    n = len(br.orbits)
    p = o.params
    t = clock()
    for _ in range(n):
        flow(GEAR_PAIR, p, o.x, 1, ShootingSettings())
    bw, bc = since(t)
    out["branch"] = dict(points=n, wall_s=wall, cpu_s=cpu, per_1000_points_cpu_s=1000 * cpu / n,
                         newton_iterations=br.newton_iterations, kernel_baseline_cpu_s=bc,
                         ratio_to_kernel_baseline=cpu / bc)
    print(f"branch: {n} points in {wall:.2f} s wall, {cpu:.2f} s CPU ({1000 * cpu / n:.2f} s CPU per 1000 points, "
          f"target <= 10 s); {br.newton_iterations} Newton iterations; {cpu / bc:.1f}x the CPU time of {n} bare "
          f"one-period flows ({bc:.3f} s)")
    # a fold to 1e-6 from a point 0.01 below it: directly, and by continuation (bracket, then locate)
    fold_at = 0.7118669831
    start = find_orbit(GEAR_PAIR, dict(omega=fold_at - 0.01), (1.45, 0.03))
    t = clock()
    direct = locate_fold(GEAR_PAIR, "omega", start, tol=1e-10)
    wall = since(t)[0]
    print(f"fold from 0.01 away, locate_fold: {direct.value:.10f} in {direct.iterations} Newton iterations "
          f"(target <= 20; 7 flows each), {wall * 1e3:.1f} ms")
    fb = continue_orbit(GEAR_PAIR, "omega", start, (fold_at - 0.02, fold_at + 0.02), directions=(1,),
                        settings=ContinuationSettings(ds=0.01, ds_max=0.05, locate_tol=1e-6, max_points=20))
    folds = [b for b in fb.bifurcations if b.kind == "fold"]
    it = folds[0].newton_total if folds else -1
    out["fold"] = dict(direct=direct.value, direct_iterations=direct.iterations, direct_ms=wall * 1e3,
                       by_continuation=[b.value for b in folds], continuation_iterations=it)
    print(f"fold from 0.01 away by continuation: {[f'{b.value:.10f}' for b in folds]}, {it} corrector "
          f"evaluations up to it (bracketing steps included)")
    t = clock()
    curve = point_curve(GEAR_PAIR, "omega", "fe", np.linspace(0.25, 0.35, args.curve_points), direct)
    wall, cpu = since(t)
    out["fold_curve"] = dict(points=len(curve.values), wall_s=wall, cpu_s=cpu, stop=curve.stop,
                             omega_range=[float(curve.values.min()), float(curve.values.max())])
    print(f"fold curve over fe in [0.25, 0.35]: {len(curve.values)} points in {wall:.2f} s wall, {cpu:.2f} s CPU "
          f"(target <= 30 s); omega from {curve.values[0]:.6f} to {curve.values[-1]:.6f}"
          f"{'; ' + curve.stop if curve.stop else ''}")
    out["branch_point"] = branch_point()
    rows = []
    for N in (100, 200, 400, 800):
        e = kink_error(GEAR_PAIR, dict(omega=0.66), (0.2, 0.4), settings=ShootingSettings(steps_per_period=N))
        rows.append(dict(steps_per_period=N, point_error=e.point_error, multiplier_error=e.multiplier_error))
        print(f"kink error at {N} steps per period: section point {e.point_error:.2e}, "
              f"multipliers {e.multiplier_error:.2e}")
    out["kink_error"] = rows
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2, default=float)


def branch_point() -> dict:
    """The double well's pitchfork: located, and its two branches compared through x -> -x(T/2)."""
    base = dict(delta=0.3, alpha=-1.0, beta=1.0, omega=1.0)
    o = find_orbit(DUFFING, dict(base, gamma=1.24), (-0.82, 0.19))
    t = clock()
    sym = continue_orbit(DUFFING, "gamma", o, (1.1, 1.3), settings=ContinuationSettings(ds_max=0.03))
    bp = next(b for b in sym.bifurcations if b.kind == "branch point")
    a, b = switch_branch_point(DUFFING, "gamma", bp, (1.1, 1.3))
    wall = since(t)[0]
    n = ShootingSettings().steps_per_period
    worst = 0.0
    for q in b.orbits[1:]:
        m = -kernels_for(DUFFING).trajectory(q.params, q.x, n, 0, 1)[n // 2, 1:]
        worst = max(worst, float(np.max(np.abs(shoot(DUFFING, q.params, m).x - m))))
    dist = float(np.min(np.abs(bp.orbit.multipliers - 1.0)))
    print(f"branch point of the double well: gamma = {bp.value:.10f}, |mu - 1| = {dist:.1e}, {bp.newton_total} "
          f"corrector evaluations up to it; {len(a.orbits)} + {len(b.orbits)} points on the two new branches, "
          f"mirror images to {worst:.1e}; {wall:.2f} s in all")
    return dict(value=bp.value, multiplier_distance=dist, newton_total=bp.newton_total, mirror_error=worst,
                wall_s=wall)


if __name__ == "__main__":
    main()
