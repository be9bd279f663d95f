"""The gear pair in plain Python floats, without numba: what a node computes per sample.

A node that runs one sample at a time (the plant node, the controller node) would load numba
(about 60 MB of resident memory, with llvmlite and scipy) for a step that costs microseconds.
This module holds what such a node needs without it:

* :func:`unit_backlash`, the backlash f(u) (docs/model.md), defined here once; :mod:`gear_sim.model`
  compiles it;
* :data:`INITIAL_STATE`, the gear pair's default initial state (the plant's ``initial_u``, ``initial_du``);
* :func:`disturbance`, the lumped disturbance x3 at (x1, t);
* :func:`held_step`, the plant's held-input step (``substeps`` RK4 steps over [t, t + h) with v held),
  generated from the one tableau (:func:`gear_sim.integrate.rk4_step_source`) like the compiled kernels.

:func:`disturbance` and :func:`held_step` are the same arithmetic, in the same order, as
``gear_sim.model.gear_disturbance`` and the compiled ``rk4_held`` kernel (numba compiles without
fast-math: no reassociation, no fused multiply-add), so they return the same doubles bit for bit;
test/test_sim_plain.py holds them to that.  Only products that the compiled code forms left to right
from loop-invariant factors are computed once (``-2.0 * xi``, ``fe * omega * omega``, ``0.5 * dt``).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

from gear_sim.integrate import RK4_C, rk4_step_source
from gear_sim.spec import ParamSpec

#: the gear pair's default initial state (u, u'): teeth in mesh, at rest (the plant's initial_u, initial_du)
INITIAL_STATE: tuple[ParamSpec, ParamSpec] = (
    ParamSpec("initial_u", float, 1.2, None, None, read_only=True, description="initial displacement u(0)"),
    ParamSpec("initial_du", float, 0.0, None, None, read_only=True, description="initial velocity u'(0)"),
)


def unit_backlash(u: float) -> float:
    """The backlash function f(u) (docs/model.md), defined once: u-1 (u>1), 0 (|u|<=1), u+1 (u<-1).

    Pure Python floats (what a per-sample observer calls); ``gear_sim.model.backlash`` is the
    same function compiled for the kernels, ``gear_sim.model.backlash_array`` as a numpy ufunc.
    """
    if u > 1.0:
        return u - 1.0
    if u < -1.0:
        return u + 1.0
    return 0.0


def disturbance(x1: float, t: float, p: Sequence[float]) -> float:
    """The lumped disturbance x3 = fe ω² cos ωt - k1 cos(ωt) f(x1); p = (xi, k1, fe, fav, omega)."""
    c = math.cos(p[4] * t)
    return p[2] * p[4] * p[4] * c - p[1] * c * unit_backlash(x1)


def _backlash_expr(u: str) -> str:
    return f"({u} - 1.0 if {u} > 1.0 else ({u} + 1.0 if {u} < -1.0 else 0.0))"


def _held_source() -> str:
    """Source of :func:`held_step`: the gear field inlined into the RK4 step written from the tableau."""
    ind = " " * 8
    nodes: dict[float, str] = {}
    for c in RK4_C:
        nodes.setdefault(float(c), "abcdefgh"[len(nodes)])
    lines = []
    for c, n in nodes.items():
        when = "ts" if c == 0.0 else "ts + dt" if c == 1.0 else "ts + hdt" if c == 0.5 else f"ts + {c!r} * dt"
        q = f"cos(w * ({when}))"
        # the field's factors at this node: (1 + k1 q0) and fe w^2 q0 (the compiled code forms both so)
        lines.append(f"{ind}{n}_q = {q}; {n}_g = 1.0 + k1 * {n}_q; {n}_f = a * {n}_q")

    def rate(i: int, s: Sequence[str]) -> str:
        n = nodes[float(RK4_C[i])]
        return f"{s[1]}, (m2xi * {s[1]} - {n}_g * {_backlash_expr(s[0])} + fav + {n}_f + v)"

    step = rk4_step_source(("x1", "x2"), ("x1", "x2"), "dt", rate, "", ind)
    # 0.5 * dt * k is (0.5 * dt) * k: the same double with 0.5 * dt formed once
    step = [line.replace("0.5 * dt * ", "hdt * ").replace("dt / 6.0 * ", "dt6 * ") for line in step]
    return "\n".join([
        "def held_step(p, x1, x2, t, h, substeps, v):",
        "    xi, k1, fe, fav, w = p",
        "    m2xi = -2.0 * xi",
        "    a = fe * w * w",
        "    dt = h / substeps",
        "    hdt = 0.5 * dt",
        "    dt6 = dt / 6.0",
        "    for k in range(substeps):",
        "        ts = t + k * dt",
        *lines, *step,
        "    return x1, x2", ""])


HELD_STEP_SOURCE = _held_source()
_ns: dict = {"cos": math.cos}
exec(compile(HELD_STEP_SOURCE, "<gear_sim.plain.held_step>", "exec"), _ns)
#: ``held_step(p, x1, x2, t, h, substeps, v) -> (x1, x2)``: one interval [t, t + h) with v held,
#: ``substeps`` RK4 steps; p = (xi, k1, fe, fav, omega) as floats (the compiled ``rk4_held``'s arguments)
held_step: Callable[..., tuple[float, float]] = _ns["held_step"]
held_step.__doc__ = "One interval [t, t + h) with v held, ``substeps`` RK4 steps; returns (x1, x2)."
