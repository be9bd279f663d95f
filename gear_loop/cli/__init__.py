"""The ``gear-sim`` and ``gear-adrc`` commands: gear_sim's and gear_adrc's verbs plus this layer's.

The verbs that need both packages live here (``report``, ``session``,
``evaluate``); each is a module with ``DESCRIPTION``, ``add_arguments`` and
``run`` like the others, and :func:`gear_sim.cli.dispatch` runs them.
"""
from __future__ import annotations

from typing import Sequence

from gear_adrc import cli as adrc_cli
from gear_sim import cli as sim_cli

#: gear-sim's verbs: gear_sim's own, then the session's
SIM_VERBS: dict[str, str] = {**sim_cli.VERBS,
                             "report": "gear_loop.cli.report",
                             "session": "gear_loop.cli.session"}
#: gear-adrc's verbs: gear_adrc's own, then the evaluation of a recording
ADRC_VERBS: dict[str, str] = {**adrc_cli.VERBS,
                              "evaluate": "gear_loop.cli.evaluate"}


def sim_main(argv: Sequence[str] | None = None) -> int:
    """``gear-sim VERB ...`` (and ``python -m gear_loop.cli VERB ...``)."""
    return sim_cli.dispatch("gear-sim", SIM_VERBS, sim_cli.DESCRIPTION, argv)


def adrc_main(argv: Sequence[str] | None = None) -> int:
    """``gear-adrc VERB ...`` (and ``python -m gear_loop.cli.adrc VERB ...``)."""
    return sim_cli.dispatch("gear-adrc", ADRC_VERBS, adrc_cli.DESCRIPTION, argv)
