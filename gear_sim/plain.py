"""The gear pair in plain Python floats, without numba: what a node computes per sample.

A node that runs one sample at a time (the plant node, the controller node) would load numba
(about 60 MB of resident memory, with llvmlite and scipy) for a step that costs microseconds.
This module holds what such a node needs without it:

* :func:`unit_backlash`, the backlash f(u) (docs/model.md), defined here once; :mod:`gear_sim.model`
  compiles it;
* :data:`INITIAL_STATE`, the gear pair's default initial state (the plant's ``initial_u``, ``initial_du``);
* :func:`disturbance`, the lumped disturbance x3 at (x1, t), and :func:`disturbance_cos` the same given
  cos ωt;
* :func:`held_step`, the plant's held-input step (``substeps`` RK4 steps over [t, t + h) with v held),
  generated from the one tableau (:func:`gear_sim.integrate.rk4_step_source`) like the compiled kernels,
  with the excitation's phase carried as below.

The plant's excitation phase.  The step takes the phase (cos ωt, sin ωt) at the start of the
sample and advances it from substep to substep by the angle addition
``(c, s) <- (c cr - s sr, s cr + c sr)`` with (cr, sr) = (cos ωdt, sin ωdt); the cosine at the
substep's midpoint, the RK4 nodes at dt/2, is (c0 + c1) hm from the two ends, hm = 1 / (2 cos ωdt/2)
(:func:`phase_rotation` gives all three, :func:`phase_source` the recurrence).  So a step costs
arithmetic only: no cos per node.
The plant re-anchors the phase exactly, (cos ωt_k, sin ωt_k) by libm (:func:`phase_anchor`), at
every sample k with k % :data:`PHASE_ANCHOR_SAMPLES` == 0 and whenever ω changes; between anchors
the carried phase stays within 1e-12 of the exact cos ωt (test/test_sim_phase.py).  Every path that
steps the plant computes this same arithmetic: :class:`gear_sim.plant.GearPlant` (this function, or
the same source compiled by numba, :func:`gear_sim.kernels.plant_step`), hence ``simulate`` and the
plant node, and the batched closed loop (:mod:`gear_adrc.batch_kernel`, lanes in lock-step).

:func:`disturbance` and :func:`held_step` are the same arithmetic, in the same order, as
``gear_sim.model.gear_disturbance`` and the compiled step (numba compiles without fast-math: no
reassociation, no fused multiply-add), so they return the same doubles bit for bit;
test/test_sim_plain.py holds them to that.  Loop-invariant factors are formed once (``-2.0 * xi``,
``fe * omega * omega``, ``fav + v``, ``0.5 * dt``, the midpoint factor), every path the same way.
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

#: the plant re-anchors its excitation phase exactly (libm cos and sin) every this many samples
PHASE_ANCHOR_SAMPLES = 64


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
    return disturbance_cos(x1, math.cos(p[4] * t), p)


def disturbance_cos(x1: float, c: float, p: Sequence[float]) -> float:
    """:func:`disturbance` given c = cos ωt (``gear_sim.model.gear_disturbance_cos``'s arithmetic)."""
    return p[2] * p[4] * p[4] * c - p[1] * c * unit_backlash(x1)


def phase_anchor(omega: float, t: float) -> tuple[float, float]:
    """The exact phase (cos ωt, sin ωt) by libm: what the plant re-anchors to."""
    wt = omega * t
    return math.cos(wt), math.sin(wt)


def phase_rotation(omega: float, h: float, substeps: int) -> tuple[float, float, float]:
    """(cr, sr, hm): cos and sin of ω dt, dt = h / substeps, the rotation that advances the phase by one
    substep, and hm = 1 / (2 cos ωdt/2) = 0.5 / sqrt((1 + cr) / 2), which turns the sum of a substep's
    end cosines into its midpoint's."""
    w = omega * (h / substeps)
    cr = math.cos(w)
    return cr, math.sin(w), 0.5 / math.sqrt(0.5 * (1.0 + cr))


def phase_source(c: str, s: str, node: Callable[[int], str], indent: str) -> list[str]:
    """Source lines that give the RK4 nodes of a substep, t, t + dt/2 and t + dt (``node(0..2)``), their
    cos ωt: the phase ``c, s`` advanced by the rotation ``cr, sr`` to the substep's end (where ``c, s``
    stay, for the next substep) and the midpoint's from the two ends times ``hm``
    (:func:`phase_rotation`): the one recurrence of every plant step."""
    if sorted(set(float(x) for x in RK4_C)) != [0.0, 0.5, 1.0]:
        raise RuntimeError(f"the phase recurrence needs the RK4 nodes 0, 1/2 and 1, got {RK4_C}")
    return [f"{indent}{node(0)} = {c}",
            f"{indent}{c}, {s} = {c} * cr - {s} * sr, {s} * cr + {c} * sr",
            f"{indent}{node(2)} = {c}",
            f"{indent}{node(1)} = ({node(0)} + {node(2)}) * hm"]


def _backlash_expr(u: str) -> str:
    return f"({u} - 1.0 if {u} > 1.0 else ({u} + 1.0 if {u} < -1.0 else 0.0))"


def _held_source() -> str:
    """Source of :func:`held_step`: the gear field inlined into the RK4 step written from the tableau."""
    ind = " " * 8
    nodes: dict[float, str] = {}
    for c in RK4_C:
        nodes.setdefault(float(c), "abcdefgh"[len(nodes)])
    names = list(nodes.values())
    lines = phase_source("pc", "ps", lambda i: f"{names[i]}_q", ind)
    # the field's factors at each node: the stiffness 1 + k1 q and the forcing fe w^2 q + (fav + v)
    lines += [f"{ind}{n}_g = 1.0 + k1 * {n}_q; {n}_f = a * {n}_q + fv" for n in names]

    def rate(i: int, s: Sequence[str]) -> str:
        n = nodes[float(RK4_C[i])]
        return f"{s[1]}, (m2xi * {s[1]} - {n}_g * {_backlash_expr(s[0])} + {n}_f)"

    step = rk4_step_source(("x1", "x2"), ("x1", "x2"), "dt", rate, "", ind)
    # 0.5 * dt * k is (0.5 * dt) * k: the same double with 0.5 * dt formed once
    step = [line.replace("0.5 * dt * ", "hdt * ").replace("dt / 6.0 * ", "dt6 * ") for line in step]
    return "\n".join([
        "def held_step(p, x1, x2, pc, ps, cr, sr, hm, h, substeps, v):",
        "    xi, k1, fe, fav, w = p",
        "    m2xi = -2.0 * xi",
        "    a = fe * w * w",
        "    fv = fav + v",
        "    dt = h / substeps",
        "    hdt = 0.5 * dt",
        "    dt6 = dt / 6.0",
        "    for k in range(substeps):",
        *lines, *step,
        "    return x1, x2, pc, ps", ""])


HELD_STEP_SOURCE = _held_source()
_ns: dict = {}
exec(compile(HELD_STEP_SOURCE, "<gear_sim.plain.held_step>", "exec"), _ns)
#: ``held_step(p, x1, x2, pc, ps, cr, sr, hm, h, substeps, v) -> (x1, x2, pc, ps)``: one interval [t, t + h)
#: with v held, ``substeps`` RK4 steps; p = (xi, k1, fe, fav, omega) as floats; (pc, ps) the phase
#: (cos ωt, sin ωt) at t, returned at t + h; (cr, sr, hm) = :func:`phase_rotation`
held_step: Callable[..., tuple[float, float, float, float]] = _ns["held_step"]
held_step.__doc__ = ("One interval [t, t + h) with v held, ``substeps`` RK4 steps, the phase (pc, ps) at t "
                     "advanced by (cr, sr) a substep, its midpoints from hm; returns (x1, x2, pc, ps) at t + h.")
