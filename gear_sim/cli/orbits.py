"""``gear-sim orbits``: periodic orbits by shooting, followed by pseudo-arclength continuation."""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from gear_sim.analysis.branches import orbit_branches, save_branches
from gear_sim.analysis.orbits import ContinuationSettings
from gear_sim.analysis.shooting import ShootingError, ShootingSettings
from gear_sim.cli.attractorargs import add_system_arguments, resolve_params
from gear_sim.cli.gearargs import gear_context, physical_axis
from gear_sim.cli.common import UsageError, output_dir, positive_float, positive_int
from gear_sim.cli.sweepargs import add_output_arguments, add_param_argument, param_of
from gear_sim.execution import Backend, backend_from_args
from gear_sim.params import ParameterError

DESCRIPTION = ("Periodic orbits by shooting (Newton on the stroboscopic map with the monodromy matrix, kink "
               "crossings located within each RK4 step), followed in one parameter by pseudo-arclength "
               "continuation both ways, stable and unstable alike, with folds, branch points (symmetry-breaking "
               "pitchforks), period doublings, Neimark-Sacker and grazing points located. Seeds: the periodic "
               "attractors at the start parameters, or --x0. "
               "Writes orbits.csv (branch table), orbits_bifurcations.csv, orbits.npz, orbits.json and "
               "orbits.png (frequency response: stable solid, unstable dashed, bifurcations marked) in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_system_arguments(p)
    add_param_argument(p, "continued")
    p.add_argument("--to", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="the branches are followed until the parameter leaves [LO, HI] (required unless "
                        "--gear with --rpm or --torque LO HI gives the range; the start is then the operating point "
                        "of the gear file, or LO if that is outside)")
    p.add_argument("--start-omega", type=positive_float("--start-omega"), default=None,
                   help="forcing frequency of the start orbits (same as --set omega=...)")
    p.add_argument("--start", type=float, default=None, help="value of --param of the start orbits")
    p.add_argument("--x0", type=float, nargs=2, default=None, metavar=("X1", "X2"),
                   help="start from this point (default: every periodic attractor found at the start)")
    p.add_argument("--period", type=positive_int("--period"), default=1,
                   help="period (in forcing periods) of the --x0 orbit (default 1)")
    p.add_argument("--settle", type=positive_int("--settle", 0), default=0,
                   help="forward periods from --x0 before Newton (default 0)")
    d, s = ContinuationSettings(), ShootingSettings()
    for flag, kind, default, what in (
            ("--steps-per-period", positive_int("--steps-per-period", 4), s.steps_per_period,
             "RK4 steps per forcing period"),
            ("--ds", positive_float("--ds"), d.ds, "first arclength step"),
            ("--ds-max", positive_float("--ds-max"), d.ds_max, "largest arclength step"),
            ("--max-points", positive_int("--max-points"), d.max_points, "points per direction of a branch"),
            ("--locate-tol", positive_float("--locate-tol"), d.locate_tol,
             "bifurcations located to this in the parameter and the critical multiplier")):
        p.add_argument(flag, type=kind, default=default, help=f"{what} (default {default:g})")
    p.add_argument("--no-kinks", action="store_true", help="fixed RK4 steps over the kinks (not located)")
    p.add_argument("--switch-doublings", action="store_true",
                   help="also follow the period-2n branch of every period doubling found")
    p.add_argument("--switch-branch-points", action="store_true",
                   help="also follow both branches born at every branch point found (e.g. the two asymmetric "
                        "orbits of a symmetry-breaking pitchfork)")
    p.add_argument("--diagram", type=positive_int("--diagram", 0), default=200,
                   help="values of the brute-force orbit diagram drawn beneath the branches (default 200; 0: none)")
    p.add_argument("--fold-curve", nargs=3, default=None, metavar=("NAME", "LO", "HI"),
                   help="also follow every fold and grazing point found over the parameter NAME in [LO, HI] "
                        "(writes curves.csv and curves.png)")
    p.add_argument("--curve-points", type=positive_int("--curve-points", 4), default=100,
                   help="values of NAME along each two-parameter curve (default 100)")
    p.add_argument("--map", default=None, metavar="FOLDER",
                   help="a finished 'gear-sim map' folder over the same two parameters to draw the curves over")
    add_output_arguments(p, formats=False)


def run(args: argparse.Namespace) -> int:
    system, base = resolve_params(args)
    gear = gear_context(args, system.name)
    axis = physical_axis(args, gear, args.param, 2)
    name = axis[0] if axis else param_of(args, system)
    if axis is None and args.to is None:
        raise UsageError("--to LO HI is required (or --gear FILE with --rpm or --torque LO HI)")
    lo, hi = (float(v) for v in (sorted(axis[1]) if axis else args.to))  # fe descends over a backlash axis
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise UsageError(f"--to: need two finite values LO < HI, got {lo:g} {hi:g}")
    if args.start_omega is not None:
        base[system.frequency_param] = args.start_omega
    if args.start is not None:
        base[name] = args.start
    if axis and args.start is None and args.start_omega is None and not lo <= base[name] <= hi:
        base[name] = lo  # the gear file's operating point is outside the physical range: start at its low end
    if not lo <= base[name] <= hi:
        raise UsageError(f"the start value {name} = {base[name]:g} is outside --to [{lo:g}, {hi:g}]")
    if args.ds > args.ds_max:
        raise UsageError(f"--ds must be <= --ds-max = {args.ds_max:g}, got {args.ds:g}")
    for v in (lo, hi):
        system.param_vector(base, **{name: v})
    shooting = ShootingSettings(steps_per_period=args.steps_per_period, locate_kinks=not args.no_kinks)
    settings = ContinuationSettings(ds=args.ds, ds_max=args.ds_max, max_points=args.max_points,
                                    locate_tol=args.locate_tol, ds_min=min(1e-6, args.ds))
    curve_spec = _curve_spec(args, system, name, base)
    param_map = None
    if args.map is not None:
        from gear_sim.analysis.maps import MapFolderError, load_map
        try:
            param_map = load_map(args.map)
        except (OSError, ValueError, KeyError, MapFolderError) as exc:
            raise UsageError(f"--map {args.map}: not a finished map folder ({exc})") from None
        if curve_spec is None or set(param_map.names) != {name, curve_spec[0]}:
            raise UsageError(f"--map {args.map}: its parameters {list(param_map.names)} are not --param and "
                             f"--fold-curve's NAME")
    backend = backend_from_args(args) if (args.workers or args.scheduler or args.dask) else Backend("serial")
    out = output_dir(args.out)
    progress = None if args.quiet else (lambda line: print(f"orbits: {line}", file=sys.stderr, flush=True))
    t0 = time.monotonic()
    try:
        branches = orbit_branches(system, name, (lo, hi), params=base, x0=args.x0, period=args.period,
                                  settings=settings, shooting=shooting, switch_doublings=args.switch_doublings,
                                  switch_branch_points=args.switch_branch_points, settle_periods=args.settle,
                                  progress=progress, backend=backend)
    except ShootingError as exc:
        print(f"gear-sim orbits: {exc}", file=sys.stderr)
        return 1
    wall = time.monotonic() - t0
    if not branches:
        print(f"no periodic attractor found at {name} = {base[name]:g}; give a point with --x0", file=sys.stderr)
        return 1
    points = sum(len(b.orbits) for b in branches)
    print(f"{len(branches)} branch(es) of {system.name} over {name} in [{lo:g}, {hi:g}]: {points} orbits, "
          f"{sum(b.newton_iterations for b in branches)} Newton iterations, {wall:.2f} s")
    for k, b in enumerate(branches):
        for bif in b.bifurcations:
            mu = ", ".join(f"{m.real:.6f}{m.imag:+.6f}i" for m in bif.orbit.multipliers)
            at = gear.axis(name) if gear else None
            phys = f" ({at.extra[0][0]} {at.to_physical(bif.value):.6g})" if at else ""
            print(f"  branch {k} (period {b.period}): {bif.kind:<15} at {name} = {bif.value:.8f}{phys}"
                  f"{'  ' + bif.detail if bif.detail else ''}  multipliers {mu}")
    save_branches(branches, out)
    diagram = None
    if args.diagram:
        from gear_sim.analysis.orbit import orbit_diagram
        if progress:
            progress(f"brute-force orbit diagram: {args.diagram} values")
        diagram = orbit_diagram(system, name, np.linspace(lo, hi, args.diagram), base=base,
                                steps_per_period=args.steps_per_period, n_transient=200, n_record=30, workers=1)
    if args.figures:
        from gear_sim.orbitplot import plot_branches
        plot_branches(branches, out / "orbits.png", diagram=diagram, state_name=system.state_names[0])
    print(f"wrote {out / 'orbits.csv'}, orbits_bifurcations.csv, orbits.npz, orbits.json"
          f"{', orbits.png' if args.figures else ''}")
    if curve_spec is not None:
        _curves(system, name, branches, curve_spec, args.curve_points, out, param_map, backend, args.figures)
    return 0


def _curve_spec(args: argparse.Namespace, system, name: str, base: dict) -> tuple[str, float, float] | None:
    if args.fold_curve is None:
        return None
    other, lo, hi = args.fold_curve
    if other not in system.param_names or other == name:
        raise UsageError(f"--fold-curve {other}: need a parameter of {system.name} other than --param {name}; "
                         f"known: {list(system.param_names)}")
    try:
        lo, hi = float(lo), float(hi)
    except ValueError:
        raise UsageError(f"--fold-curve: LO and HI must be numbers, got {args.fold_curve[1:]}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo and lo <= base[other] <= hi):
        raise UsageError(f"--fold-curve {other}: need finite LO < HI around the start value {base[other]:g}, "
                         f"got {lo:g} {hi:g}")
    try:
        for v in (lo, hi):
            system.param_vector(base, **{other: v})
    except ParameterError as exc:
        raise UsageError(f"--fold-curve: {exc}") from None
    return other, lo, hi


def _curves(system, name: str, branches, spec, n: int, out, param_map, backend, figures: bool = True) -> None:
    from gear_sim.analysis.branches import two_parameter_curves
    from gear_sim.analysis.table import write_rows
    other, lo, hi = spec
    t0 = time.monotonic()
    curves, notes = two_parameter_curves(system, branches, other, (lo, hi), n=n, backend=backend)
    for note in notes:
        print(f"gear-sim orbits: {note}", file=sys.stderr)
    rows = [{"curve": k, "kind": c.kind, "detail": c.detail, other: mu, name: lam}
            for k, c in enumerate(curves) for mu, lam in zip(c.other_values, c.values)]
    write_rows(out / "curves.csv", rows, empty=("curve", "kind", "detail", other, name))
    if figures:
        from gear_sim.orbitplot import plot_curves
        plot_curves(curves, out / "curves.png", param_map=param_map)
    print(f"{len(curves)} two-parameter curve(s) over {other} in [{lo:g}, {hi:g}], {len(rows)} points, "
          f"{time.monotonic() - t0:.2f} s; wrote {out / 'curves.csv'}{', curves.png' if figures else ''}")
