"""``gear-adrc VERB ...``: observer/controller figures, the five-band table, evaluation."""
from __future__ import annotations

import sys
from typing import Sequence

from gear_sim.cli import dispatch

VERBS: dict[str, str] = {
    "observer-figure": "gear_adrc.cli.observer_figure",
    "control-figure": "gear_adrc.cli.control_figure",
    "table": "gear_adrc.cli.table",
    "evaluate": "gear_adrc.cli.evaluate",
}


def main(argv: Sequence[str] | None = None) -> int:
    return dispatch("gear-adrc", VERBS, "ADRC of the gear pair: offline closed loop, figures and metrics.", argv)


if __name__ == "__main__":
    sys.exit(main())
