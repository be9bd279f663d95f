"""The control law of the ADRC controller, defined once (no ROS, no numba).

A pure function of floats: :class:`gear_adrc.controller.Controller` calls it once per
sample, and the batched kernel (:mod:`gear_adrc.batch_kernel`) calls the same function
compiled (:mod:`gear_adrc.compiled`).  Equations: docs/model.md, the controller section.

* active compensation (observers ``han`` and ``linear``): ``v = -z3 / b0``; with the
  disturbance cancelled the gear obeys u'' + 2ξu' + f(u) = fav;
* PD + compensation (observer ``plain``): ``v = (kp (r - z1) - kd z2 - z3) / b0``;
* then the rate limit ``|v_k - v_{k-1}| <= dv_max`` (dv_max = rate_limit h) and the
  output limit ``|v_k| <= out_lim`` (inf: no limit).
"""
from __future__ import annotations

#: the law's gains tuple ``law`` of :func:`control_law`, in this order
LAW = ("kp", "kd", "r", "inv_b0", "dv_max", "out_lim")


def law_gains(config) -> tuple[float, float, float, float, float, float]:
    """The :data:`LAW` tuple of a :class:`gear_adrc.config.ControllerConfig`."""
    c = config
    return (float(c.kp), float(c.kd), float(c.setpoint), 1.0 / c.b0, c.rate_limit * c.h, float(c.output_limit))


def control_law(z1: float, z2: float, z3: float, v_prev: float, plain: bool,
                law: tuple[float, float, float, float, float, float]) -> tuple[float, float]:
    """The control from the estimates: (raw, limited), the law's value before and after the limits.

    ``plain``: the PD law of the plain observer; ``v_prev``: the control returned last (rate limit).
    """
    kp, kd, r, inv_b0, dv_max, out_lim = law
    if plain:
        raw = (kp * (r - z1) - kd * z2 - z3) * inv_b0
    else:
        raw = -z3 * inv_b0
    v = raw
    if v > v_prev + dv_max:
        v = v_prev + dv_max
    elif v < v_prev - dv_max:
        v = v_prev - dv_max
    if v > out_lim:
        v = out_lim
    elif v < -out_lim:
        v = -out_lim
    return raw, v


__all__ = ["LAW", "control_law", "law_gains"]
