"""``gear-sim basins``: basins of attraction over (u0, u0') at one parameter set, with basin fractions."""
from __future__ import annotations

import argparse
import time

from gear_sim.analysis.basins import DEFAULT_PILOT, attractor_row, basins_of_attraction
from gear_sim.analysis.table import write_rows, write_table
from gear_sim.cli.attractorargs import (add_search_arguments, add_system_arguments, box_of, resolve_params,
                                        settings_of)
from gear_sim.cli.gearargs import gear_context
from gear_sim.cli.common import output_dir, positive_int
from gear_sim.cli.sweepargs import add_output_arguments, progress_for, write_json
from gear_sim.execution import backend_from_args
from gear_sim.plotting import plot_basins

DESCRIPTION = ("Basins of attraction: the attractor of every initial condition of an N1 x N2 grid over "
               "(u0, u0'), found on the stroboscopic map with early stopping, and the basin fractions with "
               "their sampling error. Writes basins.png, basins.npz, basins.csv, attractors.csv (or "
               ".parquet) and basins.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_system_arguments(p, gear_axes=False)
    p.add_argument("--grid", type=positive_int("--grid", 2), nargs=2, default=[200, 200], metavar=("N1", "N2"),
                   help="initial conditions along u0 and u0' (default 200 200; each >= 2)")
    p.add_argument("--pilot", type=positive_int("--pilot", 0), default=DEFAULT_PILOT,
                   help=f"initial conditions of the pilot run that finds the attractors first (default {DEFAULT_PILOT})")
    p.add_argument("--no-early-stopping", action="store_true",
                   help="no pilot and no captures: every trajectory runs until its own cycle or set is identified")
    add_search_arguments(p)
    add_output_arguments(p)


def run(args: argparse.Namespace) -> int:
    system, base = resolve_params(args)
    box = box_of(args)
    settings = settings_of(args)
    backend = backend_from_args(args)
    out = output_dir(args.out)
    n1, n2 = args.grid
    pilot = 0 if args.no_early_stopping else min(args.pilot, n1 * n2)
    cb = progress_for(args, n1 * n2 + pilot, "basins")
    t0 = time.monotonic()
    b = basins_of_attraction(system, base, box=box, shape=(n1, n2), settings=settings, pilot=pilot,
                             early_stopping=not args.no_early_stopping, backend=backend, progress=cb)
    wall = time.monotonic() - t0
    print(f"{n1} x {n2} initial conditions of {system.name} in {wall:.2f} s "
          f"({b.rk4_steps:,} RK4 steps, {b.periods_used.mean():.1f} periods per trajectory on average)")
    for a in b.attractors:
        r = attractor_row(a, b.fractions)
        print(f"  attractor {a.id}: {a.label:<40s} λ1 = {r['max_exponent']:+.4f}  basin fraction "
              f"{r['fraction']:.4f} ± {r['stderr']:.4f}  at ({r['x1']:.4f}, {r['x2']:.4f})")
    if b.fractions.diverged or b.fractions.unresolved:
        print(f"  diverged {b.fractions.diverged:.4f}, unresolved {b.fractions.unresolved:.4f}")
    if args.figures:
        plot_basins(b, out / "basins.png")
    b.save_npz(out / "basins.npz")
    grid = write_table(out / "basins", b.table(), args.format)
    atts = write_rows(out / "attractors", [attractor_row(a, b.fractions) for a in b.attractors], args.format)
    gear = gear_context(args, system.name)
    write_json(out / "basins.json", b.describe() | {"wall_s": wall, "backend": backend.describe()}
               | ({"gear": gear.describe()} if gear else {}))
    print(f"wrote {str(out / 'basins.png') + ', ' if args.figures else ''}{out / 'basins.npz'}, "
          f"{grid}, {atts}")
    return 0
