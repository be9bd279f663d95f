"""The built-in forced systems by name, for the sweep verbs (``--system``).

Here rather than in :mod:`gear_sim.systems`, so that the generic module does not
import the gear pair (:mod:`gear_sim.model` imports :mod:`gear_sim.systems`).
"""
from __future__ import annotations

from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR, ForcedSystem

#: name -> system
SYSTEMS: dict[str, ForcedSystem] = {s.name: s for s in (GEAR_PAIR, DUFFING, LINEAR_OSCILLATOR)}


def get_system(name: str) -> ForcedSystem:
    """A built-in system by name: 'gear_pair', 'duffing' or 'linear_oscillator'."""
    try:
        return SYSTEMS[name]
    except KeyError:
        raise ParameterError(f"unknown system {name!r}; choose one of {sorted(SYSTEMS)}") from None
