"""``gear-sim map``: a two-parameter map of motion class, maximal exponent and coexisting attractors."""
from __future__ import annotations

import argparse
import time

import numpy as np

from gear_sim.analysis.maps import DEFAULT_TILE, MapSettings, map_blocks, parameter_map, write_csv
from gear_sim.analysis.table import write_blocks
from gear_sim.analysis.orbit import SweepSettings
from gear_sim.cli.attractorargs import (add_search_arguments, add_system_arguments, box_of, resolve_params,
                                        settings_of)
from gear_sim.cli.gearargs import AXIS_FLAGS, gear_context
from gear_sim.cli.common import UsageError, finite_float, output_dir, positive_int
from gear_sim.cli.sweepargs import add_output_arguments, progress_for, write_json
from gear_sim.execution import backend_from_args
from gear_sim.plotting import plot_parameter_map

DESCRIPTION = ("Two-parameter map (e.g. omega x fe): per cell the motion class (period-n, quasi-periodic, "
               "chaotic; contact regime for the gear pair), the maximal Lyapunov exponent and the number of "
               "coexisting attractors from a few initial conditions. Computed in tiles written to --out as "
               "they finish: run the same command again to resume. Writes map.png, map.npz, map.csv (or .parquet), "
               "map.json and the arrays as .npy in --out.")


#: the map's default axes: (parameter, low, high, values)
DEFAULT_AXES = (("omega", 0.1, 2.0, 64), ("fe", 0.0, 0.5, 64))


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_system_arguments(p, gear_axes=False)
    for k, (name, lo, hi, num) in enumerate(DEFAULT_AXES, start=1):
        p.add_argument(f"--p{k}", default=name, help=f"parameter along {'x' if k == 1 else 'y'} (default {name}; "
                       "with --gear also rpm, torque or backlash_um: the pinion speed, the input torque or the backlash)")
        p.add_argument(f"--range{k}", type=finite_float(f"--range{k}"), nargs=2, default=None,
                       metavar=("LOW", "HIGH"), help=f"its range (default {lo:g} {hi:g}; in rpm or N m for "
                       "rpm or torque, required then)")
        p.add_argument(f"--num{k}", type=positive_int(f"--num{k}", 2), default=num,
                       help=f"its number of values (default {num}; >= 2)")
    p.add_argument("--transient", type=positive_int("--transient", 0), default=300,
                   help="periods discarded per cell (default 300)")
    p.add_argument("--record", type=positive_int("--record"), default=100, help="periods recorded (default 100)")
    p.add_argument("--periods", type=positive_int("--periods"), default=300,
                   help="periods of the maximal exponent (default 300)")
    p.add_argument("--ics", type=positive_int("--ics", 0), default=4,
                   help="initial conditions per cell for counting coexisting attractors (default 4; 0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of those initial conditions (default 0)")
    p.add_argument("--tile", type=positive_int("--tile"), default=DEFAULT_TILE,
                   help=f"cells per tile side (default {DEFAULT_TILE})")
    p.add_argument("--restart", action="store_true", help="replace a different map found in --out")
    add_search_arguments(p, box_help="initial conditions counting attractors")
    add_output_arguments(p, "results/map")


def run(args: argparse.Namespace) -> int:
    system, base = resolve_params(args)
    gear = gear_context(args, system.name)
    for k in (1, 2):
        name = getattr(args, f"p{k}")
        physical = name in AXIS_FLAGS or name == "backlash_um"
        if getattr(args, f"range{k}") is None:
            if physical:
                unit = {"rpm": "rpm", "torque": "N m"}.get(name, "µm")
                raise UsageError(f"--p{k} {name} needs --range{k} LOW HIGH (in {unit})")
            setattr(args, f"range{k}", list(DEFAULT_AXES[k - 1][1:3]))
        if physical:
            if gear is None:
                raise UsageError(f"--p{k} {name} needs --gear FILE (a physical gear pair)")
            lo, hi = getattr(args, f"range{k}")
            if name in ("rpm", "backlash_um") and not lo > 0:
                raise UsageError(f"--range{k}: the {'speed' if name == 'rpm' else 'backlash'} must be > 0 "
                                 f"{'rpm' if name == 'rpm' else 'µm'}, got LOW = {lo:g}")
            if not hi > lo:
                raise UsageError(f"--range{k}: HIGH must be > LOW, got {lo:g} {hi:g} (the range is empty)")
            name, ends = gear.model_values(name, [lo, hi])
            setattr(args, f"range{k}", sorted(float(v) for v in ends))
            setattr(args, f"p{k}", name)
        if name not in system.param_names:
            raise UsageError(f"--p{k} {name}: unknown parameter of {system.name}; known: {list(system.param_names)}")
        lo, hi = getattr(args, f"range{k}")
        if not hi > lo:
            raise UsageError(f"--range{k}: HIGH must be > LOW, got {lo:g} {hi:g} (the range is empty)")
    if args.p1 == args.p2:
        raise UsageError(f"--p1 and --p2 must differ, got {args.p1!r} twice")
    v1 = np.linspace(*args.range1, args.num1)
    v2 = np.linspace(*args.range2, args.num2)
    settings = MapSettings(sweep=SweepSettings(args.steps_per_period, args.transient, min(args.record, args.periods),
                                               args.periods),
                           n_ics=args.ics, box=box_of(args), seed=args.seed, search=settings_of(args), tile=args.tile)
    backend = backend_from_args(args)
    out = output_dir(args.out)
    cb = progress_for(args, len(v1) * len(v2), f"map {args.p1} x {args.p2}")
    t0 = time.monotonic()
    m = parameter_map(system, args.p1, v1, args.p2, v2, folder=out, base=base, settings=settings,
                      backend=backend, restart=args.restart, progress=cb)
    wall = time.monotonic() - t0
    if args.figures:
        plot_parameter_map(gear.view(m) if gear else m, out / "map.png")
    if gear:
        table = write_blocks(out / "map", (gear.columns(cols) for cols in map_blocks(m)), args.format)
    else:
        table = write_csv(m, out / "map", args.format)
    motion = np.asarray(m.motion)
    print(f"{len(v1)} x {len(v2)} map of {system.name} over ({args.p1}, {args.p2}) in {wall:.2f} s: "
          f"{m.tiles_computed} tiles computed, {m.tiles_reused} reused, {m.rk4_steps:,} RK4 steps "
          f"on {backend.describe()}")
    for k, lab in enumerate(m.labels):
        share = float(np.mean(motion == k))
        if share:
            print(f"  {lab:<40s} {100 * share:5.1f} % of the cells")
    print(f"  at most {int(np.max(m.attractors))} coexisting attractors in a cell")
    write_json(out / "map_run.json", dict(wall_s=wall, backend=backend.describe(), tiles=m.tiles_total,
                                          tiles_computed=m.tiles_computed, tiles_reused=m.tiles_reused,
                                          rk4_steps=m.rk4_steps, **({"gear": gear.describe()} if gear else {})))
    print(f"wrote {str(out / 'map.png') + ', ' if args.figures else ''}{out / 'map.npz'}, {table}")
    return 0
