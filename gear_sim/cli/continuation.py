"""``gear-sim continuation``: attractors and basin fractions over one parameter, matched across values."""
from __future__ import annotations

import argparse
import time

import numpy as np

from gear_sim.analysis.continuation import DIRECTIONS, global_continuation
from gear_sim.analysis.table import write_rows
from gear_sim.cli.attractorargs import (add_search_arguments, add_system_arguments, box_of, resolve_params,
                                        settings_of)
from gear_sim.cli.gearargs import gear_context, physical_axis
from gear_sim.cli.common import UsageError, output_dir, positive_int
from gear_sim.cli.sweepargs import add_output_arguments, add_param_argument, param_of, progress_for, write_json
from gear_sim.execution import backend_from_args
from gear_sim.params import ParameterError
from gear_sim.plotting import plot_continuation

DESCRIPTION = ("Global continuation: at every value of a parameter, the attractors found from fresh seeded "
               "initial conditions and from the previous value's attractors, matched across values (each keeps "
               "its identity and colour), sweeping up and down (hysteresis). Prints births, deaths and "
               "coexistence windows. Writes continuation.png, continuation.npz, continuation.csv (or .parquet), "
               "coexistence.txt and continuation.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_system_arguments(p)
    add_param_argument(p)
    p.add_argument("--start", type=float, default=0.1, help="first value (default 0.1)")
    p.add_argument("--stop", type=float, default=2.0, help="last value (default 2.0)")
    p.add_argument("--num", type=positive_int("--num", 2), default=200, help="number of values (default 200)")
    p.add_argument("--ics", type=positive_int("--ics"), default=64,
                   help="fresh initial conditions per value (default 64)")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial conditions (default 0)")
    p.add_argument("--direction", choices=("both",) + DIRECTIONS, default="both",
                   help="sweep up, down or both (default both)")
    add_search_arguments(p)
    add_output_arguments(p)


def run(args: argparse.Namespace) -> int:
    system, base = resolve_params(args)
    gear = gear_context(args, system.name)
    axis = physical_axis(args, gear, args.param, args.num)
    name = axis[0] if axis else param_of(args, system)
    if not (np.isfinite(args.start) and np.isfinite(args.stop)):
        raise UsageError(f"--start and --stop must be finite, got {args.start:g}, {args.stop:g}")
    if not args.stop > args.start:
        raise UsageError(f"--stop must be > --start, got start={args.start:g} stop={args.stop:g}")
    values = axis[1] if axis else np.linspace(args.start, args.stop, args.num)
    try:
        for v in (values[0], values[-1]):
            system.param_vector(base, **{name: float(v)})
    except ParameterError as exc:
        raise UsageError(f"--start/--stop: {exc}") from None
    box = box_of(args)
    settings = settings_of(args)
    backend = backend_from_args(args)
    out = output_dir(args.out)
    dirs = DIRECTIONS if args.direction == "both" else (args.direction,)
    cb = progress_for(args, len(values) * args.ics, f"continuation over {name}")
    t0 = time.monotonic()
    r = global_continuation(system, name, values, base=base, box=box, n_ics=args.ics, seed=args.seed,
                            settings=settings, directions=dirs, backend=backend, progress=cb)
    wall = time.monotonic() - t0
    tables = r.tables()
    text = "\n\n".join(t.format() for t in tables.values())
    print(text)
    print(f"\n{len(values)} values of {name} x {args.ics} initial conditions in {wall:.2f} s "
          f"({r.rk4_steps:,} RK4 steps in the searches)")
    (out / "coexistence.txt").write_text(text + "\n")
    if args.figures:
        plot_continuation(gear.view(r) if gear else r, out / "continuation.png")
    r.save_npz(out / "continuation.npz")
    rows = gear.rows(r.rows(), "value", name) if gear else r.rows()
    table = write_rows(out / "continuation", rows, args.format, empty=("direction",))
    write_json(out / "continuation.json", dict(
        system=system.name, param=name, base=base, n_ics=args.ics, wall_s=wall, rk4_steps=r.rk4_steps,
        backend=backend.describe(), **({"gear": gear.describe()} if gear else {}),
        events={d: [dict(kind=e.kind, ids=list(e.ids), start=e.start, stop=e.stop, text=e.text)
                    | _physical_edges(gear, name, e) for e in t.events] for d, t in tables.items()}))
    print(f"wrote {str(out / 'continuation.png') + ', ' if args.figures else ''}{out / 'continuation.npz'}, {table}, "
          f"{out / 'coexistence.txt'}")
    return 0


def _physical_edges(gear, name: str, event) -> dict[str, float]:
    """An event's edges in the physical unit of ``name`` with --gear (e.g. start_speed_rpm), else {}."""
    axis = gear.axis(name) if gear else None
    if axis is None:
        return {}
    col, f = axis.extra[0]
    return {f"{edge}_{col}": float(f(getattr(event, edge))) for edge in ("start", "stop")
            if getattr(event, edge) is not None}
