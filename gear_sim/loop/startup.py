"""The plant's start-up gates (no ROS): wait for the controller and the recorder, then for the first answer.

Before sample 0 the plant waits (lockstep always, real time with ``wait_for_controller``) until the
loop is connected: a publisher of ``gear/control`` (the controller), at least
``wait_for_subscriptions`` matched readers of ``gear/displacement`` (the controller is one; a
recording session counts the recorder, and a live view), ``wait_for_state_subscriptions`` of
``gear/plant_state``, and with ``wait_for_recorder`` a reader of the controller's topics other than
the plant (a recorder).  While it waits it says every 5 s what is missing, by role.  Connected, it
lets both directions settle for :data:`SETTLE_S` and checks again.

Real time with ``wait_for_controller`` then waits (at most :data:`FIRST_ANSWER_TIMEOUT_S`) for the
answer to y_0, so that the fixed-rate schedule starts with the loop closed.  Without waiting for a
controller, a plant that publishes ``/clock`` first listens for :data:`CLOCK_DISCOVERY_S` so that it
sees another ``/clock`` publisher before its one-clock-per-domain check.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

#: after discovery, before the first sample: let both directions of the loop match (s)
SETTLE_S = 1.0
#: real time without waiting for a controller: discovery time before the one-/clock check (s).  Fast DDS's
#: shared-memory port lock alone can take 2 s during discovery on a loaded machine (eProsima/Fast-DDS#6117)
CLOCK_DISCOVERY_S = 4.0
#: real time with wait_for_controller: at most this many wall s for the answer to y_0 before the schedule
#: starts (a plant started soon after another left can get no control for about 1.1 s more; docs/ros.md)
FIRST_ANSWER_TIMEOUT_S = 5.0
#: between two "still waiting" notes (s)
NOTE_PERIOD_S = 5.0


@dataclass(frozen=True)
class PeerCounts:
    """What the plant sees of the graph.

    Attributes
    ----------
    control_publishers : publishers of gear/control matched by the plant (the controller).
    displacement_readers : matched subscriptions of gear/displacement.
    state_readers : matched subscriptions of gear/plant_state.
    control_readers_besides_plant : subscribers of gear/control other than the plant (None: not asked).
    observer_state_readers : subscribers of gear/observer_state (None: not asked).
    """

    control_publishers: int
    displacement_readers: int
    state_readers: int
    control_readers_besides_plant: Optional[int] = None
    observer_state_readers: Optional[int] = None


@dataclass(frozen=True)
class StartGate:
    """The plant's start-up condition: its ``wait_for_*`` parameters (defaults in
    :data:`gear_sim.nodes.params.PLANT_PARAMETERS`); see the module docstring."""

    wait_for_subscriptions: int
    wait_for_state_subscriptions: int
    wait_for_recorder: bool

    def missing(self, c: PeerCounts) -> list[str]:
        """The roles still missing: ``['the controller']``, ``['the recorder']``, both, or [] (connected).

        The controller publishes gear/control and is one reader of gear/displacement; the other readers
        asked for (of the displacement beyond the controller's, of gear/plant_state, of the controller's
        topics with ``wait_for_recorder``) are the recorder's (and a live view's)."""
        controller = c.control_publishers > 0
        others = c.displacement_readers - (1 if controller else 0)
        recorder = ((self.wait_for_subscriptions > 1 and others < self.wait_for_subscriptions - 1)
                    or c.state_readers < self.wait_for_state_subscriptions
                    or (self.wait_for_recorder and not ((c.control_readers_besides_plant or 0) > 0
                                                        and (c.observer_state_readers or 0) > 0)))
        # a controller whose publisher is matched before its subscription is still missing
        out = ["the controller"] if not controller or (not recorder and others < 0) else []
        return out + (["the recorder"] if recorder else [])

    def connected(self, c: PeerCounts) -> bool:
        return not self.missing(c)

    def counts(self, c: PeerCounts) -> str:
        """The counts the gate looks at, against what it asks for."""
        text = (f"{c.control_publishers} publisher(s) of gear/control; matched subscriptions of gear/displacement "
                f"{c.displacement_readers} of {self.wait_for_subscriptions}, of gear/plant_state {c.state_readers} "
                f"of {self.wait_for_state_subscriptions}")
        if self.wait_for_recorder:
            text += (f"; subscribers of gear/control besides the plant {c.control_readers_besides_plant or 0}, of "
                     f"gear/observer_state {c.observer_state_readers or 0} (both wanted)")
        return text

    def note(self, c: PeerCounts, waited_s: float) -> str:
        """The periodic note while waiting: what it waits for, by role, and the counts."""
        return f"still waiting for {' and '.join(self.missing(c)) or 'nothing'} ({waited_s:.0f} s): {self.counts(c)}"


def wait_connected(gate: StartGate, counts: Callable[[], PeerCounts], spin_for: Callable[[float], None],
                   stopped: Callable[[], bool], info: Callable[[str], None], *, limit_s: float = 0.0,
                   settle_s: float = SETTLE_S, note_period_s: float = NOTE_PERIOD_S,
                   poll_s: float = 0.02) -> Optional[bool]:
    """Spin until the gate is open twice, ``settle_s`` apart: True; False after ``limit_s`` (> 0) wall s;
    None if ``stopped()`` first.  Every ``note_period_s`` it tells ``info`` what it waits for (by role)."""
    t0 = time.monotonic()
    next_note = t0 + note_period_s
    while not stopped():
        seen = counts()
        if gate.connected(seen):
            spin_for(settle_s)
            seen = counts()
            if gate.connected(seen):
                return True
        now = time.monotonic()
        if limit_s > 0 and now - t0 > limit_s:
            return False
        if now >= next_note:
            info(gate.note(seen, now - t0))
            next_note = now + note_period_s
        spin_for(poll_s)
    return None


def connect(gate: StartGate, counts: Callable[[], PeerCounts], spin_for: Callable[[float], None],
            stopped: Callable[[], bool], log: Any, *, topic: str, limit_s: float = 0.0) -> Optional[bool]:
    """:func:`wait_connected`, telling ``log`` (info / error) what it waits for on ``topic`` (the control),
    when the loop connected, or, after ``limit_s`` (the plant's ``startup_timeout``), which roles are missing."""
    t0 = time.monotonic()
    log.info(f"waiting for a controller on {topic}")
    ok = wait_connected(gate, counts, spin_for, stopped, log.info, limit_s=limit_s)
    if ok:
        log.info(f"controller connected after {time.monotonic() - t0:.2f} s")
    elif ok is False:
        c = counts()
        log.error(f"the loop did not connect within startup_timeout = {limit_s:g} s: missing "
                  f"{' and '.join(gate.missing(c))} ({gate.counts(c)})")
    return ok
