"""gear_sim.loop.startup: what a waiting plant still misses, by role, and the wait itself (no DDS)."""
from __future__ import annotations

import time

from gear_sim.loop.startup import PeerCounts, StartGate, connect, wait_connected

SESSION = StartGate(wait_for_subscriptions=2, wait_for_state_subscriptions=1, wait_for_recorder=False)
LAUNCH = StartGate(wait_for_subscriptions=2, wait_for_state_subscriptions=0, wait_for_recorder=True)
PLAIN = StartGate(1, 0, False)  # the plant's defaults


def test_a_missing_recorder_is_named_as_the_recorder_not_the_controller():
    """A launch whose recorder died: the controller is there, one reader of the displacement is missing."""
    c = PeerCounts(control_publishers=1, displacement_readers=1, state_readers=0, control_readers_besides_plant=0,
                   observer_state_readers=0)
    assert LAUNCH.missing(c) == ["the recorder"]
    note = LAUNCH.note(c, 5.0)
    assert note.startswith("still waiting for the recorder (5 s): 1 publisher(s) of gear/control; matched "
                           "subscriptions of gear/displacement 1 of 2, of gear/plant_state 0 of 0; subscribers of "
                           "gear/control besides the plant 0, of gear/observer_state 0")
    assert SESSION.missing(PeerCounts(1, 2, 0)) == ["the recorder"]  # its state reader
    assert LAUNCH.missing(PeerCounts(1, 2, 0, 1, 0)) == ["the recorder"]  # its observer_state reader


def test_a_missing_controller_is_named_as_the_controller():
    assert SESSION.missing(PeerCounts(0, 1, 1)) == ["the controller"]  # the one reader there: the recorder's
    assert SESSION.missing(PeerCounts(0, 0, 0)) == ["the controller", "the recorder"]
    assert SESSION.note(PeerCounts(0, 0, 0), 10.2).startswith("still waiting for the controller and the recorder "
                                                              "(10 s): 0 publisher(s) of gear/control")
    plain = PLAIN
    assert plain.missing(PeerCounts(1, 0, 0)) == ["the controller"]  # its publisher matched before its reader


def test_connected_exactly_when_every_reader_and_writer_is_matched():
    plain = PLAIN
    assert plain.connected(PeerCounts(1, 1, 0))
    assert not plain.connected(PeerCounts(1, 0, 0)) and not plain.connected(PeerCounts(0, 1, 0))
    assert SESSION.connected(PeerCounts(1, 2, 1)) and not SESSION.connected(PeerCounts(1, 2, 0))
    assert not SESSION.connected(PeerCounts(1, 1, 1))
    assert LAUNCH.connected(PeerCounts(1, 2, 0, 1, 1)) and not LAUNCH.connected(PeerCounts(1, 2, 0, 1, 0))


def test_wait_connected_settles_notes_by_role_and_times_out():
    seen = [PeerCounts(1, 1, 0)] * 3 + [PeerCounts(1, 2, 1)] * 100
    it = iter(seen)
    counts = lambda: next(it)  # noqa: E731
    spun, notes = [], []
    assert wait_connected(SESSION, counts, spun.append, lambda: False, notes.append, settle_s=0.5,
                          note_period_s=0.0, poll_s=0.01) is True
    assert 0.5 in spun  # connected: it let the loop settle, then checked again
    assert notes and all(n.startswith("still waiting for the recorder") for n in notes)
    t0 = time.monotonic()
    assert wait_connected(SESSION, lambda: PeerCounts(0, 0, 0), lambda s: time.sleep(s), lambda: False, notes.append,
                          limit_s=0.1, poll_s=0.01) is False
    assert time.monotonic() - t0 < 1.0
    assert wait_connected(SESSION, lambda: PeerCounts(0, 0, 0), lambda s: None, lambda: True, notes.append) is None


def test_connect_says_what_it_waits_for_and_names_the_missing_role_on_timeout():
    class Log:
        def __init__(self):
            self.lines = []

        def info(self, m):
            self.lines.append(("info", m))

        def error(self, m):
            self.lines.append(("error", m))

    log = Log()
    assert connect(SESSION, lambda: PeerCounts(1, 1, 0), lambda s: time.sleep(s), lambda: False, log,
                   topic="/gear/control", limit_s=0.05) is False
    assert log.lines[0] == ("info", "waiting for a controller on /gear/control")
    level, text = log.lines[-1]
    assert level == "error" and "startup_timeout = 0.05 s: missing the recorder" in text
    log = Log()
    assert connect(SESSION, lambda: PeerCounts(1, 2, 1), lambda s: None, lambda: False, log, topic="c") is True
    assert log.lines[-1][1].startswith("controller connected after ")
