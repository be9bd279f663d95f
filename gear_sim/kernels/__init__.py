"""Compiled sweep kernels, generated for each :class:`~gear_sim.systems.ForcedSystem`.

The analysis must work for any periodically forced planar system, yet run at
compiled speed with numba's on-disk cache.  numba cannot cache a function that
takes another jitted function as an argument, so for each system we write a
small module (the templates of the kernel families, :mod:`~gear_sim.kernels.sweeps`
and :mod:`~gear_sim.kernels.search`, with the RK4 steps of :mod:`~gear_sim.kernels.steps`
and the system's ``field``, ``jacobian`` and ``forcing`` imported as globals) into a
cache folder and import it (:mod:`~gear_sim.kernels.cache`); numba then caches its
machine code beside it, and every worker process reuses it.

Every kernel advances a *batch* of independent trajectories ("lanes") in
lock-step, so the CPU overlaps their dependency chains; results of a lane do
not depend on the other lanes.  The forcing channels are tabulated once per
period (``steps_per_period`` fixed steps of h = T/N, stages at k h/2), so an
RK4 step costs arithmetic only.
"""
from __future__ import annotations

from types import ModuleType
from typing import Any

from gear_sim.kernels.cache import cache_dir, load_generated
from gear_sim.kernels.search import (SEARCH_TEMPLATE, STATUS_CAPTURED, STATUS_DIVERGED, STATUS_PERIODIC,
                                     STATUS_RECURRENT, STATUS_UNRESOLVED)
from gear_sim.kernels.steps import STEPS, forcing_at_nodes, node_name
from gear_sim.kernels.sweeps import HEADER, HELD_TEMPLATE, LANE_STEP_HEAD, SWEEP_TEMPLATE

__all__ = ["STATUS_CAPTURED", "STATUS_DIVERGED", "STATUS_PERIODIC", "STATUS_RECURRENT", "STATUS_UNRESOLVED",
           "cache_dir", "forcing_at_nodes", "kernel_spec", "kernels_for", "load_generated", "load_kernels",
           "node_name", "kernel_source"]

#: the whole template of a system's kernel module (both families share the lane stepping)
KERNEL_TEMPLATE = HEADER + "\n" + SWEEP_TEMPLATE + "\n" + SEARCH_TEMPLATE + "\n" + HELD_TEMPLATE


def _qualname(fn: Any) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    mod, name = py.__module__, py.__name__
    if mod == "__main__" or "<locals>" in py.__qualname__:
        raise ValueError(f"{name}: system functions must be module-level and importable "
                         f"(defined in a module, not in __main__ or a closure)")
    return mod, name


def kernel_spec(system: Any) -> dict[str, Any]:
    """The picklable description of a system that :func:`load_kernels` compiles."""
    fm, fn = _qualname(system.field)
    jm, jn = _qualname(system.jacobian)
    gm, gn = _qualname(system.forcing)
    return dict(name=system.name, field_mod=fm, field_name=fn, jac_mod=jm, jac_name=jn,
                forcing_mod=gm, forcing_name=gn, n_params=system.n_params,
                freq_index=system.frequency_index)


def kernel_source(spec: dict[str, Any]) -> str:
    """The Python source of the kernel module of a system spec (:func:`kernel_spec`)."""
    n = spec["n_params"]
    ptuple_j = ", ".join(f"PT[{i}, j]" for i in range(n)) + ("," if n == 1 else "")
    head = LANE_STEP_HEAD.format(ptuple_j=ptuple_j, tabulated_forcing=STEPS["tabulated_forcing"])
    return KERNEL_TEMPLATE.format(
        ptuple_j=ptuple_j, ptuple_row=", ".join(f"p_row[{i}]" for i in range(n)) + ("," if n == 1 else ""),
        lane_step_head=head, **STEPS, **spec)


def load_kernels(spec: dict[str, Any]) -> ModuleType:
    """Generate (once) and import the kernel module for a system spec."""
    return load_generated(f"gear_sim_kernels_{spec['name']}", kernel_source(spec))


def kernels_for(system: Any) -> ModuleType:
    """The compiled kernels (``poincare``, ``poincare_lyapunov``, ``trajectory``, ``find_attractors``) of a system."""
    return load_kernels(kernel_spec(system))
