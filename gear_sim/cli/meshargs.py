"""``--mesh-table``, ``--ste-table``, ``--harmonics``, ``--table-points``: the verbs that take ``--system``
run the gear pair driven by mesh tables (gear_sim.mesh; docs/model.md, "Mesh tables") when given one."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gear_sim.cli.common import UsageError, positive_int
from gear_sim.mesh import DEFAULT_HARMONICS, TableError, mesh_model, read_table
from gear_sim.mesh.physical import pair_mesh_model
from gear_sim.params import GearParams, ParameterError


def add_table_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("mesh tables (docs/model.md, 'Mesh tables')")
    g.add_argument("--mesh-table", default=None, metavar="FILE",
                   help="mesh stiffness over one mesh cycle, CSV phase,k (normalised by its mean; with --gear "
                        "phase,k_N_per_m or phase,k_N_per_um, replacing the gear file's); default: 1 + k1 cos θ")
    g.add_argument("--ste-table", default=None, metavar="FILE",
                   help="static transmission error over one mesh cycle, CSV phase,e (e/b) or phase,e_um (with "
                        "--gear: phase,e_um, replacing the gear file's); default: fe cos θ")
    form = g.add_mutually_exclusive_group()
    form.add_argument("--harmonics", type=positive_int("--harmonics"), default=None,
                      help=f"hold the tables as Fourier series of N harmonics (default {DEFAULT_HARMONICS}, "
                           "or as many as the tables resolve)")
    form.add_argument("--table-points", type=positive_int("--table-points", 8), default=None,
                      help="hold the tables as periodic cubic splines resampled on M points instead")


def cli_tables(args: argparse.Namespace) -> dict[str, Path]:
    """The tables of ``--mesh-table``/``--ste-table`` as kind -> path (they replace a gear file's)."""
    return {kind: Path(v) for kind, v in (("stiffness", getattr(args, "mesh_table", None)),
                                          ("ste", getattr(args, "ste_table", None))) if v is not None}


def resolve_table_system(args: argparse.Namespace, gear: Any = None) -> tuple[Any, dict[str, float]]:
    """The table-driven system and its parameters (defaults or the gear pair ``gear``'s operating point,
    the tables, --set): UsageError naming a bad one.  With a gear pair (gear_sim.cli.gearargs.GearContext)
    its tables in N/m and µm (the gear file's or those of the flags) are made dimensionless by its scales."""
    if args.system != "gear_pair":
        raise UsageError(f"--mesh-table/--ste-table drive the gear pair; --system is {args.system!r}")
    sets = dict(args.sets)
    pair = gear.pair if gear is not None else None
    for name, flag, kind in (("k1", "--mesh-table", "stiffness"), ("fe", "--ste-table", "ste")):
        given = getattr(args, flag[2:].replace("-", "_")) is not None or \
            (pair is not None and getattr(pair, f"{kind}_table") is not None)
        if name in sets and given:
            raise UsageError(f"--set {name}: {flag if pair is None else 'the ' + kind + ' table'} gives it; scale "
                             f"the table with --set {'k_scale' if name == 'k1' else 'e_scale'}=VALUE instead")
    dims = {n: sets.pop(n) for n in ("xi", "k1", "fe", "fav", "omega") if n in sets}
    e = None
    try:
        if pair is None:
            g = GearParams(**dims)
            k = read_table(args.mesh_table, "stiffness") if args.mesh_table is not None else None
            e = read_table(args.ste_table, "ste") if args.ste_table is not None else None
            model = mesh_model(k, e, harmonics=args.harmonics, points=args.table_points, base=g)
        else:
            model = pair_mesh_model(pair, gear.params.with_(**dims), gear.backlash_um, harmonics=args.harmonics,
                                    points=args.table_points)
    except TableError as exc:
        raise UsageError(str(exc)) from None
    except ParameterError as exc:
        raise UsageError(f"--set: {exc}") from None
    if e is not None and e.unit == "um" and "e_scale" not in sets:
        raise UsageError(f"{e.path}: the STE is in µm (column e_um): give --set e_scale=1/b, "
                         f"b the backlash half-width in µm, to make it e/b (or give the pair with --gear)")
    base = dict(model.params)
    for name, value in sets.items():
        if name not in base:
            raise UsageError(f"--set {name}: unknown parameter of {model.system.name}; known: xi, fav, omega, "
                             f"k_scale, e_scale, k1 (without --mesh-table), fe (without --ste-table) and the "
                             f"coefficients {model.system.param_names[5]}..{model.system.param_names[-1]}")
        base[name] = value
    try:
        model.system.param_vector(base)
    except ParameterError as exc:
        raise UsageError(f"--set: {exc}") from None
    return model.system, base
