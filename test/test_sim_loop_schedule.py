"""gear_sim.loop.schedule: absolute deadlines, catch-up, and the restart after an overrun (no DDS, a fake clock)."""
from __future__ import annotations

from gear_sim.loop.schedule import DeadlineSchedule, SlackPublisher, period_ns

MS = 1_000_000


class FakeClock:
    def __init__(self) -> None:
        self.now = 0

    def __call__(self) -> int:
        return self.now


def test_deadlines_are_absolute_and_the_last_stretch_is_polled():
    clock = FakeClock()
    s = DeadlineSchedule(1000.0, busy_wait_ns=200_000, clock=clock)
    s.start(0)
    waits = []

    def spin_once(timeout_sec):  # sleeps as asked; a poll (0) costs 50 us
        waits.append(timeout_sec)
        clock.now += int(timeout_sec * 1e9) if timeout_sec else 50_000

    assert s.wait(spin_once, lambda: False) == MS
    assert waits[0] == 0.0008 and all(w == 0.0 for w in waits[1:]) and len(waits) == 5
    clock.now += 300_000  # the work took 0.3 ms: the next deadline is still 2 ms, not 2.3 ms
    assert not s.advance(1000.0)
    assert s.deadline == 2 * MS
    assert s.wait(spin_once, lambda: False) == 2 * MS
    assert s.wait(lambda timeout_sec: None, lambda: True) == 2 * MS  # due: no wait
    s.deadline = 3 * MS
    assert s.wait(lambda timeout_sec: None, lambda: True) is None  # stopped while waiting


def test_a_late_tick_is_caught_up_and_a_stall_restarts_the_schedule():
    clock = FakeClock()
    s = DeadlineSchedule(1000.0, busy_wait_ns=0, clock=clock)
    s.start(0)
    clock.now = 20 * MS  # 19 ms late: caught up (the next ticks run at once)
    assert not s.advance(1000.0) and s.deadline == 2 * MS
    clock.now = 80 * MS  # 78 ms behind: more than 50 ms and 3 periods, an overrun
    assert s.advance(1000.0)
    assert s.deadline == 81 * MS and s.overruns == 1
    # at 10 samples/s, 3 periods (300 ms) are the bound, not 50 ms
    slow = DeadlineSchedule(10.0, busy_wait_ns=0, clock=clock)
    slow.start(clock.now)
    clock.now += 350 * MS
    assert not slow.advance(10.0)
    clock.now += 500 * MS
    assert slow.advance(10.0)


def test_a_rate_change_takes_the_new_period_from_the_next_deadline():
    clock = FakeClock()
    s = DeadlineSchedule(1000.0, busy_wait_ns=0, clock=clock)
    s.start(0)
    assert not s.advance(500.0)
    assert s.deadline == MS + 2 * MS and s.period_ns == period_ns(500.0) == 2 * MS


def test_tune_thread_sets_the_timer_slack_and_warns_when_fifo_is_refused(monkeypatch):
    import ctypes
    import os

    from gear_sim.loop.schedule import tune_thread

    warned = []
    tune_thread(0, warned.append)
    assert warned == []
    assert ctypes.CDLL(None).prctl(30, 0, 0, 0, 0) == 1  # PR_GET_TIMERSLACK of this thread: 1 ns

    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    tune_thread(5, warned.append)
    assert len(warned) == 1 and "realtime_priority = 5" in warned[0] and "normal scheduling" in warned[0]


def test_the_diagnostics_go_step_by_step_in_the_slack_while_the_loop_runs_and_at_once_when_it_stands():
    done, samples = [], [0]

    def steps():
        n = samples[0]
        for part in ("a", "b"):
            done.append((part, n))
            yield
        done.append(("end", n))

    slot = SlackPublisher(steps, lambda: samples[0])
    slot.period()  # the loop ran since start (the count moved from unknown): started, nothing done yet
    assert done == [] and slot.due
    samples[0] = 5
    slot.slack()  # one step per sample's slack
    assert done == [("a", 5)]
    slot.slack()
    slot.slack()
    assert done == [("a", 5), ("b", 5), ("end", 5)] and not slot.due
    slot.slack()  # nothing more until the next period
    assert len(done) == 3
    slot.period()  # it moved: started again
    samples[0] = 6
    slot.slack()
    assert done[3:] == [("a", 6)] and slot.due
    slot.period()  # it moved (5 -> 6): the unfinished one at once, a new one started
    assert done[4:] == [("b", 6), ("end", 6)] and slot.due
    slot.period()  # stood still for a whole period: the started one and a new one, at once
    assert done[6:] == [("a", 6), ("b", 6), ("end", 6)] * 2 and not slot.due


def test_now_publishes_what_is_counted_now_and_drops_the_publication_under_way():
    done, samples = [], [0]

    def steps():
        done.append(("start", samples[0]))
        yield
        done.append(("end", samples[0]))

    slot = SlackPublisher(steps, lambda: samples[0])
    slot.period()
    slot.slack()  # started: its first step ran
    samples[0] = 7
    slot.now()  # the run's end: one whole publication of now, the half-done one not finished
    assert done == [("start", 0), ("start", 7), ("end", 7)] and not slot.due
    slot.slack()
    assert len(done) == 3
