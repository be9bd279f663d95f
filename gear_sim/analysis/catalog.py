"""The built-in forced systems by name, for the sweep verbs (``--system``).

Here rather than in :mod:`gear_sim.systems`, so that the generic module does not
import the gear pair (:mod:`gear_sim.model` imports :mod:`gear_sim.systems`).
"""
from __future__ import annotations

import importlib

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


def system_ref(system: ForcedSystem) -> str:
    """A picklable reference to a system, for tasks run elsewhere: its name if built in,
    else ``module:attribute`` of the module-level variable holding it (the module of its field)."""
    if SYSTEMS.get(system.name) is system:
        return system.name
    mod = importlib.import_module(getattr(system.field, "py_func", system.field).__module__)
    for attr, value in vars(mod).items():
        if value is system:
            return f"{mod.__name__}:{attr}"
    raise ParameterError(f"system {system.name!r} is neither built in nor a module-level variable of "
                         f"{mod.__name__}; define it at module level to run it on other processes")


def resolve_system(ref: str) -> ForcedSystem:
    """The system of :func:`system_ref`."""
    if ":" not in ref:
        return get_system(ref)
    mod, attr = ref.split(":", 1)
    return getattr(importlib.import_module(mod), attr)
