"""Benchmark of the table-driven gear pair against the cosine kernel, in the same run.

Reports ns per RK4 step per core (CPU time of this process) of
  * the batched section kernel (``poincare``, what the sweeps, maps and Lyapunov runs use), over
    300 transient + 100 recorded periods of 400 steps, 16 lanes, and
  * the dense trajectory kernel (``trajectory``, one lane, 400 periods),
for the built-in cosine gear pair and for tables: the Fourier form with 1, 16 and 32 harmonics and the
resampled form (periodic spline) on 64 points, the stiffness table the square wave of a contact ratio
of 1.6 (the cosine for the 1-harmonic form), the STE a cosine.  Both kernels tabulate the forcing once
per period, so a table costs its tabulation (once per period and lane) and nothing per step.
Target: a kernel with a table <= 1.5x the cosine kernel's ns per step.

Usage: python bench/bench_tables.py [--json out.json] [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from gear_sim.kernels import kernels_for
from gear_sim.mesh import MeshTable, mesh_model
from gear_sim.model import GEAR_PAIR

N, TRANS, REC, LANES = 400, 300, 100, 16  # the settings of bench_sweep.py and the sweep verbs
TRAJ_PERIODS = 400


def square_wave(ratio: float = 1.6, n: int = 200) -> MeshTable:
    """Stiffness of a contact ratio ``ratio``: two pairs in mesh for (ratio - 1) of the cycle, one otherwise."""
    phase = np.arange(n) / n
    return MeshTable(path="<square wave>", kind="stiffness", phase=phase,
                     values=np.where(phase < ratio - 1.0, 2.0, 1.0))


def cosine(amplitude: float, kind: str, n: int = 128) -> MeshTable:
    phase = np.arange(n) / n
    return MeshTable(path="<cosine>", kind=kind, phase=phase,
                     values=(1.0 if kind == "stiffness" else 0.0) + amplitude * np.cos(2 * np.pi * phase))


def interleaved_best(fns: list, repeat: int) -> list[float]:
    """Best CPU time of each function over ``repeat`` rounds, the functions taking turns within a round
    (CPU time, not wall time, and taking turns: the machine is shared, and its load changes)."""
    for fn in fns:
        fn()  # compile or load, and warm
    best = [np.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - t0)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    ste = cosine(0.25, "ste")
    cases = [("cosine (gear_pair)", GEAR_PAIR, GEAR_PAIR.param_vector())]
    for label, m in (("Fourier, 1 harmonic (cosine table)", mesh_model(cosine(0.06, "stiffness"), ste, harmonics=1)),
                     ("Fourier, 16 harmonics", mesh_model(square_wave(), ste, harmonics=16)),
                     ("Fourier, 32 harmonics", mesh_model(square_wave(), ste, harmonics=32)),
                     ("spline, 64 points", mesh_model(square_wave(), ste, points=64))):
        cases.append((label, m.system, m.param_vector()))
    omegas = np.linspace(0.5, 1.9, LANES)
    section, dense = [], []
    for label, system, p in cases:
        K = kernels_for(system)
        P = np.tile(p, (LANES, 1))
        P[:, system.frequency_index] = omegas
        X0 = np.tile([1.2, 0.0], (LANES, 1))
        section.append(lambda K=K, P=P, X0=X0: K.poincare(P, X0, N, TRANS, REC))
        dense.append(lambda K=K, p=p: K.trajectory(p, np.array([1.2, 0.0]), N, 0, TRAJ_PERIODS))
    sec = interleaved_best(section, args.repeat)
    traj = interleaved_best(dense, args.repeat)
    rows = [dict(case=label, section_ns=s_ / (LANES * N * (TRANS + REC)) * 1e9,
                 trajectory_ns=t_ / (N * TRAJ_PERIODS) * 1e9)
            for (label, _, _), s_, t_ in zip(cases, sec, traj)]
    base = rows[0]
    print(f"{'case':38s} {'section ns/step':>16s} {'ratio':>6s} {'trajectory ns/step':>19s} {'ratio':>6s}")
    ok = True
    for r in rows:
        r["section_ratio"] = r["section_ns"] / base["section_ns"]
        r["trajectory_ratio"] = r["trajectory_ns"] / base["trajectory_ns"]
        print(f"{r['case']:38s} {r['section_ns']:16.2f} {r['section_ratio']:6.2f} {r['trajectory_ns']:19.2f} "
              f"{r['trajectory_ratio']:6.2f}")
        ok &= r["section_ratio"] <= 1.5 and r["trajectory_ratio"] <= 1.5
    print("target (a kernel with a table <= 1.5x the cosine kernel): " + ("met" if ok else "NOT MET"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(rows=rows, load_average=os.getloadavg()[0]), fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
