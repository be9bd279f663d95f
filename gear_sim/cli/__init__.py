"""``gear-sim VERB ...``: one module per verb (as ros2cli's verbs).

:data:`VERBS` are gear_sim's own verbs (analysis, recovery).  The installed
``gear-sim`` command is :func:`gear_loop.cli.sim_main`, which adds the verbs
that need the controller as well (``report``, ``session``); gear_sim itself
never imports gear_adrc or gear_loop.

Each verb module defines ``DESCRIPTION``, ``add_arguments(parser)`` and
``run(args) -> int``.  Errors of the user's making raise
:class:`gear_sim.cli.common.UsageError` (or a ParameterError or BackendError of what the verb calls:
exit status 2, message on stderr; :func:`gear_sim.cli.common.run_verb`).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Mapping, Sequence

#: verb -> module, imported only when used
VERBS: dict[str, str] = {
    "bifurcation": "gear_sim.cli.bifurcation",
    "lyapunov": "gear_sim.cli.lyapunov",
    "bands": "gear_sim.cli.bands",
    "response": "gear_sim.cli.response",
    "physical": "gear_sim.cli.physical",
    "basins": "gear_sim.cli.basins",
    "continuation": "gear_sim.cli.continuation",
    "map": "gear_sim.cli.map",
    "recover": "gear_sim.cli.recover",
    "live": "gear_sim.cli.live",
    "orbits": "gear_sim.cli.orbits",
    "speed-sweep": "gear_sim.cli.speed_sweep",
}
#: what ``gear-sim --help`` says first
DESCRIPTION = "Gear pair simulation, nonlinear-dynamics analysis and session tools."


def dispatch(prog: str, verbs: Mapping[str, str], description: str, argv: Sequence[str] | None) -> int:
    from gear_sim.cli.common import run_verb

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    modules = {}
    # Build sub-parsers lazily: only import the verb that was asked for (the first word that is not an
    # option: the top-level parser has no option taking a value), but list every verb in --help.
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for verb, modname in verbs.items():
        if verb == wanted:
            mod = importlib.import_module(modname)
            modules[verb] = mod
            p = sub.add_parser(verb, help=mod.DESCRIPTION, description=mod.DESCRIPTION)
            mod.add_arguments(p)
        else:
            sub.add_parser(verb, help=f"(see '{prog} {verb} --help')", add_help=False)
    args = parser.parse_args(argv)
    try:
        return run_verb(f"{prog} {args.verb}", modules[args.verb], args)
    except KeyboardInterrupt:
        print(f"{prog} {args.verb}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0


def main(argv: Sequence[str] | None = None) -> int:
    """gear_sim's own verbs; the ``gear-sim`` command adds the session verbs (:mod:`gear_loop.cli`)."""
    return dispatch("gear-sim", VERBS, DESCRIPTION, argv)
