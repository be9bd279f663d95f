"""The loop statistics of both nodes (no ROS): what they count, publish as diagnostics and report at the end.

:class:`LatencyHistogram`
    durations in microseconds into log-spaced bins: percentiles with a
    relative resolution of about 1 % and bounded memory, however long the run;
    the exact maximum and mean are kept beside.
:class:`PlantLoopStats`, :class:`ControllerLoopStats`
    the counters and histograms each node keeps, with :meth:`fields` (the
    labelled row published on the diagnostics topic) and :meth:`report`
    (the text printed at shutdown).
:func:`stats_json_line`
    the final statistics as one machine-readable line beside the report
    (``NODE: final statistics (JSON): {...}``), which tests and tools read.

Definitions (docs/ros.md):

* achieved rate: (ticks - 1) / (time of the last tick - time of the first tick), in samples per wall second;
* tick jitter: how late each tick starts behind its absolute deadline ``t_start + k/rate_hz``, in µs;
* round trip: from the plant's publish of y_k to the arrival of the control answering it, in µs;
* deadline miss: at the tick that integrates sample k, the control answering y_k has not arrived.
"""
from __future__ import annotations

import array
import json
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np


class LatencyHistogram:
    """Histogram of durations (µs) with log-spaced bins.

    :meth:`add` only stores the value in a buffer (a few tens of ns, the loop calls it every sample);
    the buffer is binned, vectorised, when any figure is read (:attr:`count`, :meth:`percentile`, ...: the
    diagnostics period) or when it holds :data:`FOLD_AT` values.  The bins, maximum, minimum and total are
    those that adding the values one by one gives, bit for bit.

    Parameters
    ----------
    lowest_us : values below this fall into the first bin (reported as <= lowest_us).
    highest_us : values above this fall into the last bin (the exact maximum is kept anyway).
    bins_per_decade : resolution; 200 per decade gives bins 1.16 % wide.
    """

    #: values buffered before they are binned at the latest
    FOLD_AT = 4096

    def __init__(self, lowest_us: float = 0.1, highest_us: float = 1e8, bins_per_decade: int = 200) -> None:
        if not (0 < lowest_us < highest_us):
            raise ValueError(f"need 0 < lowest_us < highest_us, got {lowest_us!r}, {highest_us!r}")
        self.lowest_us = float(lowest_us)
        self.bins_per_decade = int(bins_per_decade)
        self._log_lo = math.log10(self.lowest_us)
        self._n_bins = int(math.ceil((math.log10(highest_us) - self._log_lo) * self.bins_per_decade)) + 1
        self._counts = np.zeros(self._n_bins, dtype=np.int64)
        self._count = 0
        self._total = 0.0
        self._max = float("nan")
        self._min = float("nan")
        self._pending = array.array("d")

    def add(self, value_us: float) -> None:
        """Record one duration in µs (negative values count as 0)."""
        pending = self._pending
        pending.append(value_us)
        if len(pending) >= self.FOLD_AT:
            self.fold()

    def _bin(self, v: float) -> int:
        """The bin of one value (> lowest_us), as math gives it."""
        i = int((math.log10(v) - self._log_lo) * self.bins_per_decade) + 1
        return i if i < self._n_bins else self._n_bins - 1

    def fold(self) -> None:
        """Bin the buffered values now (every figure read does; a loop can do it where it has time)."""
        if not self._pending:
            return
        v = np.frombuffer(self._pending, dtype=np.float64)
        self._pending = array.array("d")
        v = np.where(v > 0.0, v, 0.0)  # negative (and nan) count as 0
        above = v > self.lowest_us
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            x = (np.log10(v) - self._log_lo) * self.bins_per_decade
            idx = np.where(above, np.minimum(np.floor(x), self._n_bins - 2) + 1, 0).astype(np.int64)
            # where numpy's log10 might round to the other side of a bin edge than math's: math decides
            near = np.flatnonzero(above & (np.abs(x - np.rint(x)) < 1e-6))
        for j in near:
            idx[j] = self._bin(float(v[j]))
        self._counts += np.bincount(idx, minlength=self._n_bins)
        vmax, vmin = float(v.max()), float(v.min())
        if self._count == 0:
            self._max, self._min = vmax, vmin
        else:
            self._max, self._min = max(self._max, vmax), min(self._min, vmin)
        self._count += len(v)
        # one by one, as a running sum adds them (accumulate adds in order; sum would pair them)
        self._total = float(np.add.accumulate(np.concatenate(([self._total], v)))[-1])

    def _folded(self) -> "LatencyHistogram":
        self.fold()
        return self

    count = property(lambda self: self._folded()._count, doc="values recorded")
    total = property(lambda self: self._folded()._total, doc="their sum, µs (one by one)")
    max = property(lambda self: self._folded()._max, doc="the largest, µs (nan if none)")
    min = property(lambda self: self._folded()._min, doc="the smallest, µs (nan if none)")

    def _upper_edge(self, i: int) -> float:
        return 10.0 ** (self._log_lo + i / self.bins_per_decade)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0 < q <= 100) in µs: the upper edge of its bin, capped at the maximum; nan if empty."""
        return self.percentiles(q)[0]

    def percentiles(self, *qs: float) -> tuple[float, ...]:
        """:meth:`percentile` of each q, from one pass over the bins."""
        for q in qs:
            if not 0.0 < q <= 100.0:
                raise ValueError(f"q must be in (0, 100], got {q!r}")
        if self.count == 0:
            return tuple(float("nan") for _ in qs)
        ranks = [math.ceil(q / 100.0 * self._count) for q in qs]
        # the first bin with rank values up to it
        found = np.searchsorted(np.cumsum(self._counts), ranks).tolist()
        return tuple(self._max if i >= self._n_bins - 1 else min(self._upper_edge(i), self._max) for i in found)

    @property
    def mean(self) -> float:
        return self.total / self._count if self.count else float("nan")

    def merge(self, other: "LatencyHistogram") -> None:
        """Add another histogram with the same binning."""
        if other._n_bins != self._n_bins or other.bins_per_decade != self.bins_per_decade:
            raise ValueError("histograms have different binning")
        if other.count == 0:
            return
        self.fold()
        self._counts += other._counts
        self._max = other._max if self._count == 0 else max(self._max, other._max)
        self._min = other._min if self._count == 0 else min(self._min, other._min)
        self._count += other._count
        self._total += other._total


#: what precedes the JSON object on a node's statistics line
JSON_MARK = ": final statistics (JSON): "


def stats_json_line(node: str, fields: dict[str, float], **extra: object) -> str:
    """``NODE: final statistics (JSON): {...}``: the fields (NaN, inf as null) and ``extra``, on one line."""
    row = {"node": node, **extra, **{k: (v if math.isfinite(v) else None) for k, v in fields.items()}}
    return f"{node}{JSON_MARK}{json.dumps(row, allow_nan=False)}"


def _r(x: float, nd: int = 1) -> str:
    return "-" if x != x else f"{x:.{nd}f}"


@dataclass
class PlantLoopStats:
    """What the plant node counts; all times wall clock.

    Attributes (counts are samples unless said otherwise)
    ----------
    samples : samples integrated (plant steps).
    deadline_misses : ticks where the control answering the last displacement had not arrived.
    controls_received, controls_rejected, controls_clamped : control messages; non-finite ones
        are rejected (the last valid value is held); beyond the actuator limit: clamped.
    failsafe_samples : samples integrated with the fail-safe zero control (controller silent).
    failsafe_events : how often the fail-safe engaged.
    decayed_samples : samples where the last control was older than ``hold_samples`` and decayed.
    interlock_samples : samples before ``control_enable_time`` (v forced to 0 by the interlock).
    lost_answers, surplus_answers : see :class:`gear_sim.loop.answers.AnswerMatcher`.
    work : per sample, the time from the tick to the end of its publishing, µs.
    overruns : real time: how often the loop fell so far behind (> 50 ms) that the schedule restarted.
    """

    rate_hz: float = float("nan")
    samples: int = 0
    deadline_misses: int = 0
    controls_received: int = 0
    controls_rejected: int = 0
    controls_clamped: int = 0
    failsafe_samples: int = 0
    failsafe_events: int = 0
    decayed_samples: int = 0
    interlock_samples: int = 0
    lost_answers: int = 0
    surplus_answers: int = 0
    overruns: int = 0
    sim_time: float = 0.0
    jitter: LatencyHistogram = field(default_factory=LatencyHistogram)
    round_trip: LatencyHistogram = field(default_factory=LatencyHistogram)
    work: LatencyHistogram = field(default_factory=LatencyHistogram)
    first_tick_ns: Optional[int] = None
    last_tick_ns: Optional[int] = None
    ticks: int = 0

    def tick(self, now_ns: int, lateness_ns: Optional[int]) -> None:
        """Record a tick at now_ns, late by lateness_ns behind its deadline (None: lockstep, no deadline)."""
        if self.first_tick_ns is None:
            self.first_tick_ns = now_ns
        self.last_tick_ns = now_ns
        self.ticks += 1
        if lateness_ns is not None:
            self.jitter.add(lateness_ns * 1e-3)

    @property
    def achieved_rate_hz(self) -> float:
        if self.ticks < 2 or self.last_tick_ns == self.first_tick_ns:
            return float("nan")
        return (self.ticks - 1) / ((self.last_tick_ns - self.first_tick_ns) * 1e-9)

    @property
    def miss_fraction(self) -> float:
        return self.deadline_misses / self.samples if self.samples else float("nan")

    @property
    def histograms(self) -> tuple[LatencyHistogram, ...]:
        return self.jitter, self.round_trip, self.work

    LABELS = ("samples", "sim_time", "rate_hz_target", "rate_hz_achieved",
              "jitter_p50_us", "jitter_p99_us", "jitter_max_us",
              "rtt_p50_us", "rtt_p99_us", "rtt_max_us",
              "deadline_misses", "controls_received", "controls_rejected", "controls_clamped",
              "failsafe_samples", "failsafe_events", "interlock_samples",
              "lost_answers", "surplus_answers", "overruns", "work_p50_us", "work_p99_us", "work_max_us",
              "decayed_samples")

    def fields(self) -> dict[str, float]:
        """The diagnostics row, in :attr:`LABELS` order."""
        j, r, w = self.jitter, self.round_trip, self.work
        vals = (self.samples, self.sim_time, self.rate_hz, self.achieved_rate_hz,
                *j.percentiles(50, 99), j.max, *r.percentiles(50, 99), r.max,
                self.deadline_misses, self.controls_received, self.controls_rejected, self.controls_clamped,
                self.failsafe_samples, self.failsafe_events, self.interlock_samples,
                self.lost_answers, self.surplus_answers, self.overruns,
                *w.percentiles(50, 99), w.max, self.decayed_samples)
        return {k: float(v) for k, v in zip(self.LABELS, vals)}

    def report(self, mode: str) -> str:
        """Multi-line human-readable summary."""
        f = self.fields()
        lines = [f"plant loop statistics ({mode}): {self.samples} samples, simulation time {self.sim_time:.4g}"]
        lines.append(f"  achieved rate {_r(f['rate_hz_achieved'])} samples/s" +
                     (f" (target {self.rate_hz:g})" if mode == "real-time" else " (lockstep, as fast as possible)"))
        if self.jitter.count:
            lines.append(f"  tick jitter (lateness behind deadline) p50 {_r(f['jitter_p50_us'])} us, "
                         f"p99 {_r(f['jitter_p99_us'])} us, max {_r(f['jitter_max_us'])} us")
        lines.append(f"  round trip displacement -> control p50 {_r(f['rtt_p50_us'])} us, "
                     f"p99 {_r(f['rtt_p99_us'])} us, max {_r(f['rtt_max_us'])} us ({self.round_trip.count} matched)")
        if self.work.count:
            lines.append(f"  work per tick (integrate + publish) p50 {_r(f['work_p50_us'])} us, "
                         f"p99 {_r(f['work_p99_us'])} us, max {_r(f['work_max_us'])} us")
        frac = self.miss_fraction
        lines.append(f"  deadline misses {self.deadline_misses} ({_r(100 * frac, 3)} %)"
                     + (f", overruns {self.overruns}" if mode == "real-time" else ""))
        lines.append(f"  controls received {self.controls_received}, rejected (non-finite) {self.controls_rejected}, "
                     f"clamped {self.controls_clamped}; lost answers {self.lost_answers}, "
                     f"surplus {self.surplus_answers}")
        lines.append(f"  fail-safe samples {self.failsafe_samples} in {self.failsafe_events} episode(s), "
                     f"decayed (stale control) samples {self.decayed_samples}, "
                     f"interlock samples {self.interlock_samples}")
        return "\n".join(lines)


@dataclass
class ControllerLoopStats:
    """What the controller node counts.

    Attributes
    ----------
    samples : measurements processed by the observer.
    measurements_received, measurements_rejected : non-finite or beyond ``max_abs_measurement``
        are rejected before the observer; the last valid control is sent again.
    controls_published : one per measurement received.
    watchdog_trips : how often the measurements stopped for longer than ``measurement_timeout``.
    observer_resets : re-initialisations (after a watchdog trip or a diverged observer).
    limited : samples where the controller's own output/rate limit changed v.
    measurements_lost : plant samples whose measurement never arrived (gaps in the publisher's
        sequence numbers); the observer predicted through each gap.
    input_corrections : samples where the plant applied another input than the controller sent
        (from gear/plant_state); the observer was told (``observer_input='applied'``).
    late_corrections : such news that came too late to replay.
    compute : time from the measurement's arrival in the callback to the control's publish, µs.
    """

    samples: int = 0
    measurements_received: int = 0
    measurements_rejected: int = 0
    controls_published: int = 0
    watchdog_trips: int = 0
    observer_resets: int = 0
    limited: int = 0
    measurements_lost: int = 0
    input_corrections: int = 0
    late_corrections: int = 0
    t: float = 0.0
    v: float = 0.0
    compute: LatencyHistogram = field(default_factory=LatencyHistogram)

    @property
    def histograms(self) -> tuple[LatencyHistogram, ...]:
        return (self.compute,)

    LABELS = ("samples", "t", "v", "measurements_received", "measurements_rejected", "controls_published",
              "watchdog_trips", "observer_resets", "limited",
              "compute_p50_us", "compute_p99_us", "compute_max_us",
              "measurements_lost", "input_corrections", "late_corrections")

    def fields(self) -> dict[str, float]:
        c = self.compute
        vals = (self.samples, self.t, self.v, self.measurements_received, self.measurements_rejected,
                self.controls_published, self.watchdog_trips, self.observer_resets, self.limited,
                *c.percentiles(50, 99), c.max,
                self.measurements_lost, self.input_corrections, self.late_corrections)
        return {k: float(v) for k, v in zip(self.LABELS, vals)}

    def report(self) -> str:
        f = self.fields()
        return "\n".join([
            f"controller loop statistics: {self.samples} samples processed, controller time {self.t:.4g}",
            f"  measurements received {self.measurements_received}, rejected {self.measurements_rejected}; "
            f"controls published {self.controls_published}; limited {self.limited}",
            f"  compute (measurement in -> control out) p50 {_r(f['compute_p50_us'])} us, "
            f"p99 {_r(f['compute_p99_us'])} us, max {_r(f['compute_max_us'])} us",
            f"  watchdog trips {self.watchdog_trips}, observer re-initialisations {self.observer_resets}",
            f"  measurements lost {self.measurements_lost} (predicted through); inputs corrected "
            f"{self.input_corrections} (too late to replay: {self.late_corrections})",
        ])
