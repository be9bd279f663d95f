"""Real time: the plant's ticks against absolute deadlines, and periodic work kept off them (no ROS).

Tick k is due at ``t_start + k / rate_hz``.  While it waits for a deadline, the loop spins the node's
executor (callbacks: the control, parameter services, timers); the last ``busy_wait_ns`` before the
deadline it polls without sleeping.  A late tick is caught up by running the next ones at once; only
when the loop is far behind (a stall: more than ``max_catch_up_s`` and more than three periods) does
the schedule restart from now (an overrun), so that it does not race through hundreds of samples.

:class:`SlackPublisher` runs a node's periodic diagnostics in steps, each after a sample's
time-critical work.
"""
from __future__ import annotations

import ctypes
import os
import time
from typing import Callable, Iterator, Optional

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


class SlackPublisher:
    """A node's periodic publication (the diagnostics) moved out of its loop's time-critical work.

    At 1 kHz the diagnostics take about a period; run at once wherever the timer falls, they held up
    the control or the next tick.  The publication is a generator of steps, each a fraction of a
    period.  While the loop runs (``progress()`` moved since the last period), :meth:`period` only
    starts it, and the node runs one step per sample with :meth:`slack`, right after its
    time-critical work (the plant: a control taken, or its next measurement sent when none came; the
    controller: a control sent).  A loop that stands still gets the whole publication from
    :meth:`period` at once, as :meth:`now` gives it.

    Parameters
    ----------
    steps : makes the publication's steps.
    progress : a count the loop advances every sample (samples, measurements).
    """

    def __init__(self, steps: Callable[[], Iterator[None]], progress: Callable[[], int]) -> None:
        self.steps, self.progress = steps, progress
        self._running: Optional[Iterator[None]] = None
        self._seen: Optional[int] = None

    @property
    def due(self) -> bool:
        """A publication is started and not finished."""
        return self._running is not None

    def period(self) -> None:
        """The timer's callback."""
        self._finish()  # the last one, if the loop did not give it the samples to finish
        n = self.progress()
        if n != self._seen:
            self._seen, self._running = n, self.steps()
        else:
            self.now()

    def now(self) -> None:
        """The whole publication at once, of what is counted now (a run's end, a node's last); one that
        was started and not finished is dropped."""
        self._running = self.steps()
        self._finish()

    def slack(self) -> None:
        """After the time-critical work of a sample: the next step, if one is due."""
        if self._running is not None and next(self._running, StopIteration) is StopIteration:
            self._running = None

    def _finish(self) -> None:
        if self._running is not None:
            for _ in self._running:
                pass
            self._running = None
