"""Benchmark of the attractor tools: maps, Dask overhead, memory, basins, continuation.

Reports, in one run (ratios against baselines measured in the same run):
Rates are given by wall clock and per CPU second (this process and its workers): the machine is shared,
and the CPU-time rates, which other users' load does not inflate, are the ones held to the targets.
  * 2-D map of the gear pair, N x N over omega in [0.1, 2] x fe in [0, 0.5], 400 steps per period,
    300 transient + 100 recorded periods, maximal exponent over 300 periods (default N = 256):
    wall time and RK4 steps per second per core, against the 1-D Lyapunov sweep (the same kernel,
    same settings, same workers); target: the map's per-core rate >= 90 % of the sweep's;
  * the same map on a Dask LocalCluster of as many workers: throughput >= 0.9x the pool's;
  * the rattle map of the NASA spur pair (msg_configs/gears/nasa_spur.yaml), rpm in [2000, 20000] x torque
    in [5, 40] N m, 4 initial conditions per cell, the map's default settings, G x G cells (default 32) on
    the pool: cells per CPU second and the 128 x 128 map's time on 2 cores at that rate (target <= 60 s);
  * peak memory (RSS of the coordinating process and of the largest worker) of a small and a
    1024 x 1024 map at reduced steps: must not grow with the map's size;
  * basins of attraction, 200 x 200 initial conditions at omega = 0.65 (<= 5 s), against the same
    without early stopping and against fixed-length runs (300 + 100 periods, timed on a subset);
  * global continuation, 200 values of omega x 64 initial conditions, up and down (<= 10 s).

Usage: python bench/bench_attractors.py [--size 256] [--gear-size 32] [--memory-sizes 128 1024] [--skip-dask]
       [--maps-only] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gear_sim.analysis.attractors import Box
from gear_sim.analysis.basins import basins_of_attraction
from gear_sim.analysis.continuation import global_continuation
from gear_sim.analysis.maps import MapSettings, parameter_map
from gear_sim.analysis.orbit import SweepSettings
from gear_sim.analysis.sweep import run_sweep
from gear_sim.execution import Backend, default_workers
from gear_sim.model import GEAR_PAIR

N, TRANS, REC, LYAP = 400, 300, 100, 300
BOX = Box((-3.0, -3.0), (3.0, 3.0))

_MEMORY_PROBE = r'''
import json, resource, sys, tempfile, time
import numpy as np
from gear_sim.analysis.maps import MapSettings, parameter_map
from gear_sim.analysis.orbit import SweepSettings
from gear_sim.execution import Backend
from gear_sim.model import GEAR_PAIR
n, workers = int(sys.argv[1]), int(sys.argv[2])
st = MapSettings(sweep=SweepSettings(8, 2, 1, 2), n_ics=0)
t0 = time.perf_counter()
with tempfile.TemporaryDirectory() as d:
    m = parameter_map(GEAR_PAIR, "omega", np.linspace(0.1, 2.0, n), "fe", np.linspace(0.0, 0.5, n), folder=d,
                      settings=st, backend=Backend("pool", workers=workers))
    assert np.asarray(m.max_exponent).shape == (n, n)
print(json.dumps(dict(n=n, wall=time.perf_counter() - t0,
                      main_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      worker_mb=resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)))
'''


def cpu_seconds() -> float:
    """CPU time of this process and of its finished children (pool workers, a LocalCluster's processes)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


class Timed:
    """Wall and CPU seconds of a block (the CPU time does not count what other users' processes took)."""

    def __enter__(self) -> "Timed":
        self.w0, self.c0 = time.perf_counter(), cpu_seconds()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall, self.cpu = time.perf_counter() - self.w0, cpu_seconds() - self.c0


def map_run(size: int, backend: Backend, ics: int, folder: str) -> tuple[Timed, int]:
    st = MapSettings(sweep=SweepSettings(N, TRANS, REC, LYAP), n_ics=ics)
    with Timed() as t:
        m = parameter_map(GEAR_PAIR, "omega", np.linspace(0.1, 2.0, size), "fe", np.linspace(0.0, 0.5, size),
                          folder=folder, settings=st, backend=backend, restart=True)
    return t, m.rk4_steps


GEAR_FILE = Path(__file__).resolve().parents[1] / "msg_configs" / "gears" / "nasa_spur.yaml"
#: the rattle map's axes: pinion speed (rpm) and input torque (N m)
GEAR_RPM, GEAR_TORQUE = (2000.0, 20000.0), (5.0, 40.0)
GEAR_TARGET_CELLS, GEAR_TARGET_S = 128 * 128, 60.0


def gear_map_run(size: int, backend: Backend, folder: str) -> Timed:
    """The rpm x torque map of the NASA spur pair, size x size cells, 4 initial conditions per cell."""
    from gear_sim.gearpair import load_gear_pair
    pair = load_gear_pair(GEAR_FILE)
    w = pair.omega_at(np.linspace(*GEAR_RPM, size))
    fav = pair.fav_at(np.linspace(*GEAR_TORQUE, size))
    with Timed() as t:
        parameter_map(GEAR_PAIR, "omega", w, "fav", fav, folder=folder, base=pair.params_at(),
                      settings=MapSettings(n_ics=4), backend=backend, restart=True)
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256, help="map side (default 256)")
    ap.add_argument("--gear-size", type=int, default=32, help="side of the rpm x torque map (default 32; 0: none)")
    ap.add_argument("--memory-sizes", type=int, nargs=2, default=[128, 1024])
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--maps-only", action="store_true", help="only the maps (no memory, basins or continuation)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    workers = default_workers()
    res: dict = dict(workers=workers)
    print(f"machine: {os.cpu_count()} CPUs, workers {workers}, load average {os.getloadavg()[0]:.2f} "
          f"(shared with other users: rates vary with their load)")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        map_run(4, Backend("serial"), 2, d)
    basins_of_attraction(GEAR_PAIR, dict(omega=0.65), box=BOX, shape=(4, 4), backend=Backend("serial"))
    print(f"kernel load/compile: {time.perf_counter() - t0:.2f} s")

    # 1-D baseline: the Lyapunov sweep kernel, same settings, on the same workers, before and after the map.
    # The machine is shared: wall-clock rates swing with the other users' load, so every rate is given per
    # CPU second (this process and its workers) as well, and the targets are judged on those.
    omegas = np.linspace(0.1, 2.0, 1024)
    P = GEAR_PAIR.param_grid("omega", omegas)
    X0 = np.tile(GEAR_PAIR.default_x0, (len(P), 1))
    sweep_steps = len(P) * N * (TRANS + LYAP)

    def sweep_now() -> Timed:
        with Timed() as t:
            run_sweep(GEAR_PAIR, "poincare_lyapunov", P, X0, (N, TRANS, REC, LYAP), workers=workers)
        print(f"1-D Lyapunov sweep ({len(P)} values, {N} steps/period, {TRANS} + {LYAP} periods) on {workers} "
              f"workers: {t.wall:.2f} s wall, {sweep_steps / t.wall / workers:,.0f} RK4 steps/s per core by wall, "
              f"{sweep_steps / t.cpu:,.0f} per CPU second (load average {os.getloadavg()[0]:.2f})")
        return t

    sweeps = [sweep_now()]
    n = args.size
    with tempfile.TemporaryDirectory() as d0, tempfile.TemporaryDirectory() as d, \
            tempfile.TemporaryDirectory() as d2, tempfile.TemporaryDirectory() as dd:
        t0, steps0 = map_run(n, Backend("pool", workers=workers), 0, d0)
        sweeps.append(sweep_now())
        sweep_cpu_rate = sweep_steps * 2 / sum(t.cpu for t in sweeps)
        sweep_wall_rate = sweep_steps * 2 / sum(t.wall for t in sweeps) / workers
        print(f"2-D map {n} x {n} (omega x fe), class + exponent only: {t0.wall:.2f} s wall, {steps0:,} RK4 steps, "
              f"{steps0 / t0.wall / workers:,.0f} steps/s per core by wall "
              f"({100 * steps0 / t0.wall / workers / sweep_wall_rate:.1f} % of the sweeps'), "
              f"{steps0 / t0.cpu:,.0f} per CPU second = {100 * steps0 / t0.cpu / sweep_cpu_rate:.1f} % of the "
              f"sweeps' (target >= 90 %)")
        res.update(sweep_cpu_rate=sweep_cpu_rate, sweep_wall_rate=sweep_wall_rate, map_size=n, map_wall_s=t0.wall,
                   map_cpu_s=t0.cpu, map_steps=steps0, map_rate_ratio=steps0 / t0.cpu / sweep_cpu_rate)
        # pool, Dask, pool again: the Dask run is compared with the mean of the two pool runs around it
        t1, steps = map_run(n, Backend("pool", workers=workers), 4, d)
        print(f"2-D map {n} x {n} with 4 initial conditions per cell counting attractors: {t1.wall:.2f} s wall, "
              f"{steps:,} RK4 steps, {steps / t1.cpu:,.0f} per CPU second "
              f"= {100 * steps / t1.cpu / sweep_cpu_rate:.1f} % of the sweeps'")
        res.update(map_ics_wall_s=t1.wall, map_ics_cpu_s=t1.cpu, map_ics_steps=steps)
        if not args.skip_dask:
            td, dsteps = map_run(n, Backend("dask", workers=workers, scheduler="local"), 4, dd)
            assert dsteps == steps, (dsteps, steps)
            t2, _ = map_run(n, Backend("pool", workers=workers), 4, d2)
            pool_wall, pool_cpu = 0.5 * (t1.wall + t2.wall), 0.5 * (t1.cpu + t2.cpu)
            print(f"same map on a Dask LocalCluster of {workers} workers (start-up included): {td.wall:.2f} s wall, "
                  f"{td.cpu:.1f} CPU s; pool {t1.wall:.2f} s / {t1.cpu:.1f} CPU s before and {t2.wall:.2f} s / "
                  f"{t2.cpu:.1f} CPU s after -> Dask throughput {pool_wall / td.wall:.2f}x the pool's by wall, "
                  f"{pool_cpu / td.cpu:.2f}x per CPU second (target >= 0.9x)")
            res.update(dask_wall_s=td.wall, dask_cpu_s=td.cpu, pool_after_wall_s=t2.wall,
                       dask_vs_pool_wall=pool_wall / td.wall, dask_vs_pool=pool_cpu / td.cpu)

    if args.gear_size:
        g = args.gear_size
        with tempfile.TemporaryDirectory() as d:
            tg = gear_map_run(g, Backend("pool", workers=workers), d)
        rate = g * g / tg.cpu
        est = GEAR_TARGET_CELLS / rate / 2
        print(f"rattle map of nasa_spur, {g} x {g} (rpm {GEAR_RPM[0]:g}-{GEAR_RPM[1]:g} x torque {GEAR_TORQUE[0]:g}-"
              f"{GEAR_TORQUE[1]:g} N m, --ics 4) on {workers} workers: {tg.wall:.2f} s wall, {tg.cpu:.1f} CPU s, "
              f"{rate:.1f} cells per CPU second -> 128 x 128 on 2 cores: {est:.1f} s (target <= {GEAR_TARGET_S:g} s)")
        res.update(gear_map_size=g, gear_map_wall_s=tg.wall, gear_map_cpu_s=tg.cpu, gear_map_cells_per_cpu_s=rate,
                   gear_map_128_on_2_cores_s=est)

    if args.maps_only:
        ok = res["map_rate_ratio"] >= 0.9 and (args.skip_dask or res["dask_vs_pool"] >= 0.9) and (
            not args.gear_size or res["gear_map_128_on_2_cores_s"] <= GEAR_TARGET_S)
        print("map targets met" if ok else "MAP TARGETS NOT MET")
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2))
        return 0
    mem = []
    for size in args.memory_sizes:
        out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(size), str(workers)], capture_output=True,
                             text=True, env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
        if out.returncode:
            print(out.stderr[-3000:])
            return 1
        mem.append(json.loads(out.stdout.strip().splitlines()[-1]))
        m = mem[-1]
        print(f"memory: {size} x {size} map (8 steps/period, 2 + 2 periods, reduced steps): {m['wall']:.1f} s, "
              f"peak RSS coordinator {m['main_mb']:.0f} MB, largest worker {m['worker_mb']:.0f} MB")
    grow = mem[-1]["main_mb"] - mem[0]["main_mb"]
    cells = args.memory_sizes[1] ** 2 / args.memory_sizes[0] ** 2
    print(f"memory: {cells:.0f}x the cells -> coordinator peak +{grow:.0f} MB, worker peak "
          f"{mem[-1]['worker_mb'] - mem[0]['worker_mb']:+.0f} MB")
    res.update(memory=mem)

    def best_of_two(fn):
        walls, out = [], None
        for _ in range(2):
            t0 = time.perf_counter()
            out = fn()
            walls.append(time.perf_counter() - t0)
        return min(walls), out

    bw, b = best_of_two(lambda: basins_of_attraction(GEAR_PAIR, dict(omega=0.65), box=BOX, shape=(200, 200),
                                                     backend=Backend("pool", workers=workers)))
    bw2, b2 = best_of_two(lambda: basins_of_attraction(GEAR_PAIR, dict(omega=0.65), box=BOX, shape=(200, 200),
                                                       early_stopping=False, backend=Backend("pool", workers=workers)))
    g1, g2 = BOX.grid((200, 200))
    X = np.column_stack([np.tile(g1, 200), np.repeat(g2, 200)])[::20]
    t0 = time.perf_counter()
    run_sweep(GEAR_PAIR, "poincare", np.tile(GEAR_PAIR.param_vector(dict(omega=0.65)), (len(X), 1)), X,
              (N, TRANS, REC), workers=workers)
    fixed = (time.perf_counter() - t0) * 20
    agree = float(np.mean(b.labels == b2.labels))
    print(f"basins 200 x 200 at omega = 0.65 (best of 2): {bw:.2f} s with early stopping (target <= 5 s; "
          f"{b.periods_used.mean():.1f} periods per trajectory, {len(b.attractors)} attractors); "
          f"{bw2:.2f} s without the pilot's captures ({b2.periods_used.mean():.1f} periods; labels agree on "
          f"{100 * agree:.2f} %); fixed-length {TRANS}+{REC} periods: ~{fixed:.1f} s (timed on 1/20 of the grid) "
          f"-> {fixed / bw:.0f}x")
    res.update(basins_wall_s=bw, basins_no_capture_wall_s=bw2, basins_fixed_length_est_s=fixed, basins_agree=agree)

    cw, r = best_of_two(lambda: global_continuation(GEAR_PAIR, "omega", np.linspace(0.1, 2.0, 200), box=BOX,
                                                    n_ics=64, backend=Backend("pool", workers=workers)))
    print(f"continuation 200 values of omega x 64 initial conditions, up and down: {cw:.2f} s, best of 2 "
          f"(target <= 10 s)")
    for d, t in r.tables().items():
        for e in t.events:
            if e.kind == "motions coexist" and "in mesh" in e.text:
                print(f"  {d}: {e.text}")
    res.update(continuation_wall_s=cw)
    ok = (res["map_rate_ratio"] >= 0.9 and bw <= 5 and cw <= 10
          and (args.skip_dask or res["dask_vs_pool"] >= 0.9)
          and (not args.gear_size or res["gear_map_128_on_2_cores_s"] <= GEAR_TARGET_S))
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    print("targets met" if ok else "TARGETS NOT MET")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
