"""Benchmark of the sweep kernels: steps per second, the sweeps, and ratios against scipy and plain Python.

Reports, in one run:
  * RK4 steps per second per core (one worker, batched compiled kernel), ns per step;
  * wall time of the 1000-value omega sweep over [0.1, 2] with 400 steps per period,
    300 transient and 100 recorded periods, on all workers (compilation cached);
  * the same work per step with scipy's solve_ivp (RK45, max_step = T/400) on a
    sample of omega values, and a plain-Python RK4 loop: ratios against them;
  * wall time of the maximal-Lyapunov-exponent sweep over the same 1000 values.
Targets: <= 25 ns per step per core, sweep <= 5 s, >= 1000x faster than solve_ivp
per step, Lyapunov sweep <= 15 s.

Usage: python bench/bench_sweep.py [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from gear_sim.analysis.orbit import orbit_diagram
from gear_sim.execution import default_workers
from gear_sim.model import GEAR_PAIR, gear_field, gear_forcing
from gear_sim.params import GearParams

N, TRANS, REC = 400, 300, 100


def python_rk4_ns_per_step(omega: float, steps: int = 20000) -> float:
    p = GearParams(omega=omega)
    pt = (p.xi, p.k1, p.fe, p.fav, p.omega)
    f = gear_field.py_func
    g = gear_forcing.py_func
    h = p.period / N
    x1, x2 = 1.2, 0.0
    t0 = time.perf_counter()
    for i in range(steps):
        t = i * h
        a0, a1 = g(t, pt)
        b0, b1 = g(t + 0.5 * h, pt)
        c0, c1 = g(t + h, pt)
        k11, k12 = f(x1, x2, a0, a1, 0.0, pt)
        k21, k22 = f(x1 + 0.5 * h * k11, x2 + 0.5 * h * k12, b0, b1, 0.0, pt)
        k31, k32 = f(x1 + 0.5 * h * k21, x2 + 0.5 * h * k22, b0, b1, 0.0, pt)
        k41, k42 = f(x1 + h * k31, x2 + h * k32, c0, c1, 0.0, pt)
        x1 += h / 6 * (k11 + 2 * k21 + 2 * k31 + k41)
        x2 += h / 6 * (k12 + 2 * k22 + 2 * k32 + k42)
    return (time.perf_counter() - t0) / steps * 1e9


def solve_ivp_ns_per_step(omegas, periods: int = 40) -> tuple[float, int]:
    total_t, total_steps = 0.0, 0
    for w in omegas:
        p = GearParams(omega=w)
        pt = (p.xi, p.k1, p.fe, p.fav, p.omega)

        def fun(t, y):
            q0, q1 = gear_forcing(t, pt)
            return gear_field(y[0], y[1], q0, q1, 0.0, pt)

        T = p.period
        t0 = time.perf_counter()
        sol = solve_ivp(fun, (0.0, periods * T), [1.2, 0.0], method="RK45", max_step=T / N, rtol=1e-8, atol=1e-10)
        total_t += time.perf_counter() - t0
        total_steps += sol.t.size - 1
    return total_t / total_steps * 1e9, total_steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    workers = default_workers()
    omegas = np.linspace(0.1, 2.0, 1000)
    steps_total = len(omegas) * N * (TRANS + REC)
    print(f"machine: {os.cpu_count()} CPUs, workers {workers}, load average {os.getloadavg()[0]:.2f}")

    # warm up: compile or load the cached kernels
    t0 = time.perf_counter()
    orbit_diagram(GEAR_PAIR, "omega", omegas[:16], n_transient=1, n_record=1, workers=1)
    orbit_diagram(GEAR_PAIR, "omega", omegas[:16], n_transient=1, n_record=1, lyapunov=True, n_lyap=1, workers=1)
    print(f"kernel load/compile: {time.perf_counter() - t0:.2f} s")

    # per-core throughput: one worker, 64 values
    sub = omegas[::16][:64]
    t0 = time.perf_counter()
    orbit_diagram(GEAR_PAIR, "omega", sub, n_transient=TRANS, n_record=REC, workers=1)
    one = time.perf_counter() - t0
    ns_step = one / (len(sub) * N * (TRANS + REC)) * 1e9
    print(f"RK4 steps per second per core: {1e9 / ns_step:,.0f}  ({ns_step:.2f} ns/step; target <= 25)")

    t0 = time.perf_counter()
    orbit_diagram(GEAR_PAIR, "omega", omegas, n_transient=TRANS, n_record=REC, workers=workers)
    sweep = time.perf_counter() - t0
    print(f"1000-value sweep, {N} steps/period, {TRANS}+{REC} periods ({steps_total:,} steps): "
          f"{sweep:.2f} s wall on {workers} workers (target <= 5 s)")

    t0 = time.perf_counter()
    orbit_diagram(GEAR_PAIR, "omega", omegas, n_transient=TRANS, n_record=REC, lyapunov=True, n_lyap=REC + 200,
                  workers=workers)
    lyap = time.perf_counter() - t0
    print(f"1000-value maximal Lyapunov exponent sweep ({TRANS} transient + {REC + 200} tangent periods): "
          f"{lyap:.2f} s wall (target <= 15 s)")

    ivp_ns, ivp_steps = solve_ivp_ns_per_step([0.5, 1.2, 1.6])
    py_ns = python_rk4_ns_per_step(1.6)
    ivp_sweep_est = ivp_ns * 1e-9 * steps_total / workers
    print(f"baseline solve_ivp RK45 (max_step = T/{N}, 3 omega values, {ivp_steps} steps): {ivp_ns:,.0f} ns/step "
          f"-> compiled kernel is {ivp_ns / ns_step:,.0f}x faster per step (target >= 1000x); "
          f"the sweep would take ~{ivp_sweep_est / 60:.0f} min with solve_ivp")
    print(f"baseline plain-Python RK4 loop: {py_ns:,.0f} ns/step -> {py_ns / ns_step:,.0f}x")
    result = dict(ns_per_step_per_core=ns_step, steps_per_s_per_core=1e9 / ns_step, sweep_wall_s=sweep,
                  lyapunov_sweep_wall_s=lyap, solve_ivp_ns_per_step=ivp_ns, speedup_vs_solve_ivp=ivp_ns / ns_step,
                  python_rk4_ns_per_step=py_ns, speedup_vs_python=py_ns / ns_step, workers=workers,
                  load_average=os.getloadavg()[0])
    ok = ns_step <= 25 and sweep <= 5 and ivp_ns / ns_step >= 1000 and lyap <= 15
    print("targets met" if ok else "TARGETS NOT MET")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
