"""What should the plant do when controls stop arriving?  Measured, offline, per band.

The real-time plant may reach a tick without the control for that sample (late or lost).
This bench runs the closed loop (GearPlant + Controller, the paper's gains, the observer
told the input the plant really applied, as the controller node is through
gear/plant_state) and injects gaps: every ``--every`` samples, the next L controls do not
arrive.  During a gap the plant applies, by policy:

- ``hold``: the last control received (zero-order hold of a stale value);
- ``zero``: no control at once (the fail-safe);
- ``decay``: the last control, decaying as exp(-(samples since) / tau), tau = 10 samples.

It prints, for gap lengths 1 .. 1000 samples, the controlled window's time in mesh, the
tooth separations per 1000 samples and the peak-to-peak of u, in every band.  The numbers
justify the plant node's policy (docs/ros.md, "Missing controls").

    python bench/bench_gaps.py [--samples 30000] [--every 600]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gear_adrc.config import ControllerConfig  # noqa: E402
from gear_adrc.controller import Controller  # noqa: E402
from gear_sim.params import GearParams  # noqa: E402
from gear_sim.plant import GearPlant  # noqa: E402

BANDS = {"band 1": 0.5, "band 2": 1.0, "band 3": 1.6, "band 4": 1.8, "band 5": 2.0}
POLICIES = ("hold", "decay", "zero")
GAPS = (1, 3, 10, 30, 100, 300, 1000)
TAU = 10.0
ON, SETTLE = 50.0, 150.0  # control on at t = 50; the window starts at t = 150


def run(omega: float, policy: str, gap: int, n: int, every: int) -> dict[str, float]:
    plant = GearPlant(GearParams(omega=omega))
    ctl = Controller(ControllerConfig(enable_time=ON))
    h = ctl.config.h
    k_on = int(round(SETTLE / h))
    applied = None
    held = 0.0
    u = np.empty(n)
    for k in range(n):
        y = plant.measure()
        v = ctl.step(y, applied)
        in_gap = k > k_on and gap > 0 and (k - k_on) % every < gap
        if in_gap:
            since = (k - k_on) % every + 1
            if policy == "hold":
                a = held
            elif policy == "zero":
                a = 0.0
            else:
                a = held * math.exp(-since / TAU)
        else:
            a = v
            held = v
        plant.step(a)
        applied = plant.v_applied
        u[k] = plant.x1
    w = u[k_on:]
    mesh = float(np.mean(w > 1.0))
    seps = int(np.count_nonzero((w[:-1] > 1.0) & (w[1:] <= 1.0)))
    return {"mesh": mesh, "seps_per_1000": 1000.0 * seps / len(w), "ptp": float(np.ptp(w))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=30000)
    ap.add_argument("--every", type=int, default=1500, help="samples between the starts of two gaps")
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    print(f"closed loop, {args.samples} samples (h = 0.01), control on at t = {ON:g}, window from t = {SETTLE:g};"
          f" a gap of L missing controls every {args.every} samples")
    print(f"{'':8s} {'L':>5s} " + " ".join(f"{p + ': mesh  sep/1k    ptp':>26s}" for p in POLICIES))
    for band, omega in BANDS.items():
        base = run(omega, "hold", 0, args.samples, args.every)
        print(f"{band:8s} {'0':>5s} " + " ".join(f"{base['mesh'] * 100:10.1f}% {base['seps_per_1000']:6.2f} "
                                                  f"{base['ptp']:7.3f}" for _ in POLICIES))
        for gap in GAPS:
            if gap >= args.every:
                continue
            cells = []
            for pol in POLICIES:
                r = run(omega, pol, gap, args.samples, args.every)
                cells.append(f"{r['mesh'] * 100:10.1f}% {r['seps_per_1000']:6.2f} {r['ptp']:7.3f}")
            print(f"{band:8s} {gap:5d} " + " ".join(cells), flush=True)
    print(f"({time.monotonic() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
