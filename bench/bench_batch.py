"""Benchmark of the batched compiled closed loop (gear_adrc.batch) against the Python ``simulate``.

Measured in the same run:

1. baseline: :func:`gear_adrc.closed_loop.simulate` (the Python step per sample) at band 4, the
   paper's gains, ``--py-samples`` samples: ns per closed-loop sample;
2. the batched loop in this process (one core): ``--lanes`` runs of ``--samples`` samples at the
   same settings: ns per closed-loop sample per run (10 RK4 substeps), and the ratio to 1;
   the first run is checked against ``simulate`` over the baseline's samples;
3. a speed axis, in this process: ``--omega-lanes`` runs (default 10 000) of ``--omega-samples``
   samples, all at one omega (1.6), each at its own omega (spread evenly over 0.5-2.0), and the five
   bands' omegas in turn: ns per sample per run of each, the best of ``--repeat`` rounds (the three in
   turn in each round), and their ratio (target: <= 100 ns with distinct omegas);
4. ``--loops`` closed loops (default 10 000, the five bands' omega in turn) of ``--samples``
   samples (default 30 000) on the process pool (``--workers``, default all CPUs): wall time;
5. with ``--tune``: ``gear-adrc tune`` over the five bands (its default settings): wall time.

The machine may be shared: the CPU that other processes used meanwhile is reported beside each
figure (from /proc/stat, 100 % = one core).  Targets: ratio >= 300, 10 000 loops of
30 000 samples <= 15 s, tune <= 120 s.  Writes the figures as JSON to ``--out``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if not os.environ.get("PYTHONPATH"):       # PYTHONPATH=/work/baseline: the same figures of another checkout
    sys.path.insert(0, str(REPO))

from gear_adrc.batch import lane_settings, run_lane_settings, simulate_batch  # noqa: E402
from gear_adrc.closed_loop import BAND_OMEGAS, simulate  # noqa: E402
from gear_adrc.config import ControllerConfig  # noqa: E402
from gear_sim.execution import Backend, default_workers  # noqa: E402
from gear_sim.params import GearParams  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def busy_seconds() -> float:
    """CPU seconds (all cores) the machine spent busy since boot."""
    f = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = f[3] + f[4]
    return (sum(f[:8]) - idle) / TICK


def own_seconds() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


class Meter:
    """Wall time of a block and the CPU the rest of the machine used meanwhile (in cores)."""

    def __enter__(self):
        self.w0, self.b0, self.o0 = time.perf_counter(), busy_seconds(), own_seconds()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.w0
        own = own_seconds() - self.o0
        self.cpu = own
        self.others = max(0.0, (busy_seconds() - self.b0 - own) / self.wall)
        return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--py-samples", type=int, default=3000)
    ap.add_argument("--lanes", type=int, default=256)
    ap.add_argument("--samples", type=int, default=30000)
    ap.add_argument("--omega-lanes", type=int, default=10000)
    ap.add_argument("--omega-samples", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the speed-axis runs (best of)")
    ap.add_argument("--loops", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--tune", action="store_true", help="also time gear-adrc tune (five bands)")
    ap.add_argument("--out", default="results/bench_batch.json")
    a = ap.parse_args(argv)

    plant = GearParams(omega=1.6)
    cfg = ControllerConfig()
    simulate(plant, cfg, 50)                                  # warm-up
    simulate_batch(plant, cfg, 50)                            # compile / load the cached kernel
    with Meter() as m_py:
        ref = simulate(plant, cfg, a.py_samples)
    ns_py = m_py.wall / (a.py_samples + 1) * 1e9

    with Meter() as m_b:
        res = simulate_batch(plant, [cfg] * a.lanes, a.samples, settle_time=100.0)
    ns_b = m_b.wall / (a.lanes * (a.samples + 1)) * 1e9
    check = simulate_batch(plant, cfg, a.py_samples, record=True)
    dev = float(np.max(np.abs(check.traces[0] - ref.table())))

    n_om = a.omega_samples                                    # the kernel's time (the lanes' settings built before)
    simulate_batch([GearParams(omega=w) for w in (0.7, 1.9)], cfg, 20)
    axes = {"one": lane_settings([plant] * a.omega_lanes, cfg),
            "many": lane_settings([GearParams(omega=float(w)) for w in np.linspace(0.5, 2.0, a.omega_lanes)], cfg),
            "bands": lane_settings([GearParams(omega=float(BAND_OMEGAS[i % 5])) for i in range(a.omega_lanes)], cfg)}
    best: dict[str, Meter] = {}
    for _ in range(max(1, a.repeat)):
        for key, lanes in axes.items():
            with Meter() as m:
                run_lane_settings(lanes, n_om, settle_time=0.0)
            if key not in best or m.cpu < best[key].cpu:
                best[key] = m
    m_one, m_many, m_bands = best["one"], best["many"], best["bands"]
    per = a.omega_lanes * (n_om + 1) / 1e9
    ns_one, ns_many = m_one.wall / per, m_many.wall / per
    cpu_one, cpu_many = m_one.cpu / per, m_many.cpu / per      # this process's CPU time: steadier when shared
    cpu_bands = m_bands.cpu / per

    workers = a.workers or default_workers()
    omegas = np.array([BAND_OMEGAS[i % 5] for i in range(a.loops)])
    plants = [GearParams(omega=float(w)) for w in omegas]
    with Meter() as m_l:
        big = simulate_batch(plants, cfg, a.samples, settle_time=100.0, backend=Backend("pool", workers=workers))
    assert len(big) == a.loops

    fig = dict(python_ns_per_sample=ns_py, python_others_cores=m_py.others,
               batch_ns_per_sample_per_run=ns_b, batch_lanes=a.lanes, batch_samples=a.samples,
               batch_others_cores=m_b.others, ratio=ns_py / ns_b, batch_vs_simulate_max_abs=dev,
               omega_lanes=a.omega_lanes, omega_samples=n_om, shared_omega_ns_per_sample_per_run=ns_one,
               shared_omega_others_cores=m_one.others, distinct_omega_ns_per_sample_per_run=ns_many,
               distinct_omega_others_cores=m_many.others, distinct_over_shared=ns_many / ns_one,
               shared_omega_cpu_ns_per_sample_per_run=cpu_one, distinct_omega_cpu_ns_per_sample_per_run=cpu_many,
               bands_cpu_ns_per_sample_per_run=cpu_bands, omega_repeat=a.repeat,
               loops=a.loops, loop_samples=a.samples, workers=workers, loops_wall_s=m_l.wall,
               loops_others_cores=m_l.others, loops_ns_per_sample_per_run_per_worker=
               m_l.wall * workers / (a.loops * (a.samples + 1)) * 1e9,
               loops_in_mesh=int(np.count_nonzero(big.in_mesh)))
    if a.tune:
        out_dir = Path(a.out).parent / "bench_tune"
        with Meter() as m_t:
            rc = subprocess.run([sys.executable, "-m", "gear_loop.cli.adrc", "tune", "--out", str(out_dir),
                                 "--quiet"], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                                capture_output=True, text=True)
        fig.update(tune_wall_s=m_t.wall, tune_exit=rc.returncode, tune_others_cores=m_t.others)
        print(rc.stdout[-3000:])

    print(f"code: {Path(sys.modules['gear_adrc.batch'].__file__).parents[1]}")
    print(f"python simulate        : {ns_py:10.0f} ns per sample            (others used {m_py.others:.2f} cores)")
    print(f"batched, 1 process     : {ns_b:10.1f} ns per sample per run    ({a.lanes} runs x {a.samples} samples, "
          f"others used {m_b.others:.2f} cores)")
    print(f"  ratio                : {ns_py / ns_b:10.0f} x   [{'ok' if ns_py / ns_b >= 300 else 'NO'}] target >= 300 x")
    print(f"  max |batch - simulate| over {a.py_samples} samples: {dev:.3g}")
    print(f"{a.omega_lanes} runs x {n_om} samples, one omega : {ns_one:8.1f} ns per sample per run "
          f"({cpu_one:.1f} ns CPU; others used {m_one.others:.2f} cores)")
    print(f"{a.omega_lanes} runs x {n_om} samples, own omegas: {ns_many:8.1f} ns per sample per run "
          f"[{'ok' if ns_many <= 100 else 'NO'}] target <= 100 ns  ({cpu_many:.1f} ns CPU; others used "
          f"{m_many.others:.2f} cores)")
    print(f"{a.omega_lanes} runs x {n_om} samples, the five bands: {cpu_bands:8.1f} ns CPU per sample per run")
    print(f"  own omegas / one omega: {ns_many / ns_one:6.2f}  (CPU: {cpu_many / cpu_one:.2f}; best of {a.repeat})")
    print(f"{a.loops} loops x {a.samples} samples on {workers} workers: {m_l.wall:.2f} s wall "
          f"[{'ok' if m_l.wall <= 15 else 'NO'}] target <= 15 s  (others used {m_l.others:.2f} cores; "
          f"{fig['loops_ns_per_sample_per_run_per_worker']:.1f} ns per sample per run per worker; "
          f"{fig['loops_in_mesh']} in mesh)")
    if a.tune:
        print(f"gear-adrc tune (5 bands): {fig['tune_wall_s']:.1f} s wall, exit {fig['tune_exit']} "
              f"[{'ok' if fig['tune_wall_s'] <= 120 else 'NO'}] target <= 120 s (others used {m_t.others:.2f} cores)")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(fig, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
