"""Is every published message in the recording?  Per topic, from the publishers' sequence numbers.

DDS numbers each writer's samples 1, 2, 3, ... and the recorder stores that
number with every message (``publication_sequence_number``).  A number that
is not in the file is a message the publisher sent and the recording lacks:
lost before the recorder subscribed (the file starts above 1), or while it was
subscribed (a gap).  Messages sent after the last recorded one cannot be seen
this way; the nodes' own final counts (diagnostics) tell those.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from gear_loop.report.recording import RecordedSession
from gear_sim import contract as C


@dataclass(frozen=True)
class TopicCompleteness:
    """One recorded topic.

    Attributes
    ----------
    topic : the recorded name.
    recorded : messages in the file.
    published : the highest publisher sequence number recorded (what the publisher had sent by
        then), None when the middleware gave no sequence numbers.
    missing : sequence numbers in 1 .. published absent from the file (0 when unknown).
    gaps : the missing numbers as inclusive ranges ((first, last), ...).
    """

    topic: str
    recorded: int
    published: Optional[int]
    missing: int
    gaps: tuple[tuple[int, int], ...]

    def text(self) -> str:
        """'/gear/control: 561 missing (sequence 1-561)'."""
        ranges = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in self.gaps[:4])
        more = f" and {len(self.gaps) - 4} more ranges" if len(self.gaps) > 4 else ""
        return f"{self.topic}: {self.missing} of {self.published} missing (sequence {ranges}{more})"


def _gaps(seq: np.ndarray) -> tuple[tuple[int, int], ...]:
    edges = np.concatenate(([0], np.unique(seq)))  # 0: before the first number, 1
    return tuple((int(a + 1), int(b - 1)) for a, b in zip(edges[:-1], edges[1:]) if b - a > 1)


def topic_completeness(session: RecordedSession) -> list[TopicCompleteness]:
    """Completeness of every recorded topic of the contract, in the contract's order."""
    out = []
    for topic in C.TOPICS:
        if topic.shared:  # several writers (every node's /diagnostics): no one sequence to check
            continue
        d = session.topics.get(topic.resolve(session.namespace))
        if d is None or not len(d):
            continue
        seq = d.seq[d.seq > 0]
        if len(seq) < len(d.seq):  # no sequence numbers from the middleware: nothing to compare with
            out.append(TopicCompleteness(d.topic, len(d), None, 0, ()))
            continue
        gaps = _gaps(seq)
        out.append(TopicCompleteness(d.topic, len(d), int(seq.max()), sum(b - a + 1 for a, b in gaps), gaps))
    return out


def completeness_line(items: list[TopicCompleteness]) -> str:
    """One line for the summary: every topic complete, or each topic with missing messages."""
    lacking = [c for c in items if c.missing]
    unknown = [c.topic for c in items if c.published is None]
    if lacking:
        line = "recording INCOMPLETE: " + "; ".join(c.text() for c in lacking)
    else:
        line = f"recording complete: every message the publishers numbered is in the file ({len(items)} topics)"
    if unknown:
        line += f"; no sequence numbers on {', '.join(unknown)}"
    return line
