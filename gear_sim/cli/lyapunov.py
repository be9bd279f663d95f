"""``gear-sim lyapunov``: Lyapunov exponents over a sweep, paper Fig. 3."""
from __future__ import annotations

import argparse
import csv
import time

import numpy as np

from gear_sim.analysis.lyapunov import lyapunov_sweep
from gear_sim.cli.common import output_dir, positive_int
from gear_sim.cli.sweepargs import add_sweep_arguments, backend_of, progress_for, resolve_system, sweep_values, write_json
from gear_sim.plotting import plot_lyapunov

DESCRIPTION = ("Maximal Lyapunov exponent (and the second one) from the tangent dynamics over a sweep "
               "(default: the paper's Fig. 3). Writes lyapunov.png, lyapunov.csv, lyapunov.npz in --out; "
               "prints the sum check (λ1 + λ2 = -2ξ for the gear pair).")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_sweep_arguments(p)
    p.add_argument("--periods", type=positive_int("--periods"), default=300,
                   help="forcing periods averaged after the transient (default 300)")


def run(args: argparse.Namespace) -> int:
    system, base = resolve_system(args)
    name, values = sweep_values(args, system)
    backend = backend_of(args)
    out = output_dir(args.out)
    bar, cb = progress_for(args, len(values), f"lyapunov over {name}")
    t0 = time.monotonic()
    d = lyapunov_sweep(system, name, values, base=base, x0=args.x0, steps_per_period=args.steps_per_period,
                       n_transient=args.transient, n_periods=args.periods, n_record=min(args.record, args.periods),
                       backend=backend, progress=cb)
    wall = time.monotonic() - t0
    plot_lyapunov(d, out / "lyapunov.png")
    d.save_npz(out / "lyapunov.npz")
    with open(out / "lyapunov.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([name, "lambda1", "lambda2", "sum"])
        for v, (l1, l2) in zip(values, d.exponents):
            w.writerow([f"{v:.10g}", f"{l1:.8g}", f"{l2:.8g}", f"{l1 + l2:.8g}"])
    expected = np.array([system.jacobian_trace(p) for p in d.params]) if system.jacobian_trace else None
    summary = {"wall_s": wall, "n": len(values), "lambda1_max": float(d.exponents[:, 0].max()),
               "chaotic_fraction": float(np.mean(d.exponents[:, 0] > 5e-3))}
    print(f"{len(values)} values of {name} in {wall:.2f} s; max λ1 = {summary['lambda1_max']:+.4f} "
          f"at {name} = {values[int(np.argmax(d.exponents[:, 0]))]:.4f}; "
          f"λ1 > 0.005 at {100 * summary['chaotic_fraction']:.1f}% of the values")
    if expected is not None:
        err = float(np.max(np.abs(d.exponents.sum(axis=1) - expected)))
        summary["sum_check_max_error"] = err
        print(f"sum check: max |λ1 + λ2 - trace| = {err:.2e}")
    write_json(out / "lyapunov.json", d.describe() | summary)
    print(f"wrote {out / 'lyapunov.png'}, {out / 'lyapunov.csv'}")
    return 0
