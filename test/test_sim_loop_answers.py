"""gear_sim.loop.answers: matching controls to samples by order, and the waits that spin an executor (no DDS)."""
from __future__ import annotations

import time

from gear_sim.loop.answers import AnswerMatcher, spin_for, spin_until


def test_matcher_pairs_answers_in_order_and_measures_round_trip():
    m = AnswerMatcher(max_outstanding=4)
    m.sent(0, 1000)
    assert not m.answered(0)
    assert m.received(1300) == (0, 300)
    assert m.answered(0)
    m.sent(1, 2000)
    m.sent(2, 3000)        # sample 1's answer is late
    assert not m.answered(1) and not m.answered(2)
    assert m.received(3100) == (1, 1100)
    assert m.answered(1) and not m.answered(2)
    assert m.received(3200) == (2, 200)
    assert m.received(3300) is None and m.surplus == 1


def test_matcher_resync_and_overflow_declare_samples_lost():
    m = AnswerMatcher(max_outstanding=3)
    for k in range(5):
        m.sent(k, k)
    assert m.lost == 2 and m.outstanding == 3      # samples 0 and 1 dropped from the queue
    assert not m.answered(0)                        # a lost sample was never answered
    assert m.received(10) == (2, 8)
    assert m.resync() == 2 and m.lost == 4
    assert m.received(11) is None                   # a late answer after resync is surplus, not sample 5's
    m.sent(5, 20)
    assert m.received(25) == (5, 5)


def test_matcher_realigns_after_a_lost_message_but_not_in_a_backlog():
    """One lost displacement must not shift every later answer onto the previous sample."""
    period = 1_000_000
    m = AnswerMatcher(max_outstanding=12, late_ns=period, realign_after=16)
    m.sent(0, 0)                        # its answer is lost
    got = []
    for k in range(1, 40):
        t = k * period
        m.sent(k, t)
        got.append(m.received(t + 300_000))   # the answer to sample k, 0.3 ms later
    assert got[0] == (0, 1_300_000)            # first matched one behind (it could be a late answer) ...
    assert all(g[1] == 1_300_000 for g in got[:15])
    assert got[15] == (16, 300_000)            # ... until 16 in a row: realigned, sample 0 declared lost
    assert all(g == (k, 300_000) for k, g in enumerate(got[15:], start=16))
    assert m.lost == 1 and m.realigned == 1 and m.answered(39)

    # a real backlog: the controller stalls 8 periods, then answers everything in a burst
    b = AnswerMatcher(max_outstanding=12, late_ns=period, realign_after=16)
    for k in range(9):
        b.sent(k, k * period)
    burst = [b.received(9 * period + 10_000 * i) for i in range(9)]
    assert [x[0] for x in burst] == list(range(9)) and b.lost == 0 and b.realigned == 0


def test_spin_until_checks_before_each_spin_and_gives_up_after_its_time():
    m = AnswerMatcher()
    m.sent(0, 0)
    calls = []

    def spin_once(timeout_sec):  # the executor: the answer to sample 0 arrives in the third callback
        calls.append(timeout_sec)
        assert 0 < timeout_sec <= 0.05
        if len(calls) == 3:
            m.received(10)

    assert spin_until(lambda: m.answered(0), 5.0, spin_once, lambda: False) and len(calls) == 3
    assert spin_until(lambda: m.answered(0), 5.0, spin_once, lambda: True) and len(calls) == 3  # done first
    t0 = time.monotonic()
    assert not spin_until(lambda: m.answered(1), 0.2, lambda timeout_sec: time.sleep(timeout_sec), lambda: False)
    assert 0.2 <= time.monotonic() - t0 < 1.0
    stop = []
    assert not spin_until(lambda: False, 5.0, lambda timeout_sec: stop.append(1), lambda: len(stop) >= 4)
    assert len(stop) == 4


def test_spin_for_spins_about_that_long_or_until_stopped():
    t0 = time.monotonic()
    spin_for(0.15, lambda timeout_sec: time.sleep(timeout_sec), lambda: False)
    assert 0.15 <= time.monotonic() - t0 < 0.8
    n = []
    spin_for(10.0, lambda timeout_sec: n.append(timeout_sec), lambda: len(n) >= 3)
    assert len(n) == 3
