"""Standard diagnostics of the loop: OK / WARN / ERROR from the loop statistics (pure Python, no ROS imports).

Each node publishes one ``diagnostic_msgs/DiagnosticStatus`` per diagnostics period on the absolute
``/diagnostics`` topic (the ROS convention, read by rqt_robot_monitor, the diagnostic aggregator and
Foxglove's diagnostics panels).  Its level judges the *last period* (the change of the counters since the
previous status), so that a loop that recovers returns to OK; its key-value pairs are all the loop
statistics (:meth:`PlantLoopStats.fields <gear_sim.loop.stats.PlantLoopStats.fields>`, cumulative) and
the counts of the period.

Rules (thresholds: :class:`Thresholds`, owned here once):

plant
    ERROR: fail-safe (zero control: the controller silent) in the period; deadline misses in more than
    ``miss_error`` of its samples.
    WARN: deadline misses in more than ``miss_warn`` of its samples; decayed (stale) controls; rejected
    (non-finite) controls; lost answers; schedule overruns; no sample at all in the period.
controller
    ERROR: a watchdog trip (no measurement for ``measurement_timeout``) in the period; more than
    ``reject_error`` of the measurements rejected.
    WARN: rejected measurements; lost measurements (predicted through); corrections too late to replay;
    observer re-initialisations; no measurement at all in the period.

A managed node that is not active (its lifecycle state, the key ``lifecycle_state``) says so in the
OK message, and its silence by design is no WARN: a plant that is not active runs no sample; an
unconfigured controller answers with v = 0 without processing samples.

:data:`OK`, :data:`WARN`, :data:`ERROR`, :data:`STALE` are the byte values of
``diagnostic_msgs/msg/DiagnosticStatus`` (0, 1, 2, 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Optional

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
#: the suffix of every status name: ``"<node>: loop"``
TASK = "loop"


@dataclass(frozen=True)
class Thresholds:
    """Fractions of the samples of one period above which a status is raised.

    Attributes
    ----------
    miss_warn, miss_error : plant: deadline misses per sample (WARN above ``miss_warn``, ERROR above ``miss_error``).
    reject_error : controller: rejected measurements per received measurement (any: WARN; above this: ERROR).
    """

    miss_warn: float = 0.001
    miss_error: float = 0.05
    reject_error: float = 0.5

    def __post_init__(self) -> None:
        for name in ("miss_warn", "miss_error", "reject_error"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {v!r}")
        if self.miss_warn > self.miss_error:
            raise ValueError(f"miss_warn ({self.miss_warn}) must be <= miss_error ({self.miss_error})")


@dataclass(frozen=True)
class Status:
    """One diagnostic status (``diagnostic_msgs/DiagnosticStatus`` without ROS).

    Attributes
    ----------
    level : :data:`OK`, :data:`WARN`, :data:`ERROR` or :data:`STALE`.
    name : ``"<node's fully qualified name without the leading slash>: loop"``, e.g. ``"robot1/plant: loop"``.
    message : one line: the reasons of the level (``"; "``-separated), or what is well.
    hardware_id : the loop's namespace (``"/"`` or ``"/robot1"``): the plant and controller of one loop share it.
    values : (key, value) pairs, both strings.
    """

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def status_name(fully_qualified_name: str) -> str:
    """``"/robot1/plant"`` -> ``"robot1/plant: loop"``; ``"/plant"`` -> ``"plant: loop"``."""
    return f"{fully_qualified_name.lstrip('/')}: {TASK}"


def hardware_id(fully_qualified_name: str) -> str:
    """The node's namespace: ``"/robot1/plant"`` -> ``"/robot1"``, ``"/plant"`` -> ``"/"``."""
    ns = fully_qualified_name.rsplit("/", 1)[0]
    return ns or "/"


def format_value(v: float) -> str:
    """A statistic as text: integers without a decimal point, others with 6 significant digits, nan as ``nan``."""
    if v != v:
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if float(v).is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.6g}"


class _Judge:
    """Collects (level, reason) pairs; the status is the highest level and its reasons."""

    def __init__(self) -> None:
        self.items: list[tuple[int, str]] = []

    def add(self, level: int, reason: str) -> None:
        self.items.append((level, reason))

    def counts(self, delta: Mapping[str, float], rules: "tuple[tuple[str, int, str], ...]") -> None:
        """For each (key, level, reason with ``{}`` for the count) whose count grew in the period: add it."""
        for key, level, reason in rules:
            if delta.get(key, 0.0) > 0:
                self.add(level, reason.format(format_value(delta[key])))

    def result(self, ok_message: str) -> tuple[int, str]:
        if not self.items:
            return OK, ok_message
        top = max(lvl for lvl, _ in self.items)
        return top, "; ".join(r for lvl, r in self.items if lvl == top)


#: (counter, level, reason) of the rules that only count, in the order their reasons are listed
_PLANT_FAILSAFE = (("failsafe_samples", ERROR,
                    "fail-safe: zero control for {} samples (no control from the controller)"),)
_PLANT_WARNINGS = (("decayed_samples", WARN, "stale control decayed over {} samples"),
                   ("controls_rejected", WARN, "{} non-finite controls rejected"),
                   ("lost_answers", WARN, "{} controls lost"),
                   ("overruns", WARN, "{} schedule overruns (the loop stalled)"))
