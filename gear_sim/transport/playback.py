"""Timing of a replay, independent of ROS: when each recorded message goes out.

A message logged at ``log_time`` is sent at wall time
``wall_start + (log_time - bag_start) / rate``, where ``bag_start`` is the
first log time at or after the start offset.  Between messages an optional
clock callback is called ``clock_hz`` times per wall second with the current
recording time ``bag_start + (wall - wall_start) * rate`` (what rosbag2's
``--clock`` publishes).  The ROS node (:mod:`gear_sim.transport.player`) passes
functions that publish; tests can pass plain ones.

Message order (rosbag2's ``ros2 bag play --message-order``): ``received``
(the default) sends the messages in log-time order, as the recorder got them;
``sent`` sends them, and times them, by their publish time (the middleware's
source time stamp).  The two differ where the middleware delivered messages
to the recorder out of their publication order: a reliable reader that missed
some and got them repaired later (they then arrive after newer samples).  A controller replayed from such a file must get the
measurements in the order the plant sent them: use ``sent``.
"""
from __future__ import annotations

import heapq
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator, Optional

from gear_sim.storage.reader import RecordedMessage

#: ``--message-order`` choices (rosbag2's names)
MESSAGE_ORDERS = ("received", "sent")
#: messages read ahead to put them in publish-time order (rosbag2: ``--read-ahead-queue-size``)
READ_AHEAD = 10000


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
    #: ``sent`` order: messages that came more than the read-ahead behind a later one (sent out of order)
    out_of_order: int = 0


def in_sent_order(messages: Iterable[RecordedMessage], read_ahead: int = READ_AHEAD,
                  counter: Optional[PassResult] = None) -> Iterator[RecordedMessage]:
    """``messages`` (log-time order) in publish-time order, through a window of ``read_ahead`` messages.

    Equal publish times keep their log-time order.  A message published before one
    already yielded (it was logged more than ``read_ahead`` messages late) is yielded
    at once, out of order, and counted in ``counter.out_of_order``.
    """
    if not (isinstance(read_ahead, int) and read_ahead >= 1):
        raise ValueError(f"read_ahead must be an integer >= 1, got {read_ahead!r}")
    heap: list[tuple[int, int, RecordedMessage]] = []
    newest: Optional[int] = None  # the latest publish time yielded

    def pop() -> RecordedMessage:
        nonlocal newest
        stamp, _, m = heapq.heappop(heap)
        if newest is not None and stamp < newest:
            if counter is not None:
                counter.out_of_order += 1
        else:
            newest = stamp
        return m

    for i, m in enumerate(messages):
        heapq.heappush(heap, (m.publish_time_ns, i, m))
        if len(heap) > read_ahead:
            yield pop()
    while heap:
        yield pop()


def play_pass(messages: Iterable[RecordedMessage], publish: Callable[[RecordedMessage], None], *,
              rate: float = 1.0, clock: Optional[Callable[[int], None]] = None, clock_hz: float = 40.0,
              stop: Callable[[], bool] = lambda: False,
              now_ns: Callable[[], int] = time.monotonic_ns,
              sleep: Callable[[float], None] = time.sleep,
              status: Optional[Callable[[PassResult, int], None]] = None,
              status_interval_s: float = 5.0, message_order: str = "received",
              read_ahead: int = READ_AHEAD) -> PassResult:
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
    status : callable(PassResult, current_time_ns), optional
        Called every ``status_interval_s`` of wall time (with the log time, or the publish
        time in ``sent`` order, of the message last sent).
    message_order : {"received", "sent"}
        ``received``: log-time order and spacing; ``sent``: publish-time order and spacing
        (:func:`in_sent_order`, ``read_ahead`` messages ahead).

    Returns
    -------
    PassResult
    """
    if not (rate > 0 and rate < float("inf")):
        raise ValueError(f"rate must be a finite number > 0, got {rate!r}")
    if clock is not None and not (clock_hz > 0 and clock_hz < float("inf")):
        raise ValueError(f"clock_hz must be a finite number > 0, got {clock_hz!r}")
    if message_order not in MESSAGE_ORDERS:
        raise ValueError(f"message_order must be one of {', '.join(MESSAGE_ORDERS)}, got {message_order!r}")
    res = PassResult()
    sent = message_order == "sent"
    if sent:
        messages = in_sent_order(messages, read_ahead, res)
    clock_period_ns = int(1e9 / clock_hz) if clock is not None else None
    wall_start: Optional[int] = None
    next_clock: Optional[int] = None
    next_status: Optional[int] = None
    bag_start = 0

    def bag_time(wall: int) -> int:
        return bag_start + int((wall - wall_start) * rate)

    for m in messages:
        stamp = m.publish_time_ns if sent else m.log_time_ns
        if wall_start is None:
            wall_start = now_ns()
            bag_start = stamp
            res.bag_start_ns = bag_start
            next_clock = wall_start if clock is not None else None
            next_status = wall_start + int(status_interval_s * 1e9)
        due = wall_start + int((max(stamp, bag_start) - bag_start) / rate)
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
        res.bag_end_ns = stamp
        if status is not None and next_status is not None and now >= next_status:
            status(res, stamp)
            next_status = now + int(status_interval_s * 1e9)
    if wall_start is not None:
        res.wall_s = (now_ns() - wall_start) * 1e-9
    return res
