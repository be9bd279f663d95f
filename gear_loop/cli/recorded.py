"""The arguments that name a recorded session and how to read it, shared by ``report`` and ``evaluate``."""
from __future__ import annotations

import argparse
from pathlib import Path

from gear_sim.cli.common import UsageError, positive_float


def add_recording_arguments(g: argparse._ActionsContainer, omega_help: str, settle_help: str) -> None:
    """``--omega``, ``--scenario``, ``--namespace`` and ``--settle`` on a parser or argument group."""
    g.add_argument("--omega", type=positive_float("--omega"), default=None, help=omega_help)
    g.add_argument("--scenario", default=None, metavar="YAML",
                   help="the session's scenario file (default: found in or beside the recording)")
    g.add_argument("--namespace", default="", help="namespace the loop ran in (default: none, /gear/...)")
    g.add_argument("--settle", type=positive_float("--settle", inclusive=True), default=None, metavar="T",
                   help=settle_help)


def recorded_session(args: argparse.Namespace) -> Path:
    """``args.session`` checked to be a file; UsageError if it is not (with a hint at its ``.part``)."""
    session = Path(args.session)
    if not session.is_file():
        hint = ""
        part = session.with_name(session.name + ".part")
        if part.is_file():
            hint = f" (there is {part.name}: turn it into a valid file with 'gear-sim recover {part}')"
        raise UsageError(f"SESSION {session}: no such file{hint}")
    return session
