"""``gear-adrc map``: closed-loop metrics over a grid of any two design settings, PNG per metric + NPZ/CSV."""
from __future__ import annotations

import argparse

from gear_adrc.design import SETTINGS
from gear_adrc.gainmap import MAP_METRICS, axis_values, gain_map
from gear_adrc.plotting import plot_map
from gear_adrc.cli.table import add_loop_arguments, design_problem, loop_settings, progress_bar
from gear_sim.cli.common import UsageError, add_figures_argument
from gear_sim.execution import add_backend_arguments, backend_from_args

DESCRIPTION = ("Map the closed loop over a grid of two settings: controller gains (beta1 beta2 beta3 omega_o "
               "alpha alpha1 alpha2 delta delta1 delta2 h), plant (omega fe fav xi k1) or disturbances "
               "(noise_std delay actuator_limit mismatch). Per cell: peak-to-peak reduction against the "
               "uncontrolled plant, time in mesh, separations, v RMS, estimation errors and a stability "
               "flag (neither diverged nor left the mesh). Writes a PNG per metric with the stable region "
               "outlined, map.npz and map.csv in --out.")


def _axis(p: argparse.ArgumentParser, flag: str) -> None:
    p.add_argument(f"--{flag}", nargs=4, required=True, metavar=("NAME", "START", "STOP", "COUNT"),
                   help=f"{flag} axis: setting NAME from START to STOP in COUNT values (settings: "
                        f"{' '.join(SETTINGS)})")
    p.add_argument(f"--log-{flag}", action="store_true", help=f"geometric spacing (and log scale) of the {flag} axis")


def add_arguments(p: argparse.ArgumentParser) -> None:
    _axis(p, "x")
    _axis(p, "y")
    add_loop_arguments(p, duration=300.0, control_on=0.0, omegas=(1.6,),
                       settle_help="metrics over t >= T (default: control-on time + 100)")
    add_backend_arguments(p)
    add_figures_argument(p)


def parse_axis(flag: str, spec: list[str], log: bool):
    name, start, stop, count = spec
    try:
        a, b = float(start), float(stop)
    except ValueError:
        raise UsageError(f"--{flag} {name}: START and STOP must be numbers, got {start!r} {stop!r}") from None
    try:
        n = int(count)
    except ValueError:
        raise UsageError(f"--{flag} {name}: COUNT must be an integer, got {count!r}") from None
    return name, axis_values(name, a, b, n, log, label=f"--{flag}")


def run(args: argparse.Namespace) -> int:
    xn, xs = parse_axis("x", args.x, args.log_x)
    yn, ys = parse_axis("y", args.y, args.log_y)
    if xn == yn:
        raise UsageError(f"--x and --y must be two different settings, got {xn!r} twice")
    s = loop_settings(args, default_out="results/adrc_map")
    if len(s.omegas) != 1:
        raise UsageError(f"--omega: a map is at one mesh frequency (or use omega as an axis), got {len(s.omegas)}")
    backend = backend_from_args(args)
    problem = design_problem(s, backend, omega=s.omegas[0])
    cells = len(xs) * len(ys)
    print(f"map of {xn} ({len(xs)}) x {yn} ({len(ys)}) = {cells} closed loops of {s.n_samples} samples, "
          f"observer {s.config.observer}, omega = {s.omegas[0]:g}, metrics over t >= {s.settle_time:g}, "
          f"on {backend.describe()}")
    with progress_bar(args, cells, "map") as bar:
        gm = gain_map(problem, xn, xs, yn, ys, progress=None if bar is None else bar.update)
    paths = [gm.save_npz(s.out / "map.npz"), gm.save_csv(s.out / "map.csv")]
    for name, label in MAP_METRICS if args.figures else ():
        paths.append(plot_map(gm, name, label, s.out / f"map_{name}.png", log_x=args.log_x, log_y=args.log_y))
    n_stable = int(gm.stable.sum())
    n_invalid = int((~gm.valid).sum())
    print(f"stable (in mesh, not diverged): {n_stable}/{cells} cells; invalid settings: {n_invalid}; "
          f"diverged: {int(gm.diverged.sum())}")
    if n_invalid:
        first = next(r for r in gm.reasons if r)
        print(f"  e.g. invalid: {first}")
    red = gm.metrics["ptp_reduction"]
    if gm.stable.any():
        import numpy as np
        iy, ix = np.unravel_index(np.nanargmax(np.where(gm.stable, red, -np.inf)), red.shape)
        print(f"best stable cell: {xn} = {gm.x[ix]:g}, {yn} = {gm.y[iy]:g}: peak-to-peak reduction "
              f"{100 * red[iy, ix]:.1f} %, v RMS {gm.metrics['v_rms'][iy, ix]:.3f}")
    print(f"wrote {len(paths)} files in {s.out}")
    return 0
