"""Flow control between a lockstep loop and its recorder: the recorder's progress, the plant's lag (no ROS).

A lockstep loop has no deadline: it runs as fast as the machine allows, which
can be faster than a recorder takes messages.  A fixed cap on the pace
(samples per second) is either too slow for a fast machine or too fast for a
slow or busy one.  Instead the recorder reports what it has taken and the
plant waits when it is too far ahead:

- the recorder publishes :data:`gear_sim.contract.RECORDER_PROGRESS`, a
  ``Float64MultiArray`` whose label is the recorded topic names (comma-separated)
  and whose data are, per topic, the highest publisher sequence number it has
  taken (DDS numbers each publisher's messages 1, 2, 3, ...);
- before each lockstep sample the plant compares, per topic it knows the count
  of (its own publications, and the controls it received), that count with the
  recorder's: when one is more than ``max_lag`` ahead it waits
  (:meth:`RecorderLag.must_wait`).  The recorder's subscription queues hold
  1000 messages per topic, so a lag well below that (the session uses
  :data:`gear_loop.session.plan.LOCKSTEP_RECORDER_LAG`) keeps every message;
- a recorder that stops reporting (killed, stuck) must not stall the loop for
  ever: after ``timeout_s`` of waiting without progress the plant gives up
  waiting (:attr:`RecorderLag.gave_up`) and says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence


@dataclass(frozen=True)
class Progress:
    """What a recorder has taken: per topic, the highest publisher sequence number."""

    topics: tuple[str, ...]
    taken: tuple[int, ...]

    @property
    def label(self) -> str:
        return ",".join(self.topics)

    @classmethod
    def from_array(cls, label: str, data: Sequence[float]) -> "Progress":
        """Parse the progress message (its layout label and data).

        Raises
        ------
        ValueError : label and data differ in length, or a value is not a whole number >= 0.
        """
        topics = tuple(t for t in label.split(",") if t) if label else ()
        values = list(data)
        if len(topics) != len(values):
            raise ValueError(f"recorder progress: {len(topics)} topics in the label but {len(values)} values")
        taken = []
        for t, v in zip(topics, values):
            if not (math.isfinite(v) and v >= 0 and float(v).is_integer()):
                raise ValueError(f"recorder progress: {t}: {v!r} is not a sequence number (a whole number >= 0)")
            taken.append(int(v))
        return cls(topics, tuple(taken))

    def of(self, topic: str) -> Optional[int]:
        try:
            return self.taken[self.topics.index(topic)]
        except ValueError:
            return None


class RecorderLag:
    """The plant's side: how far ahead of the recorder it is, and whether to wait.

    Parameters
    ----------
    max_lag : messages a topic may be ahead of the recorder's progress (> 0).
    timeout_s : wall seconds of waiting without any progress after which waiting is given up.
    """

    def __init__(self, max_lag: int, timeout_s: float) -> None:
        if not (isinstance(max_lag, int) and max_lag > 0):
            raise ValueError(f"max_lag must be an integer > 0 messages, got {max_lag!r}")
        if not (timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0 s, got {timeout_s!r}")
        self.max_lag = max_lag
        self.timeout_s = float(timeout_s)
        self.progress: Optional[Progress] = None
        self._changed_at: Optional[float] = None
        self._waiting_since: Optional[float] = None
        #: True once waiting was given up (the recorder stopped reporting)
        self.gave_up = False
        #: samples at which the plant waited for the recorder
        self.waits = 0

    def update(self, progress: Progress, now: float) -> None:
        """A progress report arrived at ``now`` (monotonic seconds)."""
        if progress != self.progress:
            self.progress = progress
            self._changed_at = now

    def ahead(self, published: Mapping[str, int]) -> int:
        """The largest ``published[topic] - taken[topic]`` over the topics in both (0 without progress)."""
        p = self.progress
        if p is None:
            return 0
        worst = 0
        for topic, taken in zip(p.topics, p.taken):
            n = published.get(topic)
            if n is not None and n - taken > worst:
                worst = n - taken
        return worst

    def must_wait(self, published: Mapping[str, int], now: float) -> bool:
        """True while a topic is more than ``max_lag`` ahead and the recorder still makes progress.

        ``now`` is monotonic seconds.  Once a wait has lasted ``timeout_s`` without a change of
        progress, waiting is given up for good (:attr:`gave_up`).
        """
        if self.gave_up or self.ahead(published) <= self.max_lag:
            self._waiting_since = None
            return False
        if self._waiting_since is None:
            self._waiting_since = now
            self.waits += 1
        if now - max(self._waiting_since, self._changed_at or 0.0) > self.timeout_s:
            self.gave_up = True
            return False
        return True
