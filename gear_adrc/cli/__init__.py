"""``gear-adrc VERB ...``: observer/controller figures, the five-band table.

The installed ``gear-adrc`` command is :func:`gear_loop.cli.adrc_main`, which
adds ``evaluate`` (it reads recorded sessions, so it lives in gear_loop).
"""
from __future__ import annotations

from typing import Sequence

from gear_sim.cli import dispatch

VERBS: dict[str, str] = {
    "observer-figure": "gear_adrc.cli.observer_figure",
    "control-figure": "gear_adrc.cli.control_figure",
    "table": "gear_adrc.cli.table",
    "map": "gear_adrc.cli.map",
    "robustness": "gear_adrc.cli.robustness",
    "tune": "gear_adrc.cli.tune",
    "speed-sweep": "gear_adrc.cli.speed_sweep",
}
#: what ``gear-adrc --help`` says first
DESCRIPTION = "ADRC of the gear pair: offline closed loop, figures and metrics."


def main(argv: Sequence[str] | None = None) -> int:
    """gear_adrc's own verbs; the ``gear-adrc`` command adds ``evaluate`` (:mod:`gear_loop.cli`)."""
    return dispatch("gear-adrc", VERBS, DESCRIPTION, argv)