_CONTROLLER_WARNINGS = (("measurements_lost", WARN, "{} measurements lost (predicted through)"),
                        ("late_corrections", WARN, "{} applied-input corrections too late to replay"),
                        ("observer_resets", WARN, "observer re-initialised {} times"))


@dataclass
class LoopDiagnostics:
    """The status of one node's loop, period after period.

    Parameters
    ----------
    node : ``"plant"`` or ``"controller"``: which rules apply.
    fully_qualified_name : the node's name with its namespace (``"/robot1/plant"``).
    thresholds : see :class:`Thresholds`.
    """

    node: str
    fully_qualified_name: str
    thresholds: Thresholds = field(default_factory=Thresholds)
    _last: Optional[dict[str, float]] = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.node not in ("plant", "controller"):
            raise ValueError(f"node must be 'plant' or 'controller', got {self.node!r}")

    def update(self, fields: Mapping[str, float], lifecycle: str = "active") -> Status:
        """The status for the statistics now (``fields()`` of the node's loop statistics); the period is
        the time since the previous call (the first: since the start).  ``lifecycle``: the node's
        lifecycle state label (``unconfigured``, ``inactive``, ``active``)."""
        now = {k: float(v) for k, v in fields.items()}
        last = self._last or {}
        delta = {k: now[k] - last.get(k, 0.0) for k in now}
        self._last = now
        level, message = (self._plant if self.node == "plant" else self._controller)(now, delta, lifecycle)
        values = tuple((k, format_value(v)) for k, v in now.items()) + (("lifecycle_state", lifecycle),)
        period = tuple((f"period_{k}", format_value(delta[k])) for k in self._period_keys() if k in delta)
        return Status(level, status_name(self.fully_qualified_name), message,
                      hardware_id(self.fully_qualified_name), values + period)

    def _period_keys(self) -> tuple[str, ...]:
        if self.node == "plant":
            return ("samples", "deadline_misses", "failsafe_samples", "decayed_samples", "controls_rejected",
                    "lost_answers", "overruns")
        return ("samples", "measurements_rejected", "measurements_lost", "watchdog_trips", "observer_resets",
                "late_corrections")

    def _plant(self, now: dict[str, float], d: dict[str, float], lifecycle: str) -> tuple[int, str]:
        th, j = self.thresholds, _Judge()
        n = d.get("samples", 0.0)
        j.counts(d, _PLANT_FAILSAFE)
        misses = d.get("deadline_misses", 0.0)
        if n > 0 and misses > 0:
            frac = misses / n
            if frac > th.miss_error:
                j.add(ERROR, f"deadline misses in {100 * frac:.3g} % of the samples (> {100 * th.miss_error:g} %)")
            elif frac > th.miss_warn:
                j.add(WARN, f"deadline misses in {100 * frac:.3g} % of the samples (> {100 * th.miss_warn:g} %)")
        j.counts(d, _PLANT_WARNINGS)
        if n <= 0 and lifecycle == "active":
            j.add(WARN, "no sample in the last period")
        rate = now.get("rate_hz_achieved", float("nan"))
        if lifecycle != "active":
            return j.result(f"{lifecycle} (lifecycle): the simulation is paused at t = {now.get('sim_time', 0.0):.4g}")
        ok = f"closed loop: {format_value(now.get('samples', 0.0))} samples, t = {now.get('sim_time', 0.0):.4g}" + (
            f", {rate:.1f} samples/s" if rate == rate else "")
        return j.result(ok)

    def _controller(self, now: dict[str, float], d: dict[str, float], lifecycle: str) -> tuple[int, str]:
        th, j = self.thresholds, _Judge()
        if d.get("watchdog_trips", 0.0) > 0:
            j.add(ERROR, "watchdog: measurements stopped (plant gone?); no control published")
        received, rejected = d.get("measurements_received", 0.0), d.get("measurements_rejected", 0.0)
        if rejected > 0:
            frac = rejected / received if received > 0 else 1.0
            j.add(ERROR if frac > th.reject_error else WARN,
                  f"{format_value(rejected)} of {format_value(received)} measurements rejected")
        j.counts(d, _CONTROLLER_WARNINGS)
        answered = d.get("measurements_received" if lifecycle == "unconfigured" else "samples", 0.0)
        if answered <= 0 and not d.get("watchdog_trips", 0.0) > 0:
            j.add(WARN, "no measurement in the last period")
        if lifecycle == "unconfigured":
            return j.result("unconfigured (lifecycle): every measurement answered with v = 0, no observer")
        if lifecycle == "inactive":
            return j.result("inactive (lifecycle): v = 0 (compensation off), the observer tracking: "
                            f"{format_value(now.get('samples', 0.0))} samples, t = {now.get('t', 0.0):.4g}")
        ok = f"closed loop: {format_value(now.get('samples', 0.0))} samples, t = {now.get('t', 0.0):.4g}"
        return j.result(ok)


__all__ = ["OK", "WARN", "ERROR", "STALE", "LEVEL_NAMES", "TASK", "Thresholds", "Status", "LoopDiagnostics",
           "status_name", "hardware_id", "format_value"]
