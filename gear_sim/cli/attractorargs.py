"""Arguments shared by the attractor verbs (basins, continuation, map): system, box, search settings."""
from __future__ import annotations

import argparse
from typing import Any

from gear_sim.analysis.attractors import Box, SearchSettings
from gear_sim.cli.gearargs import add_gear_arguments
from gear_sim.cli.common import UsageError, positive_float, positive_int
from gear_sim.cli.meshargs import add_table_arguments
from gear_sim.cli.sweepargs import add_model_arguments, resolve_system
from gear_sim.params import ParameterError

#: the initial-condition box every verb starts from unless told: (u0, u0') in [-3, 3] x [-3, 3]
DEFAULT_BOX = (-3.0, 3.0, -3.0, 3.0)


def add_system_arguments(p: argparse.ArgumentParser, *, gear_axes: bool = True) -> None:
    """--system, --set and the gear pair's --gear/--rpm/--torque/--backlash-um (``gear_axes``: the
    physical flags may take START STOP)."""
    add_model_arguments(p, "a parameter, e.g. --set omega=0.65")
    add_gear_arguments(p, axes=gear_axes)
    add_table_arguments(p)


def add_search_arguments(p: argparse.ArgumentParser, *, box_help: str = "initial conditions") -> None:
    d = SearchSettings()
    p.add_argument("--box", type=float, nargs=4, default=list(DEFAULT_BOX), metavar=("X1MIN", "X1MAX", "X2MIN", "X2MAX"),
                   help=f"box of the {box_help} in (u0, u0') (default -3 3 -3 3)")
    p.add_argument("--grid-box", type=float, nargs=4, default=None, metavar=("X1MIN", "X1MAX", "X2MIN", "X2MAX"),
                   help="box of the recurrence grid (default: --box scaled by 3 about its centre)")
    p.add_argument("--grid-cells", type=positive_int("--grid-cells", 2), default=d.grid_cells,
                   help=f"recurrence-grid cells per axis (default {d.grid_cells})")
    p.add_argument("--steps-per-period", type=positive_int("--steps-per-period", 4), default=d.steps_per_period,
                   help=f"RK4 steps per forcing period (default {d.steps_per_period})")
    p.add_argument("--max-periods", type=positive_int("--max-periods", 2), default=d.max_periods,
                   help=f"periods after which a trajectory is unresolved (default {d.max_periods})")
    p.add_argument("--max-period", type=positive_int("--max-period"), default=d.max_period,
                   help=f"longest cycle looked for (default {d.max_period})")
    p.add_argument("--tol", type=positive_float("--tol"), default=d.tol,
                   help=f"relative tolerance of a repeating cycle (default {d.tol:g})")
    p.add_argument("--recurrences", type=positive_int("--recurrences"), default=d.n_recur,
                   help=f"recurrences in a row that identify an aperiodic set (default {d.n_recur})")
    p.add_argument("--phase", type=float, default=d.phase,
                   help="section phase: points at t = (n + phase) T, 0 <= phase < 1 (default 0)")
    p.add_argument("--lyap-periods", type=positive_int("--lyap-periods", 0), default=d.n_lyap,
                   help=f"periods for each attractor's Lyapunov exponent (default {d.n_lyap}; 0: none)")


def box_of(args: argparse.Namespace, attr: str = "box", flag: str = "--box") -> Box:
    """The box of ``--box`` (or of ``flag``, ``args.<attr>``); ParameterError naming the flag."""
    return Box.from_bounds(getattr(args, attr), name=flag)


def settings_of(args: argparse.Namespace) -> SearchSettings:
    gbox = box_of(args, "grid_box", "--grid-box") if args.grid_box is not None else None
    try:
        return SearchSettings(steps_per_period=args.steps_per_period, max_periods=args.max_periods,
                              max_period=args.max_period, tol=args.tol, n_recur=args.recurrences,
                              n_sample=max(SearchSettings().n_sample, args.max_period),
                              grid_cells=args.grid_cells, grid_box=gbox, n_lyap=args.lyap_periods,
                              phase=args.phase)
    except ParameterError as exc:
        raise UsageError(f"search settings: {exc}") from None


def resolve_params(args: argparse.Namespace) -> tuple[Any, dict[str, float]]:
    """The system and its parameters (defaults with --set), checked: UsageError naming a bad one."""
    system, base = resolve_system(args)
    try:
        system.param_vector(base)
    except ParameterError as exc:
        raise UsageError(f"--set: {exc}") from None
    return system, base
