"""The control the plant applies when the answer to a sample is late or missing (no ROS).

Real time (measured by ``bench/bench_gaps.py``): a late or lost control is replaced by the last valid
one (hold) while that is at most ``hold_samples`` sample periods old; older, it decays to zero with
the time constant ``decay_samples`` (v * exp(-(age - hold_samples) / decay_samples)); after
``control_timeout`` wall seconds without any valid control, zero (fail-safe).  Lockstep: a sample
not answered within its wait (``lockstep_timeout``; one period while in fail-safe) gets zero.
Either fail-safe is reported once, and the loop closes again when control returns.

Non-finite controls are rejected and counted; the last valid value is held.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Protocol

from gear_sim.loop.stats import PlantLoopStats


class Log(Protocol):
    """Where the loop classes report (an rclpy logger, a :class:`logging.Logger`)."""

    def info(self, msg: str) -> Any: ...

    def warning(self, msg: str) -> Any: ...

    def error(self, msg: str) -> Any: ...


class ControlPolicy:
    """Hold / decay / fail-safe: the v applied to each sample from the controls received.

    Parameters
    ----------
    settings : the plant's parameters, read when used (so run-time changes count): ``hold_samples``,
        ``decay_samples``, ``control_timeout`` (s), ``lockstep_timeout`` (s), ``rate_hz``.
    stats : the counters it keeps up to date (rejected controls, deadline misses, fail-safe and
        decayed samples, fail-safe episodes).
    log : where the fail-safe's warnings and the rejection's one warning go.
    """

    def __init__(self, settings: Mapping[str, Any], stats: PlantLoopStats, log: Log) -> None:
        self.settings = settings
        self.stats = stats
        self.log = log
        self.v_valid = 0.0  # the last finite control received
        self.have_control = False
        self.last_valid_ns = 0  # when it arrived (wall ns, perf_counter)
        self.v_received = math.nan  # the value of the last control received (finite or not)
        self.failsafe = False
        self._failsafe_since_k = 0
        self._warned_rejected = False
        self.answered = True  # the control of the sample being integrated came in time
        self.control_age = math.nan  # real time: age of the last valid control at the tick, in periods

    def received(self, v: float, now_ns: int) -> bool:
        """A control arrived at ``now_ns``; False if it was rejected (not finite: the last valid one is held)."""
        self.stats.controls_received += 1
        self.v_received = v
        if math.isfinite(v):
            self.v_valid = v
            self.have_control = True
            self.last_valid_ns = now_ns
            return True
        self.stats.controls_rejected += 1
        if not self._warned_rejected:
            self._warned_rejected = True
            self.log.warning(f"rejected a non-finite control ({v!r}); holding the last valid control "
                             f"{self.v_valid:g} (further rejections are counted, not logged)")
        return False

    def paused(self, pause_ns: int) -> None:
        """The loop stood still for ``pause_ns``: that is no silence of the controller."""
        if self.have_control:
            self.last_valid_ns += pause_ns

    def realtime(self, answered: bool, now_ns: int, start_ns: int, period_ns: int, k: int, t: float) -> float:
        """Real time, at the tick of sample k (simulation time t): the v to apply over [t_k, t_k + h).

        ``answered``: the control answering y_k has arrived; ``start_ns``: when the schedule started
        (the silence before any control counts from there).
        """
        st = self.stats
        self.answered = answered
        if not answered:
            st.deadline_misses += 1
        have = self.have_control
        silent_ns = now_ns - (self.last_valid_ns if have else start_ns)
        self.control_age = silent_ns / period_ns if have else math.nan
        p = self.settings
        if silent_ns > p["control_timeout"] * 1e9:
            self._enter_failsafe(f"no valid control for {silent_ns * 1e-9:.3g} s "
                                 f"(control_timeout = {p['control_timeout']:g} s)", k, t)
            st.failsafe_samples += 1
            return 0.0
        if self.failsafe:
            self._leave_failsafe(k, t)
        if not have:
            return 0.0
        over = silent_ns / period_ns - p["hold_samples"]
        if over > 0.0:  # stale: decay instead of holding (bench/bench_gaps.py)
            st.decayed_samples += 1
            return self.v_valid * math.exp(-over / p["decay_samples"])
        return self.v_valid

    def lockstep_wait_s(self) -> float:
        """Lockstep: how long to wait for the next answer (one period while in fail-safe)."""
        p = self.settings
        return (1.0 / p["rate_hz"]) if self.failsafe else p["lockstep_timeout"]

    def lockstep(self, answered: bool, k: int, t: float) -> float:
        """Lockstep, after the wait for the answer to sample k: the v to apply (0 if it did not come)."""
        st = self.stats
        self.answered = answered
        if not answered:
            st.deadline_misses += 1
            st.failsafe_samples += 1
            self._enter_failsafe(f"no control for sample {k} within "
                                 + (f"lockstep_timeout = {self.settings['lockstep_timeout']:g} s"
                                    if not self.failsafe else "one period"), k, t)
            return 0.0
        if self.failsafe:
            self._leave_failsafe(k, t)
        return self.v_valid if self.have_control else 0.0

    def _enter_failsafe(self, why: str, k: int, t: float) -> None:
        if not self.failsafe:
            self.failsafe = True
            self._failsafe_since_k = k
            self.stats.failsafe_events += 1
            self.log.warning(f"{why}: applying zero control (fail-safe) from t = {t:g}; "
                             f"the plant keeps running and resumes closed loop when control returns")

    def _leave_failsafe(self, k: int, t: float) -> None:
        self.failsafe = False
        n = k - self._failsafe_since_k
        self.log.info(f"control is back at t = {t:g} after {n} fail-safe sample(s): closed loop resumed")
