"""The ADRC math compiled with numba: the same pure-Python functions, for compiled kernels.

:func:`jit` compiles a pure-Python function (an observer update, the law, fal) with numba,
its callees replaced by their compiled forms (``fal_zoned`` -> ``fal_zoned_nb``,
``unit_backlash`` -> :data:`gear_sim.model.backlash`), inlined where compiled code calls it.
So the batched kernel (:mod:`gear_adrc.batch_kernel`) runs the very functions that
:class:`gear_adrc.controller.Controller` calls in Python; only this module and the kernels
import numba.
"""
from __future__ import annotations

import hashlib
import inspect
import types
from typing import Any, Callable

import numba as nb

from gear_adrc import fal as _fal
from gear_adrc import law as _law
from gear_adrc import observers as _obs
from gear_adrc import window as _win
from gear_sim import plain as _plain
from gear_sim.model import backlash, unit_backlash


def _jit_plain(fn: Callable[..., Any]) -> Any:
    return nb.njit(cache=True, inline="always")(fn)


#: :func:`gear_adrc.fal.fal` compiled
fal_nb = _jit_plain(_fal.fal)
#: :func:`gear_adrc.fal.fal_zoned` compiled
fal_zoned_nb = _jit_plain(_fal.fal_zoned)

#: pure-Python callee -> its compiled form, swapped in by :func:`jit`
COMPILED_CALLEES: dict[Callable[..., Any], Any] = {_fal.fal: fal_nb, _fal.fal_zoned: fal_zoned_nb,
                                                   unit_backlash: backlash}


def jit(fn: Callable[..., Any], cache: bool = False, callees: dict[Callable[..., Any], Any] | None = None) -> Any:
    """``fn`` compiled (numba njit, inlined into its callers), with the callees it names globally
    (:data:`COMPILED_CALLEES`, then ``callees``) bound to their compiled forms; ``fn`` itself is left as
    it is.  ``cache``: keep the machine code on disk (for a function called from Python)."""
    glb = dict(fn.__globals__)
    table = {**COMPILED_CALLEES, **(callees or {})}
    for name in fn.__code__.co_names:
        target = glb.get(name)
        if callable(target) and target in table:
            glb[name] = table[target]
    twin = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = fn.__qualname__
    twin.__module__ = fn.__module__
    if cache:
        return nb.njit(cache=True)(twin)
    return nb.njit(inline="always")(twin)


def _jit_callee(fn: Callable[..., Any]) -> Any:
    """:func:`jit`, and ``fn``'s compiled form registered for the functions compiled after it."""
    COMPILED_CALLEES[fn] = jit(fn)
    return COMPILED_CALLEES[fn]


#: the observer updates compiled, by kind
_jit_callee(_obs.innovation)
han_update = jit(_obs.han_update)
plain_update = jit(_obs.plain_update)
#: the observer updates for errors inside both fal zones (fal_zoned's linear branch, :func:`gear_adrc.fal.fal_in_zone`):
#: the same doubles as han_update / plain_update there, with no branch or power left, so that the
#: batched kernel's loop over a block of lanes vectorises
fal_in_zone_nb = _jit_plain(_fal.fal_in_zone)
_in_zone = {_obs.innovation: jit(_obs.innovation, callees={_fal.fal_zoned: fal_in_zone_nb})}
han_update_in_zone = jit(_obs.han_update, callees=_in_zone)
plain_update_in_zone = jit(_obs.plain_update, callees=_in_zone)
#: the law compiled
control_law = jit(_law.control_law)

#: the window statistics compiled (:mod:`gear_adrc.window`): per sample in the kernels,
#: and over a recorded trace for :func:`gear_adrc.metrics.compute_metrics`
for _fn in (_win._error, _win._ratio):
    _jit_callee(_fn)
window_start = _jit_callee(_win.window_start)
window_add = _jit_callee(_win.window_add)
window_finish = _jit_callee(_win.window_finish)
window_of_trace = jit(_win.window_of_trace, cache=True)
#: the plant's excitation phase (gear_sim.plain): its exact anchor, and its substep rotation with the midpoint factor
phase_anchor = jit(_plain.phase_anchor)
phase_rotation = jit(_plain.phase_rotation)

#: the pure-Python functions compiled here (their source goes into the kernels' cache key)
SOURCES = (_fal.fal, _fal.fal_zoned, _fal.fal_in_zone, unit_backlash, _obs.innovation, _obs.han_update,
           _obs.plain_update, _law.control_law, _win._error, _win._ratio, _win.window_start, _win.window_add,
           _win.window_finish, _plain.phase_anchor, _plain.phase_rotation)


def source_digest(extra: tuple[Callable[..., Any], ...] = ()) -> str:
    """A digest of the source of the functions the kernels inline, so that a generated kernel's
    cache name changes with them (numba's cache tracks only the kernel's own file)."""
    h = hashlib.sha1()
    for fn in SOURCES + tuple(extra):
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()[:12]


__all__ = ["COMPILED_CALLEES", "control_law", "fal_in_zone_nb", "fal_nb", "fal_zoned_nb", "han_update",
           "han_update_in_zone", "jit", "phase_anchor", "phase_rotation", "plain_update", "plain_update_in_zone",
           "source_digest", "window_add", "window_finish", "window_of_trace", "window_start"]
