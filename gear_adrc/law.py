"""The control law of the ADRC controller, defined once (no ROS, no numba).

Pure functions of floats: :class:`gear_adrc.controller.Controller` calls them once per
sample, and the batched kernel (:mod:`gear_adrc.batch_kernel`) calls the same functions
compiled (:mod:`gear_adrc.compiled`).  Equations: docs/model.md, the controller section.

* active compensation (observers ``han`` and ``linear``): ``v = -z3 / b0``; with the
  disturbance cancelled the gear obeys u'' + 2ξu' + f(u) = fav;
* PD + compensation (observer ``plain``): ``v = (kp (r - z1) - kd z2 - z3) / b0``;
* then the rate limit ``|v_k - v_{k-1}| <= dv_max`` (dv_max = rate_limit h) and the
  output limit ``|v_k| <= out_lim``.
"""
from __future__ import annotations

#: the law's gains tuple ``law`` of :func:`compensation`, in this order
LAW = ("kp", "kd", "r", "inv_b0")


def law_gains(config) -> tuple[float, float, float, float]:
    """The :data:`LAW` tuple (kp, kd, setpoint, 1/b0) of a :class:`gear_adrc.config.ControllerConfig`."""
    return (float(config.kp), float(config.kd), float(config.setpoint), 1.0 / config.b0)


def compensation(z1: float, z2: float, z3: float, plain: bool, law: tuple[float, float, float, float]) -> float:
    """The raw control from the estimates (before the limits); ``plain``: the PD law of the plain observer."""
    kp, kd, r, inv_b0 = law
    if plain:
        return (kp * (r - z1) - kd * z2 - z3) * inv_b0
    return -z3 * inv_b0


def limit(v: float, v_prev: float, dv_max: float, out_lim: float) -> float:
    """``v`` rate-limited to ``v_prev ± dv_max`` and then clamped to ``±out_lim`` (inf: no limit)."""
    if v > v_prev + dv_max:
        v = v_prev + dv_max
    elif v < v_prev - dv_max:
        v = v_prev - dv_max
    if v > out_lim:
        v = out_lim
    elif v < -out_lim:
        v = -out_lim
    return v


__all__ = ["LAW", "compensation", "law_gains", "limit"]
