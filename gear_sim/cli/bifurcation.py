"""``gear-sim bifurcation``: the bifurcation (orbit) diagram, paper Fig. 2."""
from __future__ import annotations

import argparse
import time

from gear_sim.analysis.orbit import orbit_diagram
from gear_sim.cli.common import output_dir
from gear_sim.cli.sweepargs import add_sweep_arguments, backend_of, progress_for, resolve_system, sweep_values, write_json
from gear_sim.plotting import plot_orbit_diagram

DESCRIPTION = ("Bifurcation diagram: stroboscopic section u(nT) after the transient over a parameter sweep "
               "(default: the paper's Fig. 2, omega in [0.1, 2], 1000 values). Writes bifurcation.png, "
               "bifurcation.npz, bifurcation.csv and bifurcation.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_sweep_arguments(p)
    p.add_argument("--lyapunov", action="store_true", help="also compute the maximal Lyapunov exponent (panel below)")
    p.add_argument("--periods", type=int, default=300, help="periods averaged for the exponents (with --lyapunov)")


def run(args: argparse.Namespace) -> int:
    system, base = resolve_system(args)
    name, values = sweep_values(args, system)
    backend = backend_of(args)
    out = output_dir(args.out)
    bar, cb = progress_for(args, len(values), f"bifurcation over {name}")
    t0 = time.monotonic()
    d = orbit_diagram(system, name, values, base=base, x0=args.x0, steps_per_period=args.steps_per_period,
                      n_transient=args.transient, n_record=args.record, lyapunov=args.lyapunov,
                      n_lyap=max(args.periods, args.record), backend=backend, progress=cb)
    wall = time.monotonic() - t0
    png = plot_orbit_diagram(d, out / "bifurcation.png")
    d.save_npz(out / "bifurcation.npz")
    d.save_csv(out / "bifurcation.csv")
    write_json(out / "bifurcation.json", d.describe() | {"wall_s": wall, "base": base})
    print(f"{len(values)} values of {name} in [{values[0]:g}, {values[-1]:g}] in {wall:.2f} s")
    print(f"wrote {png}, {out / 'bifurcation.npz'}, {out / 'bifurcation.csv'}")
    return 0
