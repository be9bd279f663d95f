"""Log-time order in file order: what a flush writes, and in which order (no ROS imports).

The recorder takes its subscriptions' queues in turn, so messages reach the
writer with log times that step back between topics.  The writer buffers them
(:class:`gear_sim.storage.writer.McapSessionWriter`); each flush writes what
:func:`due` releases, sorted by :func:`sort_batch`, into closed chunks, so a
file read in file order never goes back in time.

A periodic flush cuts the buffer at one log time: it writes every message up
to the cut and holds back the newer ones, because an older message of another
topic may still come; the next flush writes them.  The cut is the reorder
window before the newest log time seen, or the horizon if that is older, but
never older than a message that arrived a window ago or earlier: what has
waited that long is written, and with it every message older in log time.
(Holding back by arrival time as well would write a message taken just over a
window ago and hold an older one of another topic taken just under it: a step
back of a few ms, about once in 10 000 messages of a lockstep session.)

The horizon is what the recorder knows: no message it has not taken yet is
older (see :meth:`gear_sim.transport.recorder.Recorder.take_all`), so a
recorder whose queues lag further behind than the window still writes in
order.  Every message held back arrived less than a window ago, so it is held
at most once (the window is at most half the flush interval) and the bound on
what a kill loses holds.

A message that arrives older than one already on disk is still written, first
in its chunk, and counted (:func:`sort_batch`): that is the only way chunk N+1
can start before chunk N ends.

mcap's ``Writer`` writes messages in the order it is given them; it has no
ordering of its own to use here.

A buffered message is a tuple ``(log_time_ns, arrival_s, channel_id, data,
publish_time_ns, sequence)``; ``arrival_s`` is the writer's monotonic clock.
"""
from __future__ import annotations

from operator import itemgetter
from typing import Optional

#: default hold-back window of a periodic flush, s (at most half the flush interval)
DEFAULT_REORDER_WINDOW_S = 0.05


def reorder_window(flush_interval_s: float, window_s: Optional[float]) -> float:
    """The reorder window, s: ``window_s``, or by default ``min(DEFAULT_REORDER_WINDOW_S, flush_interval_s / 2)``.

    Raises
    ------
    ValueError : a window outside ``0 <= w <= flush_interval_s / 2`` (which keeps each message held
    back at most once).
    """
    if window_s is None:
        return min(DEFAULT_REORDER_WINDOW_S, flush_interval_s / 2)
    if not (0 <= window_s <= flush_interval_s / 2):
        raise ValueError(f"reorder_window_s must be >= 0 s and <= flush_interval_s / 2 "
                         f"({flush_interval_s / 2} s), got {window_s!r}")
    return float(window_s)


def due(pending: list[tuple], now_s: float, *, newest_log_ns: Optional[int], window_s: float,
        horizon_ns: Optional[int]) -> tuple[list[tuple], list[tuple]]:
    """Split ``pending`` into what a periodic flush at ``now_s`` writes and what it holds back.

    Parameters
    ----------
    pending : the buffered messages, in arrival order.
    now_s : the writer's monotonic clock, s.
    newest_log_ns : the newest log time taken so far, ns.
    window_s : the reorder window, s (0: hold nothing back).
    horizon_ns : no message still to come is older than this, ns; None if not known.

    Returns
    -------
    (batch, kept) : lists of messages, each in arrival order.
    """
    if window_s <= 0 or not pending:
        return pending, []
    cutoff_log = newest_log_ns - int(window_s * 1e9)
    if horizon_ns is not None:
        cutoff_log = min(cutoff_log, horizon_ns - 1)
    # one cut in log time: what arrived a window ago or earlier must go, and with it everything older
    # in log time, so that no message is held back while a newer one is written
    cutoff_arrival = now_s - window_s
    for m in pending:
        if m[1] <= cutoff_arrival and m[0] > cutoff_log:
            cutoff_log = m[0]
    batch, kept = [], []
    for m in pending:
        (kept if m[0] > cutoff_log else batch).append(m)
    return batch, kept


def sort_batch(batch: list[tuple], disk_max_ns: Optional[int]) -> tuple[int, int]:
    """Sort ``batch`` in place by log time (stable: equal times keep their arrival order).

    Returns
    -------
    (late, lateness_ns) : how many of its messages are older than ``disk_max_ns`` (the newest log
    time already on disk; None: nothing is), and by how much the oldest is, ns (0 if none).
    """
    batch.sort(key=itemgetter(0))
    if disk_max_ns is None or not batch or batch[0][0] >= disk_max_ns:
        return 0, 0
    late = 0
    for m in batch:
        if m[0] >= disk_max_ns:
            break
        late += 1
    return late, disk_max_ns - batch[0][0]
