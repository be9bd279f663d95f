"""``gear-sim lyapunov``: Lyapunov exponents over a sweep, paper Fig. 3."""
from __future__ import annotations

import argparse

import numpy as np

from gear_sim.analysis.table import write_table
from gear_sim.cli.sweepargs import add_lyapunov_arguments, sweep_of, timed_lyapunov_sweep, write_json
from gear_sim.plotting import plot_lyapunov

DESCRIPTION = ("Maximal Lyapunov exponent (and the second one) from the tangent dynamics over a sweep "
               "(default: the paper's Fig. 3). Writes lyapunov.png, lyapunov.csv (or .parquet), lyapunov.npz "
               "in --out; prints the sum check (λ1 + λ2 = -2ξ for the gear pair).")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_lyapunov_arguments(p, "forcing periods averaged after the transient")


def run(args: argparse.Namespace) -> int:
    s = sweep_of(args)
    system, name, values, out = s.system, s.name, s.values, s.out
    d, wall = timed_lyapunov_sweep(args, s, "lyapunov")
    if args.figures:
        plot_lyapunov(s.view(d), out / "lyapunov.png")
    d.save_npz(out / "lyapunov.npz")
    table = write_table(out / "lyapunov", s.columns(d.exponent_table()), args.format)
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
    write_json(out / "lyapunov.json", d.describe() | summary | s.meta())
    print(f"wrote {out / 'lyapunov.png' if args.figures else out / 'lyapunov.npz'}, {table}")
    return 0
