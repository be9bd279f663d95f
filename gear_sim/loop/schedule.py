"""Real time: the plant's ticks against absolute deadlines (no ROS).

Tick k is due at ``t_start + k / rate_hz``.  While it waits for a deadline, the loop spins the node's
executor (callbacks: the control, parameter services, timers); the last ``busy_wait_ns`` before the
deadline it polls without sleeping.  A late tick is caught up by running the next ones at once; only
when the loop is far behind (a stall: more than ``max_catch_up_s`` and more than three periods) does
the schedule restart from now (an overrun), so that it does not race through hundreds of samples.
"""
from __future__ import annotations

import ctypes
import os
import time
from typing import Callable, Optional

from gear_sim.loop.answers import SpinOnce

#: behind schedule by more than this (s), the schedule restarts (an overrun)
MAX_CATCH_UP_S = 0.05


#: Linux prctl option: the calling thread's timer slack in ns
PR_SET_TIMERSLACK = 29


def tune_thread(priority: int, warn: Callable[[str], None]) -> None:
    """Make the calling (tick) thread's sleeps end close to their deadline (Linux timer slack 1 ns) and, with
    ``priority`` > 0, schedule it SCHED_FIFO at that priority (``warn`` says so where that is not allowed)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(1), 0, 0, 0)
    except Exception:  # not Linux: the default slack
        pass
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            warn(f"realtime_priority = {priority}: cannot set SCHED_FIFO ({exc}); running with normal scheduling")


def period_ns(rate_hz: float) -> int:
    """The sample period in integer ns."""
    return int(round(1e9 / rate_hz))


class DeadlineSchedule:
    """Absolute deadlines at ``rate_hz``; see the module docstring.

    Parameters
    ----------
    rate_hz : samples per wall second (changed at run time through :meth:`advance`).
    busy_wait_ns : the last stretch before a deadline that is polled instead of slept.
    clock : wall time in ns (``time.perf_counter_ns``).
    """

    def __init__(self, rate_hz: float, busy_wait_ns: int, *, max_catch_up_s: float = MAX_CATCH_UP_S,
                 clock: Callable[[], int] = time.perf_counter_ns) -> None:
        self.period_ns = period_ns(rate_hz)
        self.busy_wait_ns = int(busy_wait_ns)
        self.max_catch_up_ns = max_catch_up_s * 1e9
        self.clock = clock
        self.deadline = 0
        self.overruns = 0

    def start(self, now_ns: int) -> None:
        """The first tick (sample 0) ran at ``now_ns``: the next is due one period later."""
        self.deadline = now_ns + self.period_ns

    def wait(self, spin_once: SpinOnce, stopped: Callable[[], bool]) -> Optional[int]:
        """Spin until the deadline; returns the time of the tick (ns), or None if ``stopped()`` meanwhile."""
        clock = self.clock
        deadline = self.deadline
        busy_ns = self.busy_wait_ns
        now = clock()
        while deadline - now > busy_ns:
            spin_once(timeout_sec=min((deadline - now - busy_ns) * 1e-9, 0.05))
            if stopped():
                return None
            now = clock()
        while now < deadline:  # the last stretch: poll for callbacks, no sleeping
            spin_once(timeout_sec=0.0)
            now = clock()
        return now

    def advance(self, rate_hz: float) -> bool:
        """After a sample's work: the next deadline, at the (possibly changed) rate; True if it overran."""
        self.period_ns = period = period_ns(rate_hz)
        self.deadline += period
        if self.clock() - self.deadline > max(self.max_catch_up_ns, 3 * period):
            self.overruns += 1
            self.deadline = self.clock() + period
            return True
        return False
