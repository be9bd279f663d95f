"""``gear-sim bifurcation``: the bifurcation (orbit) diagram, paper Fig. 2."""
from __future__ import annotations

import argparse
import time

from gear_sim.analysis.orbit import orbit_diagram
from gear_sim.analysis.table import write_table
from gear_sim.cli.sweepargs import add_sweep_arguments, progress_for, sweep_of, write_json
from gear_sim.plotting import plot_orbit_diagram

DESCRIPTION = ("Bifurcation diagram: stroboscopic section u(nT) after the transient over a parameter sweep "
               "(default: the paper's Fig. 2, omega in [0.1, 2], 1000 values). Writes bifurcation.png, "
               "bifurcation.npz, bifurcation.csv (or .parquet) and bifurcation.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_sweep_arguments(p)
    p.add_argument("--lyapunov", action="store_true", help="also compute the maximal Lyapunov exponent (panel below)")
    p.add_argument("--periods", type=int, default=300, help="periods averaged for the exponents (with --lyapunov)")


def run(args: argparse.Namespace) -> int:
    s = sweep_of(args)
    name, values, out = s.name, s.values, s.out
    cb = progress_for(args, len(values), f"bifurcation over {name}")
    t0 = time.monotonic()
    d = orbit_diagram(s.system, name, values, base=s.base, x0=args.x0, steps_per_period=args.steps_per_period,
                      n_transient=args.transient, n_record=args.record, lyapunov=args.lyapunov,
                      n_lyap=max(args.periods, args.record), backend=s.backend, progress=cb)
    wall = time.monotonic() - t0
    png = plot_orbit_diagram(s.view(d), out / "bifurcation.png") if args.figures else None
    d.save_npz(out / "bifurcation.npz")
    table = write_table(out / "bifurcation", s.columns(d.table()), args.format)
    write_json(out / "bifurcation.json", d.describe() | {"wall_s": wall} | s.meta())
    print(f"{len(values)} values of {name} in [{values[0]:g}, {values[-1]:g}] in {wall:.2f} s")
    print(f"wrote {', '.join(str(f) for f in (png, out / 'bifurcation.npz', table) if f)}")
    return 0
