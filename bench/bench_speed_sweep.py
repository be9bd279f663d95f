"""Benchmark of the run-up / run-down speed sweep against the sweep kernel, in one run.

Reports:
  * wall time of the 400-speed run-up plus run-down over ω in [0.5, 0.9] as ``gear-sim speed-sweep``
    runs it (400 steps per period, 300 periods at the first speed, 100 settled and 50 recorded at
    each speed, the jumps' causes by continuation): target <= 5 s;
  * the chain's RK4 rate (one trajectory per direction, each step waiting for the one before) in
    ns per step, wall and CPU time (on a busy machine the CPU time is the one to compare);
  * the sweep kernel's ns per step per core on the same machine in the same run (16 independent
    lanes in lock-step, one worker, as bench_sweep.py measures it), and the ratio of the two.

Usage: python bench/bench_speed_sweep.py [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from gear_sim.analysis.orbit import orbit_diagram
from gear_sim.analysis.speed_kernel import speed_chain_kernel
from gear_sim.analysis.speed_sweep import speed_sweep
from gear_sim.model import GEAR_PAIR

N, FIRST, SETTLE, REC = 400, 300, 100, 50


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    values = np.linspace(0.5, 0.9, 400)
    # warm up: compile or load the cached kernels (chain, sweep, shooting)
    speed_sweep(GEAR_PAIR, values[:8], n_first=1, n_transient=1, n_record=2)
    orbit_diagram(GEAR_PAIR, "omega", values[:16], n_transient=1, n_record=1, workers=1)

    t0, c0 = time.perf_counter(), time.process_time()
    r = speed_sweep(GEAR_PAIR, values, steps_per_period=N, n_first=FIRST, n_transient=SETTLE, n_record=REC)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    chain_ns = r.chain_s / r.rk4_steps * 1e9
    print(f"400-speed run-up + run-down ({r.rk4_steps:,} RK4 steps, {len(r.jumps)} jumps with causes): "
          f"{wall:.2f} s wall, {cpu:.2f} s CPU (target <= 5 s); chain {r.chain_s:.2f} s = {chain_ns:.1f} ns/step")
    for j in r.jumps:
        print(f"  {j.text}")

    # the chain alone (the run-up), wall and CPU time: on a busy machine the CPU time is the fair one
    kernel = speed_chain_kernel(GEAR_PAIR)
    P = GEAR_PAIR.param_grid("omega", values)
    steps = (FIRST + len(values) * (SETTLE + REC) - SETTLE) * N
    t0, c0 = time.perf_counter(), time.process_time()
    kernel(P, np.array(GEAR_PAIR.default_x0), N, FIRST, SETTLE, REC, -1.0, 1.0)
    up_ns, up_cpu_ns = ((time.perf_counter() - t0) / steps * 1e9, (time.process_time() - c0) / steps * 1e9)
    print(f"the run-up's chain alone: {up_ns:.1f} ns/step wall, {up_cpu_ns:.1f} ns/step CPU")

    sub = values[::25][:16]
    t0, c0 = time.perf_counter(), time.process_time()
    orbit_diagram(GEAR_PAIR, "omega", sub, n_transient=SETTLE, n_record=REC, workers=1)
    n = len(sub) * N * (SETTLE + REC)
    lanes_ns, lanes_cpu_ns = (time.perf_counter() - t0) / n * 1e9, (time.process_time() - c0) / n * 1e9
    print(f"sweep kernel, 16 lanes on one core: {lanes_ns:.1f} ns/step/core wall, {lanes_cpu_ns:.1f} CPU; the chain "
          f"is {up_ns / lanes_ns:.1f}x that wall, {up_cpu_ns / lanes_cpu_ns:.1f}x CPU (one dependent chain cannot "
          f"overlap steps as independent lanes do)")
    result = dict(wall_s=wall, cpu_s=cpu, chain_s=r.chain_s, rk4_steps=r.rk4_steps, chain_ns_per_step=chain_ns,
                  up_chain_ns_per_step=up_ns, up_chain_cpu_ns_per_step=up_cpu_ns,
                  sweep_kernel_ns_per_step_per_core=lanes_ns, sweep_kernel_cpu_ns_per_step=lanes_cpu_ns,
                  ratio=up_ns / lanes_ns, ratio_cpu=up_cpu_ns / lanes_cpu_ns,
                  jumps=[j.text for j in r.jumps], load_average=os.getloadavg()[0])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
