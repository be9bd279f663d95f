"""gear_sim.loop.budget: exclusive CPU time per part, the rest, and off unless asked for."""
from __future__ import annotations

import threading

import pytest

from gear_sim.loop.budget import ENV, REST, THREADS, TIMER, Budget


def fake_clock():
    """A clock (ns) that advances only when told: ``clock.now += ns``."""
    def clock() -> int:
        return clock.now
    clock.now = 0
    return clock


def test_nested_parts_count_their_exclusive_time_and_the_rest_is_the_executors():
    thread, proc = fake_clock(), fake_clock()
    b = Budget(clock=thread, process_clock=proc)
    assert b._clock_ns == 0.0  # the fake clock costs nothing

    def publish():
        thread.now += 3000

    def state():
        thread.now += 1000
        pub()

    pub = b.wrap("publish", publish)
    st = b.wrap("state", state)
    b.start()
    for _ in range(4):
        st()
        thread.now += 500  # not wrapped: the executor's
    proc.now = thread.now + 4 * 2000  # the middleware threads: 2 us per sample
    r = b.report(4)
    assert r["publish"] == pytest.approx(3.0) and r["state"] == pytest.approx(1.0)
    assert r[REST] == pytest.approx(0.5) and r[THREADS] == pytest.approx(2.0) and r[TIMER] == 0.0
    assert r["total"] == pytest.approx(6.5) and r["samples"] == 4.0
    b.stop()
    thread.now += 10**6  # after stop: neither counted nor in the totals
    st()
    assert b.report(4) == r


def test_calls_before_start_and_from_other_threads_pass_through():
    thread = fake_clock()
    b = Budget(clock=thread, process_clock=thread)
    f = b.wrap("part", lambda: 7)
    assert f() == 7 and b.calls["part"] == 0
    b.start()
    done = []
    t = threading.Thread(target=lambda: done.append(f()))
    t.start()
    t.join()
    assert done == [7] and b.calls["part"] == 0
    assert f() == 7 and b.calls["part"] == 1
    assert Budget(clock=thread, process_clock=thread).report(10) == {}  # never started


def test_from_env(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert Budget.from_env() is None
    monkeypatch.setenv(ENV, "0")
    assert Budget.from_env() is None
    monkeypatch.setenv(ENV, "1")
    assert isinstance(Budget.from_env(), Budget)


def test_time_parts_wraps_each_path_and_skips_missing_owners():
    thread = fake_clock()
    b = Budget(clock=thread, process_clock=thread)

    class Box:
        pass

    root, pub = Box(), Box()
    root.pub, root.absent = pub, None
    pub.publish = lambda x: (setattr(thread, "now", thread.now + 2000), x)[1]
    root.build = lambda: thread.__setattr__("now", thread.now + 1000)
    b.time_parts(root, (("pub.publish", "publish"), ("build", "build"), ("absent.publish", "never")))
    assert "never" not in b.ns
    b.start()
    assert root.pub.publish(5) == 5
    root.build()
    r = b.report(1)
    assert r["publish"] == pytest.approx(2.0) and r["build"] == pytest.approx(1.0)

