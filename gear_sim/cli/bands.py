"""``gear-sim bands``: classify a sweep and find the band edges (the paper's five bands)."""
from __future__ import annotations

import argparse
import time

from gear_sim.analysis.bands import band_table
from gear_sim.analysis.table import write_table
from gear_sim.cli.common import positive_int
from gear_sim.cli.sweepargs import add_lyapunov_arguments, sweep_of, timed_lyapunov_sweep, write_json
from gear_sim.plotting import plot_lyapunov, plot_orbit_diagram

DESCRIPTION = ("Sweep with Lyapunov exponents, classify each value (period-n, quasi-periodic, chaotic; "
               "for the gear pair also in mesh / single- / double-sided impact), find every edge "
               "(period doublings and halvings, chaos onset and end, branch jumps), refine them by "
               "bisection and print the band table. Writes bands.txt, bands.json, bands.csv (or .parquet), "
               "bands.png, lyapunov.png in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_lyapunov_arguments(p, "forcing periods for the exponents")
    p.add_argument("--refine", type=positive_int("--refine", 0), default=6,
                   help="bisection steps per edge (default 6: grid step / 64)")
    p.add_argument("--coexistence", type=positive_int("--coexistence", 0), default=0, metavar="ICS",
                   help="also run a global continuation with ICS initial conditions per value in (u0, u0') in "
                        "[-3, 3]^2 and add its births, deaths and coexistence windows to the table (default 0: no)")
    p.add_argument("--check", action="store_true",
                   help="exit with status 1 if the gear pair sweep does not tell the paper's five-band story")


def run(args: argparse.Namespace) -> int:
    s = sweep_of(args)
    t0 = time.monotonic()
    d, _ = timed_lyapunov_sweep(args, s, "sweep")
    t1 = time.monotonic()
    table = band_table(d, s.system, refine=args.refine, workers=args.workers,
                       progress=None if args.quiet else (lambda msg: print(msg, flush=True)))
    if args.coexistence:
        from gear_sim.analysis.attractors import Box
        from gear_sim.analysis.continuation import global_continuation
        cont = global_continuation(s.system, s.name, s.values, base=s.base, box=Box((-3.0, -3.0), (3.0, 3.0)),
                                   n_ics=args.coexistence, backend=s.backend)
        table.add_coexistence(cont.tables())
    t2 = time.monotonic()
    out = s.out
    text = table.format()
    print(text)
    (out / "bands.txt").write_text(text + "\n")
    write_json(out / "bands.json", table.to_dict() | {"sweep_s": t1 - t0, "refine_s": t2 - t1} | s.meta())
    edges = write_table(out / "bands", table.edge_table(), args.format)
    if args.figures:
        plot_orbit_diagram(d, out / "bands.png", table=table)
        plot_lyapunov(d, out / "lyapunov.png", table=table)
    d.save_npz(out / "sweep.npz")
    print(f"\nsweep {t1 - t0:.2f} s, edge refinement {t2 - t1:.2f} s; wrote {out / 'bands.txt'}, "
          f"{out / 'bands.json'}, {edges}, {out / 'bands.png'}")
    if args.check and table.story and not table.story_ok:
        return 1
    return 0
