"""Which control answers which sample, and the wait for the answer to sample k (no ROS).

The topics carry bare ``Float64`` values, so the plant matches answers by order: the controller
answers every displacement exactly once, the first control received answers the oldest
displacement still outstanding.  Outstanding samples can be declared lost (a timeout, a restarted
controller), after which a late answer counts as *surplus* instead of being mistaken for the
answer to a newer sample.  In real time a lost message would otherwise leave every later answer
matched to the sample before its own; the matcher notices that (a long run of answers older than
one period while a newer sample waits) and realigns.
"""
from __future__ import annotations

import time
from collections import deque
from typing import Callable, Optional

#: displacements waiting for their answers; more, and the oldest are declared lost (the loop queues hold 10)
MAX_OUTSTANDING_ANSWERS = 12

#: ``spin_once(timeout_sec=...)`` of an executor: processes at most one callback, waits at most that long
SpinOnce = Callable[..., None]


class AnswerMatcher:
    """Match controls to the samples they answer, by order (one answer per displacement).

    Parameters
    ----------
    max_outstanding : more unanswered samples than this and the oldest are declared lost
        (their answers will not come, e.g. dropped or the controller restarted).
    late_ns : real time: an answer matched to a sample older than this (one period) while a
        newer sample also waits is suspicious; ``realign_after`` of them in a row mean the
        oldest sample's answer was lost, and it is dropped.  A real backlog (a controller that
        stalled, then answers a burst) ends within the depth of the loop queues.  None: off.
    realign_after : see ``late_ns``.
    """

    def __init__(self, max_outstanding: int = 8, late_ns: Optional[int] = None, realign_after: int = 16) -> None:
        if max_outstanding < 1:
            raise ValueError(f"max_outstanding must be >= 1, got {max_outstanding!r}")
        self.max_outstanding = int(max_outstanding)
        self.late_ns = late_ns
        self.realign_after = int(realign_after)
        self._streak = 0
        self.realigned = 0
        self._pending: deque[tuple[int, int]] = deque()  # (sample k, publish time ns)
        self.last_answered = -1
        self.lost = 0
        self.surplus = 0

    def sent(self, k: int, t_ns: int) -> None:
        """The displacement of sample k went out at wall time t_ns."""
        self._pending.append((k, t_ns))
        while len(self._pending) > self.max_outstanding:
            self._pending.popleft()
            self.lost += 1

    def received(self, t_ns: int) -> Optional[tuple[int, int]]:
        """A control arrived at t_ns: (sample k it answers, round trip ns), or None (surplus answer)."""
        pend = self._pending
        if not pend:
            self.surplus += 1
            return None
        k, t_sent = pend[0]
        if self.late_ns is not None and len(pend) >= 2 and t_ns - t_sent > self.late_ns:
            self._streak += 1
            if self._streak >= self.realign_after:  # one behind for good: the oldest answer was lost
                pend.popleft()
                self.lost += 1
                self.realigned += 1
                self._streak = 0
                k, t_sent = pend[0]
        else:
            self._streak = 0
        pend.popleft()
        self.last_answered = k
        return k, t_ns - t_sent

    def answered(self, k: int) -> bool:
        """Whether the answer to sample k has arrived (False for samples declared lost)."""
        return self.last_answered >= k and not (self._pending and self._pending[0][0] <= k)

    @property
    def outstanding(self) -> int:
        return len(self._pending)

    def resync(self) -> int:
        """Declare every outstanding sample lost; returns how many."""
        n = len(self._pending)
        self._pending.clear()
        self.lost += n
        return n


def spin_until(done: Callable[[], bool], wait_s: float, spin_once: SpinOnce,
               stopped: Callable[[], bool]) -> bool:
    """Process callbacks until ``done()`` (True), or ``stopped()``, or ``wait_s`` wall s have passed (False).

    ``done`` is checked before ``stopped``, and before every ``spin_once`` (at most 50 ms each).
    """
    end = time.monotonic() + wait_s
    while True:
        if done():
            return True
        if stopped():
            return False
        left = end - time.monotonic()
        if left <= 0:
            return False
        spin_once(timeout_sec=min(left, 0.05))


def spin_for(seconds: float, spin_once: SpinOnce, stopped: Callable[[], bool]) -> None:
    """Process callbacks for about ``seconds`` wall s (or until ``stopped()``)."""
    end = time.monotonic() + seconds
    while not stopped():
        left = end - time.monotonic()
        if left <= 0:
            return
        spin_once(timeout_sec=min(left, 0.05))
