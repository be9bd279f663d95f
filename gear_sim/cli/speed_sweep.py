"""``gear-sim speed-sweep``: run-up then run-down over the forcing frequency, the state carried along."""
from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from gear_sim.analysis.speed_sweep import QUANTITIES, SpeedSweep, speed_sweep
from gear_sim.analysis.table import Column, write_table
from gear_sim.cli.common import UsageError, output_dir, positive_float, positive_int
from gear_sim.cli.sweepargs import add_format_argument, add_system_arguments, resolve_system, write_json
from gear_sim.params import ParameterError
from gear_sim.speedplot import SpeedAxes, plot_speed_sweep

DESCRIPTION = ("Run-up / run-down speed sweep as a test rig does it: the forcing frequency steps up through "
               "--num values and back down, the state carried from each speed to the next. Per speed: DTE RMS "
               "and peak-to-peak, dynamic factor, fraction of time out of contact, back-side impacts per period, "
               "motion class. Marks the jumps of each direction with their cause (the fold or grazing met by "
               "continuing the last orbit before the jump), the hysteresis band between them and the speeds "
               "where a mesh harmonic meets the natural frequency. Writes speed_sweep.png, speed_sweep.csv "
               "(or .parquet) and speed_sweep.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--omega", type=positive_float("--omega"), nargs=2, metavar=("START", "STOP"),
                   default=(0.5, 0.9), help="dimensionless speed range ω = ω_h/ω0 (default 0.5 0.9)")
    p.add_argument("--num", type=positive_int("--num", 2), default=400, help="number of speeds (default 400)")
    add_system_arguments(p)
    p.add_argument("--settle", type=positive_int("--settle", 0), default=100,
                   help="forcing periods settled at each later speed (--transient: at the first; default 100)")
    p.add_argument("--record", type=positive_int("--record", 2), default=50,
                   help="forcing periods recorded at each speed after settling (default 50)")
    p.add_argument("--jump-fraction", type=positive_float("--jump-fraction"), default=0.2,
                   help="a step is a jump if DTE peak-to-peak changes by more than this fraction of its range "
                        "(default 0.2)")
    p.add_argument("--no-causes", action="store_true", help="do not continue the orbits to find the jumps' causes")
    p.add_argument("--out", default="results", help="output folder (default ./results)")
    add_format_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def sweep_columns(r: SpeedSweep) -> list[Column]:
    """The result table: one row per direction and speed (ascending in each direction)."""
    runs = (r.up, r.down)
    cat = lambda xs: (lambda labs: (np.array([labs.index(x) for x in xs]), labs))(sorted(set(xs)))  # noqa: E731
    direction, dlabels = cat([run.direction for run in runs for _ in run.values])
    motion, mlabels = cat([c.kind for run in runs for c in run.classes])
    regime, rlabels = cat([c.regime for run in runs for c in run.classes])
    join = lambda name: np.concatenate([getattr(run, name) for run in runs])  # noqa: E731
    cols = [Column("direction", direction, labels=dlabels), Column(r.param, join("values"), ".10g")]
    cols += [Column(q, join(q), ".8g") for q in QUANTITIES]
    cols += [Column("force_max", join("force_max"), ".8g"), Column("force_mean", join("force_mean"), ".8g"),
             Column("motion", motion, labels=mlabels),
             Column("period", np.array([c.period for run in runs for c in run.classes]), "d"),
             Column("regime", regime, labels=rlabels)]
    return cols


def _check_range(args: argparse.Namespace) -> np.ndarray:
    start, stop = args.omega
    if not stop > start:
        raise UsageError(f"--omega: STOP must be > START, got {start:g} {stop:g}")
    return np.linspace(start, stop, args.num)


def report(r: SpeedSweep, fmt: Any = lambda w: f"ω = {w:.6g}") -> list[str]:
    """The lines printed: each jump with its cause, the band, the resonances, the time taken."""
    lines = [j.text for j in r.jumps] or ["no jump found"]
    if r.band is not None:
        lines.append(f"hysteresis band: {fmt(r.band[0])} .. {fmt(r.band[1])}")
    lines += [f"mesh harmonic {k} meets the natural frequency at {fmt(v)}" for k, v in r.resonances]
    lines.append(f"{r.values.size} speeds up and down, {r.rk4_steps:,} RK4 steps: chain {r.chain_s:.2f} s "
                 f"({r.chain_s / max(r.rk4_steps, 1) * 1e9:.1f} ns/step), total {r.wall_s:.2f} s")
    return lines


def run(args: argparse.Namespace) -> int:
    system, base = resolve_system(args)
    values = _check_range(args)
    out = output_dir(args.out)
    progress = None if args.quiet else (lambda line: print(line, flush=True))
    try:
        r = speed_sweep(system, values, base=base, x0=args.x0, steps_per_period=args.steps_per_period,
                        n_first=args.transient, n_transient=args.settle, n_record=args.record,
                        jump_fraction=args.jump_fraction, causes=not args.no_causes, progress=progress)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    for line in report(r):
        print(line)
    png = plot_speed_sweep(r, out / "speed_sweep.png", SpeedAxes())
    table = write_table(out / "speed_sweep", sweep_columns(r), args.format)
    write_json(out / "speed_sweep.json", r.summary())
    print(f"wrote {png}, {table}, {out / 'speed_sweep.json'}")
    return 0
