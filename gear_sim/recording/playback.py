"""Timing of a replay, independent of ROS: when each recorded message goes out.

A message logged at ``log_time`` is sent at wall time
``wall_start + (log_time - bag_start) / rate``, where ``bag_start`` is the
first log time at or after the start offset.  Between messages an optional
clock callback is called ``clock_hz`` times per wall second with the current
recording time ``bag_start + (wall - wall_start) * rate`` (what rosbag2's
``--clock`` publishes).  The ROS node (:mod:`gear_sim.nodes.replay`) passes
functions that publish; tests can pass plain ones.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Optional

from gear_sim.recording.reader import RecordedMessage


@dataclass
class PassResult:
    """One pass over the recording."""

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    bag_start_ns: Optional[int] = None
    bag_end_ns: Optional[int] = None
    wall_s: float = 0.0
    #: largest lateness of a message behind its due time, s
    max_late_s: float = 0.0
    stopped: bool = False


def play_pass(messages: Iterable[RecordedMessage], publish: Callable[[RecordedMessage], None], *,
              rate: float = 1.0, clock: Optional[Callable[[int], None]] = None, clock_hz: float = 40.0,
              stop: Callable[[], bool] = lambda: False,
              now_ns: Callable[[], int] = time.monotonic_ns,
              sleep: Callable[[float], None] = time.sleep,
              status: Optional[Callable[[PassResult, int], None]] = None,
              status_interval_s: float = 5.0) -> PassResult:
    """Send ``messages`` (in log-time order) with their recorded spacing divided by ``rate``.

    Parameters
    ----------
    messages : iterable of RecordedMessage
        Already filtered and starting at the start offset.
    publish : callable(RecordedMessage)
    rate : float
        Speed factor (> 0): 2 plays twice as fast.
    clock : callable(int), optional
        Called with the recording time in ns, ``clock_hz`` times per wall second.
    stop : callable() -> bool
        Polled at least every 50 ms; True ends the pass early.
    now_ns, sleep :
        Monotonic clock in ns and sleep in s (injectable for tests).
    status : callable(PassResult, current_log_time_ns), optional
        Called every ``status_interval_s`` of wall time.

    Returns
    -------
    PassResult
    """
    if not (rate > 0 and rate < float("inf")):
        raise ValueError(f"rate must be a finite number > 0, got {rate!r}")
    if clock is not None and not (clock_hz > 0 and clock_hz < float("inf")):
        raise ValueError(f"clock_hz must be a finite number > 0, got {clock_hz!r}")
    res = PassResult()
    clock_period_ns = int(1e9 / clock_hz) if clock is not None else None
    wall_start: Optional[int] = None
    next_clock: Optional[int] = None
    next_status: Optional[int] = None
    bag_start = 0

    def bag_time(wall: int) -> int:
        return bag_start + int((wall - wall_start) * rate)

    for m in messages:
        if wall_start is None:
            wall_start = now_ns()
            bag_start = m.log_time_ns
            res.bag_start_ns = bag_start
            next_clock = wall_start if clock is not None else None
            next_status = wall_start + int(status_interval_s * 1e9)
        due = wall_start + int((m.log_time_ns - bag_start) / rate)
        while True:
            if stop():
                res.stopped = True
                break
            now = now_ns()
            if next_clock is not None and now >= next_clock:
                clock(bag_time(now))
                res.clock_ticks += 1
                next_clock += clock_period_ns
                if next_clock <= now:  # fell behind: do not burst
                    next_clock = now + clock_period_ns
                continue
            if now >= due:
                break
            until = due if next_clock is None else min(due, next_clock)
            sleep(min((until - now) * 1e-9, 0.05))
        if res.stopped:
            break
        late = (now_ns() - due) * 1e-9
        if late > res.max_late_s:
            res.max_late_s = late
        publish(m)
        res.published[m.topic] = res.published.get(m.topic, 0) + 1
        res.bag_end_ns = m.log_time_ns
        if status is not None and next_status is not None and now >= next_status:
            status(res, m.log_time_ns)
            next_status = now + int(status_interval_s * 1e9)
    if wall_start is not None:
        res.wall_s = (now_ns() - wall_start) * 1e-9
    return res
