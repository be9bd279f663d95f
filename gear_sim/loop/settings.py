"""The plant's run-time parameter changes (no ROS): checked when asked, in force at the next sample boundary.

A change is checked against its :class:`~gear_sim.spec.ParamSpec` (type, bounds, read-only) and, for the
gear pair's parameters, as a whole :class:`~gear_sim.params.GearParams` with the changes already accepted;
accepted ones wait (:meth:`PendingChanges.accept`) until the loop takes them between two samples
(:meth:`PendingChanges.apply`), so that a sample is never integrated with half a change.
"""
from __future__ import annotations

import threading
from typing import Any, Iterable, Mapping, MutableMapping, Optional

from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import GearPlant
from gear_sim.spec import ParamSpec, check_change


class PendingChanges:
    """Accepted run-time changes of a plant's parameters, waiting for the next sample boundary.

    Parameters
    ----------
    specs : the plant's parameter table by name (:data:`gear_sim.nodes.params.PLANT_PARAMETERS`).
    gear_fields : the names that are the gear pair's (:class:`GearParams` fields).
    """

    def __init__(self, specs: Mapping[str, ParamSpec], gear_fields: Iterable[str]) -> None:
        self.specs = dict(specs)
        self.gear_fields = tuple(gear_fields)
        self._lock = threading.Lock()  # the parameter services' callbacks and the loop
        self._pending: dict[str, Any] = {}

    def check(self, plant: GearPlant, changes: Mapping[str, Any]) -> Optional[str]:
        """Why these changes are refused (naming the parameter and the bound), or None."""
        for name, value in changes.items():
            reason = check_change(self.specs, name, value)
            if reason is not None:
                return reason
        gear = {k: v for k, v in changes.items() if k in self.gear_fields}
        if gear:
            with self._lock:
                base = {k: self._pending.get(k, getattr(plant.params, k)) for k in self.gear_fields}
            try:
                GearParams(**{**base, **gear})
            except ParameterError as exc:
                return str(exc)
        return None

    def accept(self, changes: Mapping[str, Any]) -> None:
        """Changes that were checked and set: in force from the next boundary."""
        with self._lock:
            self._pending.update({k: v for k, v in changes.items() if k in self.specs})

    def apply(self, plant: GearPlant, settings: MutableMapping[str, Any]) -> dict[str, Any]:
        """At a sample boundary: the waiting changes into the plant and ``settings``; returns them ({} if none)."""
        with self._lock:
            if not self._pending:
                return {}
            changes, self._pending = self._pending, {}
        gear = {k: changes[k] for k in self.gear_fields if k in changes}
        if gear:
            plant.set_params(plant.params.with_(**gear))
        if "noise_std" in changes:
            plant.noise_std = float(changes["noise_std"])
        if "actuator_limit" in changes:
            plant.set_actuator_limit(changes["actuator_limit"])
        if "control_enable_time" in changes:
            plant.set_control_enable_time(changes["control_enable_time"])
        settings.update(changes)
        return changes
