"""The controller node's per-measurement logic without ROS: the plant's sample index, news, re-initialisation.

The observer's time follows the plant's sample index: each displacement's publication sequence number
says which plant sample it is (the plant publishes sample k's measurement as its (k+1)-th), so a
measurement lost on the way (a gap in the numbers) does not shift the controller's time: the observer
predicts through the gap (its model, no correction; up to ``max_prediction_samples``, beyond that it
re-initialises) and counts the lost samples.  Numbers that go back mean a restarted plant: the observer
re-initialises.

News: the plant sends [t_j, v applied over [t_j, t_j + h)] where that is not the control that answered
y_j (:meth:`ControllerLoop.news`); the observer is corrected from that sample on
(:meth:`gear_adrc.controller.Controller.correct_input`).  A measurement taken late, or after a gap,
first takes the news waiting in the queue (``take_news``), so that a controller that fell behind
integrates what was applied from the first sample on.  In lockstep the plant applies what was sent,
so nothing changes and the loop stays bit-identical to :func:`gear_adrc.closed_loop.simulate`.

Faults: a measurement that is not finite or beyond ``max_abs_measurement`` never reaches the observer
(counted; the observer predicts over that sample and the last valid control is sent again); no
measurement for ``measurement_timeout`` wall s (:meth:`ControllerLoop.watchdog`): reported once, and when
measurements return the observer re-initialises (z1 = y, z2 = z3 = 0) at the plant's time of that
sample, unless they continue the plant's sample numbers where they stopped (a paused plant).

Lifecycle (the node's state): unconfigured, every measurement is answered with v = 0 and no observer;
inactive, the observer tracks and v = 0 (``engaged`` False); active, the compensation.
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Mapping, MutableMapping, Optional

from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.controller import Controller, MeasurementError, ObserverDivergedError
from gear_sim.loop.policy import Log
from gear_sim.loop.stats import ControllerLoopStats
from gear_sim.spec import ParamSpec, check_change, names

#: the node's parameters that are :class:`ControllerConfig` fields
CONFIG_FIELDS = frozenset(names(CONFIG_PARAMETERS))


class ControllerLoop:
    """One controller's answers to the plant's measurements; see the module docstring.

    Parameters
    ----------
    config : the controller's configuration (a change comes into force at the next measurement,
        :meth:`set_config`).
    settings : the node's settings, read when used: ``max_prediction_samples``, ``max_abs_measurement``,
        ``measurement_timeout`` (s), ``sync_time_to_clock``.
    stats : the counters it keeps.
    log : info / warning / error messages.
    take_news : takes the applied-input news waiting in the queue (calling :meth:`news` for each).
    on_config : called with a configuration once it is in force.
    """

    def __init__(self, config: ControllerConfig, settings: MutableMapping[str, Any], stats: ControllerLoopStats,
                 log: Log,
                 *, take_news: Callable[[], None] = lambda: None,
                 on_config: Callable[[ControllerConfig], None] = lambda config: None) -> None:
        self.config, self.p, self.stats, self.log = config, settings, stats, log
        self.take_news, self.on_config = take_news, on_config
        self.ctl = Controller(config)
        self.ctl.engaged = False  # until activated (lifecycle)
        self.configured = False
        self.pending_config: Optional[ControllerConfig] = None
        self._candidate = config  # checked, not yet set (:meth:`check`, :meth:`accept`)
        self.need_init = True
        self.stale = False
        self.last_meas = time.monotonic()
        self.clock_t: Optional[float] = None  # the plant's /clock (sync_time_to_clock)
        self._warned_rejected = 0
        self.plant_offset: Optional[int] = None  # plant sample index minus this controller's sample index
        self.last_plant_k = -1
        self._warned_gap = 0

    # ------------------------------------------------------------------ lifecycle
    def configure(self) -> None:
        self.configured = True
        self.need_init = True  # a fresh observer from the next measurement

    def cleanup(self) -> None:
        self.configured = False
        self.need_init = True
        self.ctl.engaged = False

    # ------------------------------------------------------------------ run-time parameter changes
    def check(self, specs: Mapping[str, ParamSpec], changes: Mapping[str, Any]) -> Optional[str]:
        """Why these parameter changes are refused (naming the parameter and the bound), or None.  The
        configuration fields among them are checked as a whole configuration, with the changes already waiting
        (e.g. the observer's stability check)."""
        for name, value in changes.items():
            reason = check_change(specs, name, value)
            if reason is not None:
                return reason
        fields = {k: v for k, v in changes.items() if k in CONFIG_FIELDS}
        if fields:
            try:
                self._candidate = (self.pending_config or self.config).replace(**fields)
            except ConfigError as exc:
                return str(exc)
        return None

    def accept(self, changes: Mapping[str, Any]) -> None:
        """Changes that were checked and set: the node's settings now, the configuration from the next measurement."""
        if any(k in CONFIG_FIELDS for k in changes):
            self.pending_config = self._candidate
        self.p.update({k: v for k, v in changes.items() if k in self.p})
        self.log.info("accepted, in force from the next sample: "
                      + ", ".join(f"{k} = {v!r}" for k, v in changes.items()))

    # ------------------------------------------------------------------ inputs
    def news(self, t_j: float, v: float) -> None:
        """The plant applied ``v`` over [t_j, t_j + h): correct the observer where that differs from the control sent."""
        if self.need_init or not (math.isfinite(t_j) and math.isfinite(v)):
            return
        ctl = self.ctl
        if self.plant_offset is None:
            # no sample numbers yet (or a middleware without publication sequence numbers): the row
            # cannot be placed; counted as news that came too late
            ctl.late_corrections += 1
            return
        k = int(round(t_j / ctl.config.h)) - self.plant_offset
        if k >= 0:
            ctl.correct_input(k, v)

    def news_rows(self, rows: "tuple[float, ...]") -> None:
        """Several rows of news in one message, ``(t_a, v_a, t_b, v_b, ...)`` (:meth:`news` for each)."""
        news = self.news
        for i in range(0, len(rows) - 1, 2):
            news(rows[i], rows[i + 1])

    def watchdog(self) -> None:
        """Periodically: no measurement for ``measurement_timeout`` s means the plant is gone (reported once)."""
        if self.stale or self.stats.measurements_received == 0:
            return
        silent = time.monotonic() - self.last_meas
        if silent > self.p["measurement_timeout"]:
            self.stale = True
            self.clock_t = None
            self.stats.watchdog_trips += 1
            self.log.warning(f"no measurement for {silent:.2f} s (measurement_timeout = "
                             f"{self.p['measurement_timeout']:g} s): plant gone? No control is published until "
                             f"measurements return; the observer will be re-initialised then")

    def measure(self, y: float, seq: Optional[int], behind: bool = False) -> Optional[float]:
        """One measurement; ``seq``: its publisher's sequence number (None: the one after the last); ``behind``:
        it waited in the queue (this controller is late).  Returns the control v to send; None when
        unconfigured (send v = 0, and no observer state)."""
        st = self.stats
        st.measurements_received += 1
        self.last_meas = time.monotonic()
        if not self.configured:  # no observer, an explicit zero for the plant's lockstep
            self.stale = False
            st.controls_published += 1
            st.v = 0.0
            return None
        if self.stale:
            self.stale = False
            if seq and self.last_plant_k >= 0 and int(seq) - 1 == self.last_plant_k + 1 and not self.need_init:
                # the plant's samples go on where they stopped: it paused, none was lost and its state did
                # not move, so the observer's estimates still hold
                self.log.info("measurements are back, the plant's samples continuing where they stopped (it "
                              "paused): the observer carries on")
            else:
                self.need_init = True
                st.observer_resets += 1
                self.log.info("measurements are back: observer re-initialised (z1 = y, z2 = z3 = 0)")
        applied = self.pending_config is not None
        if applied:
            self.ctl.set_config(self.pending_config)
            self.config, self.pending_config = self.pending_config, None
        if self.need_init:
            self._initialise()
            self.plant_offset = None
            self.last_plant_k = -1
        if not seq and self.last_plant_k >= 0:
            seq = self.last_plant_k + 2
        if seq:
            plant_k = int(seq) - 1
            if self.plant_offset is not None and (behind or plant_k != self.last_plant_k + 1):
                self.take_news()
            self._follow_plant_index(plant_k)
            self.last_plant_k = plant_k
        ctl = self.ctl
        if applied:
            self.on_config(self.config)
            self.log.info(f"configuration in force from the sample at t = {ctl.t:.10g}")
        if not (abs(y) <= self.p["max_abs_measurement"]):  # also catches nan
            st.measurements_rejected += 1
            if self._warned_rejected == 0 or st.measurements_rejected % 1000 == 0:
                self.log.warning(f"rejected measurement {y!r} (not finite or |y| > max_abs_measurement = "
                                 f"{self.p['max_abs_measurement']:g}); holding the last valid control {ctl.v:g} "
                                 f"({st.measurements_rejected} rejected so far)")
            self._warned_rejected += 1
            v = ctl.predict()
        else:
            try:
                v = ctl.step(y)
            except (ObserverDivergedError, MeasurementError) as exc:
                self.log.error(f"{exc}; observer re-initialised, control 0 for this sample")
                ctl.reset(y, t0=ctl.t, keep_news_from=ctl.k)
                st.observer_resets += 1
                v = 0.0
            st.samples += 1
        st.controls_published += 1
        st.t = ctl.t_last
        st.v = v
        return v

    def take_counters(self) -> None:
        """The controller's own counters (whole run: a reset keeps them) into the statistics."""
        st, ctl = self.stats, self.ctl
        st.limited = ctl.limited_count
        st.input_corrections = ctl.input_corrections
        st.late_corrections = ctl.late_corrections

    # ------------------------------------------------------------------ the sample index
    def _initialise(self) -> None:
        t0 = 0.0
        if self.p["sync_time_to_clock"] and self.clock_t is not None:
            t0 = round(self.clock_t / self.ctl.config.h) * self.ctl.config.h
        self.ctl.reset(None, t0=t0)
        self.need_init = False

    def _follow_plant_index(self, plant_k: int) -> None:
        """Advance the observer to the plant's sample ``plant_k`` (prediction through lost ones)."""
        st, ctl = self.stats, self.ctl
        if self.plant_offset is None:
            if ctl.k == 0 and not self.p["sync_time_to_clock"]:
                # the first measurement since (re)initialisation: the observer's time is the plant's, t = k h
                # of its sample (0 for a plant that starts, or restarts, with this controller)
                ctl.reset(None, t0=plant_k * ctl.config.h)
            self.plant_offset = plant_k - ctl.k
        gap = plant_k - self.plant_offset - ctl.k
        if gap < 0:  # the numbers went back: a new publisher (restarted plant)
            self.log.info(f"the plant's sample numbers restarted (sample {plant_k} after {self.last_plant_k}): "
                          f"observer re-initialised")
            self.need_init = True
            st.observer_resets += 1
            self._initialise()
            self.plant_offset = plant_k
            return
        if gap == 0:
            return
        st.measurements_lost += gap
        if gap > self.p["max_prediction_samples"]:
            t_next = ctl.t + gap * ctl.config.h
            self.log.warning(f"{gap} measurements lost (plant samples {plant_k - gap}..{plant_k - 1}), more than "
                             f"max_prediction_samples = {self.p['max_prediction_samples']}: observer "
                             f"re-initialised at t = {t_next:.10g}")
            # the news of plant_k and after, taken before this measurement (take_news), stay
            ctl.reset(None, t0=t_next, keep_news_from=ctl.k + gap)
            self.plant_offset = plant_k
            st.observer_resets += 1
            return
        for _ in range(gap):
            ctl.predict()
        if self._warned_gap == 0 or st.measurements_lost >= 2 * self._warned_gap:
            self._warned_gap = st.measurements_lost
            self.log.warning(f"{gap} measurement(s) lost before plant sample {plant_k}: the observer predicted "
                             f"through them ({st.measurements_lost} lost so far)")
