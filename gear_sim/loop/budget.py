"""The per-sample CPU budget of a loop node (no ROS): where each sample's CPU time goes, part by part.

Switched on by the environment variable ``GEAR_LOOP_BUDGET=1`` (``bench/bench_loop.py --budget`` sets
it); off, nothing is wrapped and nothing costs.  On, a node wraps the callables of each part
(:meth:`Budget.wrap`: a port, a publisher's ``publish``, a statistics method) so that each call adds its
*exclusive* CPU time (its own, less that of wrapped calls inside it) to its part.  The clock is the
calling thread's CPU time (``time.thread_time_ns``): what a part costs, not how long a busy machine
kept it waiting.  What no wrapper covers in the node's thread is the executor's own share (waiting,
taking and deserialising messages, dispatching callbacks: ``executor and the rest``), what the
process's other threads spend is the middleware's (``middleware threads``).  The clock's own cost is
measured and taken off each call (``timer``: what the measurement itself still cost).

At the end :meth:`Budget.report` gives µs per sample for each part (docs/benchmarks.md, "Per-sample
budget"), and the node prints it as one line ``NODE: per-sample budget (JSON): {...}``.  Which
callables of a node make which part is a table of attribute paths (:data:`PLANT_PARTS`,
:data:`CONTROLLER_PARTS`), applied by :meth:`Budget.time_parts`.
"""
from __future__ import annotations

import functools
import json
import os
import threading
import time
from typing import Any, Callable, Iterable, Optional

#: the environment variable that switches the budget on
ENV = "GEAR_LOOP_BUDGET"
#: what precedes the JSON object on a node's budget line
JSON_MARK = ": per-sample budget (JSON): "
#: the part of the node's thread that no wrapper covers, and that of the process's other threads
REST, THREADS, TIMER = "executor and the rest", "middleware threads", "timer"
_BOOK, _STATS, _DIAG = "sample bookkeeping", "statistics", "diagnostics"

#: the plant node's parts: (attribute path from the node, part); a path whose owner is None is skipped
PLANT_PARTS: tuple[tuple[str, str], ...] = (
    ("loop.on_control", "take control: match, policy"),
    ("loop._emit_measurement", _BOOK), ("loop._finish_sample", _BOOK),
    ("loop.policy.realtime", _BOOK), ("loop.policy.lockstep", _BOOK),
    ("plant.step", "integrate"), ("plant.prepare", "integrate"),
    ("measurement", "displacement + /clock: build"), ("_pub_y.publish", "displacement: publish"),
    ("_pub_clock.publish", "/clock: publish"),
    ("state", "plant_state: build"), ("_pub_state.publish", "plant_state: publish"),
    ("applied", "applied_input: build"), ("_pub_applied.publish", "applied_input: publish"),
    ("stats.jitter.add", _STATS), ("stats.round_trip.add", _STATS), ("stats.work.add", _STATS),
    ("stats.tick", _STATS),
    ("stats.fields", _DIAG), ("_diag_slot.now", _DIAG), ("_diag_slot.slack", _DIAG),
    ("loop.trajectory.add", "trajectory file"),
)
#: the controller node's parts (its callbacks are wrapped before the subscriptions take them)
CONTROLLER_PARTS: tuple[tuple[str, str], ...] = (
    ("_on_measurement", "control + observer_state: build"), ("_on_applied_input", "take applied_input news"),
    ("loop.measure", "observer + law"),
    ("_pub_v.publish", "control: publish"), ("_pub_obs.publish", "observer_state: publish"),
    ("stats.compute.add", _STATS), ("stats.fields", _DIAG), ("_diag_slot.now", _DIAG), ("_diag_slot.slack", _DIAG),
)


def _clock_cost_ns(clock: Callable[[], int], n: int = 2000) -> float:
    t0 = clock()
    for _ in range(n):
        clock()
    return (clock() - t0) / n


class Budget:
    """CPU time per part of one node's samples; see the module docstring.

    Parameters
    ----------
    clock : the calling thread's CPU time in ns.
    process_clock : the whole process's CPU time in ns.
    """

    def __init__(self, clock: Callable[[], int] = time.thread_time_ns,
                 process_clock: Callable[[], int] = time.process_time_ns) -> None:
        self.clock, self.process_clock = clock, process_clock
        self.ns: dict[str, int] = {}
        self.calls: dict[str, int] = {}
        self._child = [0]  # wrapped time inside the call now running, per nesting level
        self._thread: Optional[int] = None
        self._t0 = self._p0 = 0
        self._end: Optional[tuple[int, int]] = None
        self._clock_ns = _clock_cost_ns(clock)

    @classmethod
    def from_env(cls) -> Optional["Budget"]:
        """A budget if ``GEAR_LOOP_BUDGET`` is set to something other than ``0`` or empty, else None."""
        return cls() if os.environ.get(ENV, "0") not in ("", "0") else None

    def start(self) -> None:
        """From now on (the node's thread; the first sample): the totals the parts are taken from."""
        self._thread = threading.get_ident()
        self._t0, self._p0 = self.clock(), self.process_clock()

    def stop(self) -> None:
        """The end of the samples (the node's thread): what comes after is not counted."""
        if self._thread is not None and self._end is None:
            self._end = (self.clock(), self.process_clock())

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` with its exclusive CPU time added to ``part`` (calls from another thread pass through)."""
        self.ns.setdefault(part, 0)
        self.calls.setdefault(part, 0)
        clock, child, ns, calls = self.clock, self._child, self.ns, self.calls

        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._thread != threading.get_ident() or self._end is not None:
                return fn(*args, **kwargs)
            child.append(0)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                total = clock() - t0
                inner = child.pop()
                ns[part] += total - inner
                calls[part] += 1
                child[-1] += total
        return timed

    def time_parts(self, root: Any, parts: Iterable[tuple[str, str]]) -> None:
        """Replace each callable at a dotted attribute path from ``root`` (``"loop.policy.realtime"``) by
        itself :meth:`wrapped <wrap>` into its part; paths through an attribute that is None are skipped."""
        for path, part in parts:
            *owners, name = path.split(".")
            owner = root
            for attr in owners:
                owner = getattr(owner, attr)
                if owner is None:
                    break
            else:
                setattr(owner, name, self.wrap(part, getattr(owner, name)))

    def report(self, samples: int) -> dict[str, float]:
        """µs per sample of each part, of :data:`REST`, :data:`THREADS` and :data:`TIMER`, and ``total``
        (the process's CPU); empty before :meth:`start` or without samples."""
        if self._thread is None or samples <= 0:
            return {}
        end = self._end or (self.clock(), self.process_clock())
        thread_ns, process_ns = end[0] - self._t0, end[1] - self._p0
        # each wrapped call reads the clock twice: one reading's cost lies inside its own time, the
        # other's in its caller's
        timer_ns = sum(self.calls.values()) * 2 * self._clock_ns
        parts = {k: max(v - self.calls[k] * self._clock_ns, 0.0) for k, v in self.ns.items()}
        out = {k: v / samples * 1e-3 for k, v in parts.items()}
        out[REST] = max(thread_ns - sum(parts.values()) - timer_ns, 0.0) / samples * 1e-3
        out[TIMER] = timer_ns / samples * 1e-3
        out[THREADS] = max(process_ns - thread_ns, 0) / samples * 1e-3
        out["total"] = process_ns / samples * 1e-3
        out["samples"] = float(samples)
        return out

    def json_line(self, node: str, samples: int) -> str:
        """``NODE: per-sample budget (JSON): {...}``."""
        return f"{node}{JSON_MARK}{json.dumps(self.report(samples))}"
