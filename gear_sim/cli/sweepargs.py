"""Arguments shared by the sweep verbs (bifurcation, lyapunov, bands)."""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gear_sim.cli.common import Progress, UsageError, add_figures_argument, output_dir, positive_int
from gear_sim.cli.gearargs import GearContext, add_gear_arguments, gear_context, physical_axis
from gear_sim.cli.meshargs import add_table_arguments, cli_tables, resolve_table_system
from gear_sim.execution import Backend, add_backend_arguments, backend_from_args
from gear_sim.params import GEAR_PARAMETERS, GearParams, ParameterError
from gear_sim.spec import defaults_text
from gear_sim.analysis.catalog import get_system
from gear_sim.backlash_axis import GEAR_PAIR_BACKLASH, params_of
from gear_sim.analysis.lyapunov import lyapunov_sweep
from gear_sim.analysis.orbit import OrbitDiagram
from gear_sim.analysis.table import FORMATS


def parse_assignment(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--set takes NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set {name}: value must be a number, got {value!r}") from None


def add_model_arguments(p: argparse.ArgumentParser, set_help: str, exclude: tuple[str, ...] = ()) -> None:
    """``--system`` and ``--set NAME=VALUE`` (``set_help``, then the gear pair's defaults but ``exclude``)."""
    p.add_argument("--system", default="gear_pair", help="gear_pair (default), duffing or linear_oscillator")
    p.add_argument("--set", dest="sets", action="append", type=parse_assignment, default=[], metavar="NAME=VALUE",
                   help=f"{set_help} (gear pair defaults: {defaults_text(GEAR_PARAMETERS, exclude=exclude)})")


def add_system_arguments(p: argparse.ArgumentParser) -> None:
    """The system, its parameters but the swept one, the start and the integration of the sweep verbs."""
    add_model_arguments(p, "a parameter other than the swept one, e.g. --set xi=0.05", exclude=("omega",))
    p.add_argument("--x0", type=float, nargs=2, metavar=("X1", "X2"), default=None,
                   help="initial state (default for the gear pair: 1.2 0)")
    p.add_argument("--steps-per-period", type=positive_int("--steps-per-period", 4), default=400,
                   help="RK4 steps per forcing period (default 400)")
    p.add_argument("--transient", type=positive_int("--transient", 0), default=300,
                   help="forcing periods discarded (default 300)")
    add_table_arguments(p)


def add_sweep_arguments(p: argparse.ArgumentParser, *, default_num: int = 1000) -> None:
    add_system_arguments(p)
    add_param_argument(p, "swept")
    p.add_argument("--start", type=float, default=0.1, help="first value (default 0.1)")
    p.add_argument("--stop", type=float, default=2.0, help="last value (default 2.0)")
    p.add_argument("--num", type=positive_int("--num", 2), default=default_num,
                   help=f"number of values (default {default_num})")
    p.add_argument("--record", type=positive_int("--record"), default=100,
                   help="periods recorded on the section (default 100)")
    add_gear_arguments(p)
    add_output_arguments(p)


def add_lyapunov_arguments(p: argparse.ArgumentParser, periods_help: str) -> None:
    """The sweep arguments and ``--periods``, the forcing periods the exponents average over."""
    add_sweep_arguments(p)
    p.add_argument("--periods", type=positive_int("--periods"), default=300, help=f"{periods_help} (default 300)")


def resolve_system(args: argparse.Namespace) -> tuple[Any, dict[str, float]]:
    """The system and its parameters of ``--system``, ``--gear`` (its operating point), the mesh tables
    (of the flags or of the gear file) and ``--set``: UsageError (or the ParameterError of an unknown
    system or gear file) naming a bad one."""
    gear = gear_context(args, args.system) if getattr(args, "gear", None) is not None else None
    tabled = bool(cli_tables(args)) or (gear is not None and (gear.pair.stiffness_table or gear.pair.ste_table))
    if gear is not None and gear.backlash_sweep and gear.backlash_param == "fe":
        if tabled:
            raise UsageError("--backlash-um as an axis moves fe and fav together; with mesh tables it is not "
                             "supported: give one backlash value (or sweep --torque or --rpm)")
        return _with_sets(args, GEAR_PAIR_BACKLASH, params_of(gear.params.to_dict(), gear.load_ratio))
    if tabled:
        return resolve_table_system(args, gear)
    system = get_system(args.system)
    base = dict(zip(system.param_names, system.defaults))
    gear = gear_context(args, system.name)
    if gear is not None:
        base.update(gear.params.to_dict())
    return _with_sets(args, system, base)


def _with_sets(args: argparse.Namespace, system: Any, base: dict[str, float]) -> tuple[Any, dict[str, float]]:
    """``base`` with the ``--set`` values, checked against the system's parameters and the gear pair's bounds."""
    for name, value in args.sets:
        if name not in system.param_names:
            raise UsageError(f"--set {name}: unknown parameter of {system.name}; known: {list(system.param_names)}")
        base[name] = value
    try:
        gear_params(system, base)
    except ParameterError as exc:
        raise UsageError(f"--set: {exc}") from None
    return system, base


def gear_params(system: Any, values: dict[str, float]) -> GearParams | None:
    """The gear pair's parameters of ``values`` (validated) for the gear pair and the gear pair over its
    backlash (fav = load_ratio * fe), None for another system."""
    if system.name == "gear_pair":
        return GearParams(**values)
    if system is GEAR_PAIR_BACKLASH:
        v = dict(values)
        return GearParams(fav=v.pop("load_ratio") * v["fe"], **v)
    return None


def sweep_values(args: argparse.Namespace, system: Any, base: dict[str, float] | None = None
                 ) -> tuple[str, np.ndarray]:
    """The swept parameter and its values: ``--param/--start/--stop/--num``, or a physical axis
    (``--rpm``/``--torque`` START STOP with ``--gear``); UsageError naming a bad one."""
    base = dict(zip(system.param_names, system.defaults)) if base is None else base
    axis = physical_axis(args, gear_context(args, system.name), args.param, args.num)
    if axis is not None:
        (name, values), flags = axis, "--rpm/--torque/--backlash-um"
    else:
        name, flags = param_of(args, system), "--start/--stop"
        if not args.stop > args.start:
            raise UsageError(f"--stop must be > --start, got start={args.start:g} stop={args.stop:g}")
        if name == system.frequency_param and args.start <= 0:
            raise UsageError(f"--start must be > 0 for {name} (a frequency), got {args.start:g}")
        values = np.linspace(args.start, args.stop, args.num)
    for v in (values[0], values[-1]):
        try:
            gear_params(system, {**base, name: float(v)})
        except ParameterError as exc:
            raise UsageError(f"{flags}: {exc}") from None
    return name, values


def add_param_argument(p: argparse.ArgumentParser, what: str = "varied") -> None:
    """``--param``: the parameter the verb varies; :func:`param_of` reads it."""
    p.add_argument("--param", default=None, help=f"parameter {what} (default: the forcing frequency, omega)")


def param_of(args: argparse.Namespace, system: Any) -> str:
    """The name given by ``--param`` (default the system's forcing frequency), checked."""
    name = args.param or system.frequency_param
    if name not in system.param_names:
        raise UsageError(f"--param {name}: unknown parameter of {system.name}; "
                         f"known: {list(system.param_names)}")
    return name


def add_output_arguments(p: argparse.ArgumentParser, default_out: str = "results", *, backend: bool = True,
                         formats: bool = True) -> None:
    """The execution backend (``backend``: ``--workers/--scheduler/--dask``), ``--out``, ``--format``
    (``formats``: the file format of the result tables), ``--no-figures`` and ``--quiet``."""
    if backend:
        add_backend_arguments(p)
    p.add_argument("--out", default=default_out, help=f"output folder (default ./{default_out})")
    if formats:
        p.add_argument("--format", choices=FORMATS, default="csv",
                       help="result tables as csv (default) or parquet (the float64 values unrounded, with types: "
                            "smaller and faster to load for large results)")
    add_figures_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")


@dataclass
class Sweep:
    """What a sweep verb runs: the system, the other parameters, the swept name and values,
    the backend and the output folder."""

    system: Any
    base: dict[str, float]
    name: str
    values: np.ndarray
    backend: Backend
    out: Path
    gear: GearContext | None = None

    def view(self, result: Any) -> Any:
        """``result`` for plotting: against the physical axis with ``--gear``, else itself."""
        return self.gear.view(result) if self.gear else result

    def columns(self, cols: list[Any]) -> list[Any]:
        """The table's columns, with the physical ones beside with ``--gear``."""
        return self.gear.columns(cols) if self.gear else cols

    def meta(self) -> dict[str, Any]:
        """What the JSON beside the results says of the parameters (and of the gear pair)."""
        return {"base": self.base} | ({"gear": self.gear.describe()} if self.gear else {})


def sweep_of(args: argparse.Namespace) -> Sweep:
    """The sweep of a sweep verb's arguments (UsageError if they are inconsistent); creates --out."""
    system, base = resolve_system(args)
    name, values = sweep_values(args, system, base)
    return Sweep(system, base, name, values, backend_from_args(args), output_dir(args.out),
                 gear_context(args, system.name))


def timed_lyapunov_sweep(args: argparse.Namespace, s: Sweep, label: str) -> tuple[OrbitDiagram, float]:
    """The exponents (and section points) over the sweep, with a progress bar; (diagram, wall time s)."""
    cb = progress_for(args, len(s.values), f"{label} over {s.name}")
    t0 = time.monotonic()
    d = lyapunov_sweep(s.system, s.name, s.values, base=s.base, x0=args.x0, steps_per_period=args.steps_per_period,
                       n_transient=args.transient, n_periods=args.periods, n_record=min(args.record, args.periods),
                       backend=s.backend, progress=cb)
    return d, time.monotonic() - t0


def progress_for(args: argparse.Namespace, total: int, label: str) -> Callable[[int], None] | None:
    """The progress callback (``n`` more done) of a bar on stderr, or None with ``--quiet``."""
    return None if args.quiet else Progress(total, label).update


def write_json(path, obj: Any) -> None:
    with open(path, "w") as fh:
        json.dump(obj, fh, indent=2)
