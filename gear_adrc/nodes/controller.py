"""``ros2 run gear_adrc controller`` / ``gear-controller``: the ADRC controller as a ROS 2 node.

One observer update per displacement received (SPEC §3): ``v_k =
Controller.step(y_k)``, published on ``gear/control`` (exactly one control per
displacement, so the plant can match answers to samples by order), then
``gear/observer_state`` = [t_k, z1, z2, z3, v_k] (t_k: the sample processed;
the estimates z refer to t_k + h, see docs/adrc.md).

Every :class:`gear_adrc.config.ControllerConfig` field is a ROS parameter
(with its range and description from :data:`gear_adrc.config.PARAMETERS`);
run-time changes are validated as a whole configuration (e.g. the observer's
stability check) and take effect at the next sample.

The observer's time follows the plant's sample index: each displacement's
DDS publication sequence number says which plant sample it is, so a
measurement lost on the way (a gap in the numbers) does not shift the
controller's time: the observer predicts through the gap (its model, no
correction; up to ``max_prediction_samples``, beyond that it re-initialises)
and counts the lost samples.  With ``observer_input = 'applied'`` (default)
the node also subscribes to ``gear/plant/applied_input``, on which the plant
sends [t_j, v applied over [t_j, t_j + h)] (where that is not the control that answered it,
before the next measurement; real time: also every other sample, a sample later): where that differs from the
control sent (a hold or decay of a late control, the fail-safe, a clamp), the observer is
corrected (replayed from that sample, :meth:`gear_adrc.controller.Controller.correct_input`).
A measurement taken late (more than 0.5 ms after it was published) or after a gap first
takes the news waiting in the queue, so that a controller that fell behind integrates what
was applied from the first sample on.  In lockstep the
plant applies what was sent, so nothing changes and the loop stays
bit-identical to :func:`gear_adrc.closed_loop.simulate`.

Faults:

* a measurement that is not finite or beyond ``max_abs_measurement`` never
  reaches the observer: it is counted, the observer predicts over that
  sample and the last valid control is sent again (the sample's time still
  advances);
* no measurement for ``measurement_timeout`` wall seconds (the plant is gone):
  the watchdog reports it once; no control is published while there is no
  measurement; when measurements return the observer is re-initialised
  (z1 = y, z2 = z3 = 0) and its time is the plant's time of that sample, k h
  from the sequence number (0 for a restarted plant), or, with
  ``sync_time_to_clock``, the plant's ``/clock``;
  unless they continue the plant's sample numbers where they stopped (a
  paused plant, e.g. lifecycle inactive: nothing lost, nothing moved), then
  the observer carries on.

Managed node (:mod:`gear_sim.ros.lifecycle`; ``autostart`` true: configured
and activated at start-up).  Every measurement is answered in every state,
so a lockstep plant never waits for a controller that is not active:

* unconfigured: v = 0, no observer (no ``gear/observer_state``);
* inactive (configure, deactivate): v = 0, the observer tracks (observer_state
  with v = 0; :attr:`gear_adrc.controller.Controller.engaged` False);
* active (activate): the compensation, from the next sample; the observer has
  converged meanwhile, so ``ros2 lifecycle set /controller deactivate`` /
  ``activate`` switch the compensation off and on live (an A/B of the loop);
* shutdown: the node stops (exit status 0).
"""
from __future__ import annotations

import array
import math
import struct
import sys
import time
from typing import Any, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.subscription import Subscription
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray
from diagnostic_msgs.msg import DiagnosticArray

from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.controller import MAX_PREDICTION_SAMPLES, Controller, MeasurementError, ObserverDivergedError
from gear_sim import contract as C
from gear_sim.storage.cdr import CdrError, parse_one
from gear_sim.ros.lifecycle import AUTOSTART, guard_change_state, start_up, state_label
from gear_sim.ros.loopstats import ControllerLoopStats
from gear_sim.ros.parameters import DIAGNOSTICS_PERIOD, EXECUTOR, StartupError, check_change, declare_parameters
from gear_sim.spec import ParamSpec, join, names
from gear_sim.ros.diagnostics import LoopDiagnostics
from gear_sim.ros.messages import (diagnostic_array, labelled_array, measurement_qos, publisher_qos, qos_profile,
                                   wait_for_acks, warm_up_messages)
from gear_sim.ros.runtime import StopFlag, run_node

PROG = "controller"

#: settings of the node itself (the ControllerConfig fields come from gear_adrc.config.PARAMETERS)
NODE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("measurement_timeout", float, 0.5, 0.0, 3600.0, min_inclusive=False,
              description="watchdog: wall seconds without a measurement before the plant counts as gone "
                          "(no control is published; the observer re-initialises when measurements return)"),
    ParamSpec("measurement_queue_depth", int, 10, 0, 100000, read_only=True,
              description="queue of the gear/displacement subscription: keep the last this many unprocessed "
                          "measurements (10: an overloaded real-time controller answers at most 10 samples "
                          "late, but loses older ones while it is descheduled); 0: keep all, nothing is ever "
                          "dropped (use it when the measurements come from a replay, which sends bursts)"),
    ParamSpec("max_prediction_samples", int, MAX_PREDICTION_SAMPLES, 0, 100000,
              description="measurements lost in a row (gaps in the plant's sequence numbers) that the observer "
                          "predicts through with its model; a longer gap re-initialises it (0: always re-initialise)"),
    ParamSpec("max_abs_measurement", float, 1000.0, 0.0, None, min_inclusive=False,
              description="measurements with |y| above this (or not finite) are rejected before the observer"),
    ParamSpec("sync_time_to_clock", bool, False, read_only=True,
              description="subscribe to /clock and at (re)initialisation take the observer's time t0 from it, so "
                          "that enable_time and observer_state t are the plant's simulation time even when the "
                          "controller starts late (costs one more message per sample; false: t0 = 0)"),
    DIAGNOSTICS_PERIOD.with_(description=f"wall seconds between loop statistics on {C.CONTROLLER_DIAGNOSTICS.name}"),
    ParamSpec("busy_poll", bool, False, read_only=True,
              description="poll for measurements without sleeping: lower and steadier latency for one busy CPU "
                          "core"),
    EXECUTOR,
    AUTOSTART,
)

#: the node's ROS parameters: every ControllerConfig field, then the node's own settings
CONTROLLER_NODE_PARAMETERS: tuple[ParamSpec, ...] = join(CONFIG_PARAMETERS, NODE_PARAMETERS)
CONFIG_FIELDS = names(CONFIG_PARAMETERS)
_WATCHDOG_PERIOD_S = 0.05
#: a measurement taken this long (wall ns) after the plant published it means this controller is behind:
#: the plant's news of the samples meanwhile are taken first (:meth:`ControllerNode._take_waiting_news`)
_BEHIND_NS = 500_000


class ControllerNode(LifecycleNode):
    """The controller node; see the module docstring."""

    def __init__(self, stop: StopFlag, context: Any) -> None:
        super().__init__("controller", context=context)
        self._stop = stop
        self.exit_status = 0
        specs = CONTROLLER_NODE_PARAMETERS
        self._specs = {s.name: s for s in specs}
        values = declare_parameters(self, specs, "controller")
        try:
            self.config = ControllerConfig.from_mapping({k: values[k] for k in CONFIG_FIELDS})
        except ConfigError as exc:
            raise StartupError(str(exc)) from None
        self.p = {s.name: values[s.name] for s in NODE_PARAMETERS}
        self.executor_kind = self.p["executor"]
        self.busy_poll = bool(self.p["busy_poll"])
        self.ctl = Controller(self.config)
        self.ctl.engaged = False  # until activated (lifecycle)
        self._configured = False
        self.stats = ControllerLoopStats()
        self._pending_config: Optional[ControllerConfig] = None
        self._candidate = self.config
        self._need_init = True
        self._stale = False
        self._last_meas = time.monotonic()
        self._clock_t: Optional[float] = None
        self._warned_rejected = 0
        self._plant_offset: Optional[int] = None  # plant sample index minus this controller's sample index
        self._last_plant_k = -1
        self._warned_gap = 0
        self._sub_applied = None
        self._applied_layout: Optional[tuple] = None  # (bytes, CDR header, offset of the doubles, unpacker)

        self._pub_v = self.create_publisher(Float64, C.CONTROL.name, publisher_qos(C.CONTROL))
        self._pub_obs = self.create_publisher(Float64MultiArray, C.OBSERVER_STATE.name,
                                              publisher_qos(C.OBSERVER_STATE))
        self._pub_diag = self.create_publisher(Float64MultiArray, C.CONTROLLER_DIAGNOSTICS.name,
                                               qos_profile(C.CONTROLLER_DIAGNOSTICS))
        # the standard /diagnostics: one status per period, its level from the loop statistics
        self._pub_std_diag = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS.name, qos_profile(C.DIAGNOSTICS))
        self._std_diag = LoopDiagnostics("controller", self.get_fully_qualified_name())
        self._sub_y = self.create_subscription(Float64, C.DISPLACEMENT.name, self._on_measurement,
                                               measurement_qos(self.p["measurement_queue_depth"]))
        # with the message info (see _on_measurement): its signature alone would make it message-only
        self._sub_y._callback_type = Subscription.CallbackType.WithMessageInfo
        self._subscribe_applied_input(self.config)
        if self.p["sync_time_to_clock"]:
            self._sub_clock = self.create_subscription(ClockMsg, C.CLOCK_TOPIC.name, self._on_clock,
                                                       qos_profile(C.CLOCK_SUBSCRIPTION_QOS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(_WATCHDOG_PERIOD_S, self._check_watchdog, clock=steady)
        self._diag_timer = self.create_timer(self.p["diagnostics_period"], self._publish_diagnostics, clock=steady)
        self._msg_v = Float64()
        self._msg_obs = labelled_array(C.OBSERVER_STATE.label, len(C.OBSERVER_STATE.labels))
        self._msg_diag = labelled_array(",".join(ControllerLoopStats.LABELS), len(ControllerLoopStats.LABELS))
        warm_up_messages()  # type support loaded now, not at the first diagnostics period
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        guard_change_state(self)
        c = self.config
        self.get_logger().info(
            f"controller ready: observer {c.observer}, h = {c.h:g}, gains {c.gains}, control "
            + (f"on from t = {c.enable_time:g}" if c.enabled else "off")
            + f"; subscribed to {self.resolve_topic_name(C.DISPLACEMENT.name)}, publishing "
            f"{self.resolve_topic_name(C.CONTROL.name)}")

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        changes = {}
        for prm in params:
            reason = check_change(self._specs, prm.name, prm.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            if prm.name in CONFIG_FIELDS:
                changes[prm.name] = prm.value
        if changes:
            base = self._pending_config or self.config
            try:
                self._candidate = base.replace(**changes)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list) -> None:
        if any(p.name in CONFIG_FIELDS for p in params):
            self._pending_config = self._candidate
        for prm in params:
            if prm.name in self.p:
                self.p[prm.name] = prm.value
        self.get_logger().info("accepted, in force from the next sample: "
                               + ", ".join(f"{p.name} = {p.value!r}" for p in params))

    # ------------------------------------------------------------------ lifecycle (docs/ros.md, "Managed nodes")
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._configured = True
        self._need_init = True  # a fresh observer from the next measurement
        self.get_logger().info("configured (inactive): the observer tracks from the next measurement, v = 0 "
                               "until activated")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.ctl.engaged = True
        self.get_logger().info(f"active: compensation on from the next sample (t = {self.ctl.t:.10g})")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.ctl.engaged = False
        self.get_logger().info(f"inactive: v = 0 from the next sample (t = {self.ctl.t:.10g}); the observer keeps "
                               f"tracking")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._configured = False
        self._need_init = True
        self.ctl.engaged = False
        self.get_logger().info("unconfigured: every measurement is answered with v = 0, no observer")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.ctl.engaged = False
        self._configured = False
        self._stop.set("lifecycle shutdown")
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ loop
    def start(self, executor: Any) -> None:
        start_up(self, self.p["autostart"])

    def _subscribe_applied_input(self, config: ControllerConfig) -> None:
        if config.observer_input == "applied" and self._sub_applied is None:
            # raw: the two numbers are read from the CDR bytes (rclpy's deserialisation of a labelled
            # array costs more than the observer update itself)
            self._sub_applied = self.create_subscription(Float64MultiArray, C.APPLIED_INPUT.name,
                                                         self._on_applied_input, qos_profile(C.APPLIED_INPUT),
                                                         raw=True)

    def _applied_row(self, data: bytes) -> Optional[tuple[float, float]]:
        """(t_j, v applied) of a gear/plant/applied_input message's CDR bytes; None if it is not such a row."""
        layout = self._applied_layout
        if layout is None or len(data) != layout[0] or data[:4] != layout[1]:
            try:
                parsed = parse_one(C.APPLIED_INPUT.type, data)
            except CdrError:
                return None
            if parsed.count < 2:
                return None
            layout = self._applied_layout = (len(data), bytes(data[:4]), parsed.offset,
                                             struct.Struct(("<" if parsed.little else ">") + "dd"))
        _, _, off, dd = layout
        return dd.unpack_from(data, off)

    def _on_applied_input(self, data: bytes) -> None:
        """[t_j, v applied over [t_j, t_j + h)] from the plant: tell the observer where it differs from the control sent."""
        if self._need_init:
            return
        row = self._applied_row(data)
        if row is None:
            return
        t_j, v = row
        if not (math.isfinite(t_j) and math.isfinite(v)):
            return
        ctl = self.ctl
        if self._plant_offset is None:
            # no sample numbers yet (or a middleware without publication sequence numbers): the row
            # cannot be placed; counted as news that came too late
            ctl.late_corrections += 1
            return
        k = int(round(t_j / ctl.config.h)) - self._plant_offset
        if k >= 0:
            ctl.correct_input(k, v)

    def _on_clock(self, msg: ClockMsg) -> None:
        self._clock_t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _initialise(self) -> None:
        t0 = 0.0
        if self.p["sync_time_to_clock"] and self._clock_t is not None:
            t0 = round(self._clock_t / self.ctl.config.h) * self.ctl.config.h
        self.ctl.reset(None, t0=t0)
        self._need_init = False

    def _follow_plant_index(self, plant_k: int) -> None:
        """Advance the observer to the plant's sample ``plant_k`` (prediction through lost ones)."""
        st = self.stats
        ctl = self.ctl
        if self._plant_offset is None:
            if ctl.k == 0 and not self.p["sync_time_to_clock"]:
                # the first measurement since (re)initialisation: the observer's time is the plant's,
                # t = k h of its sample (0 for a plant that starts, or restarts, with this controller;
                # a controller that missed y_0 or started late must not call sample k "t = 0")
                ctl.reset(None, t0=plant_k * ctl.config.h)
            self._plant_offset = plant_k - ctl.k
        gap = plant_k - self._plant_offset - ctl.k
        if gap < 0:  # the numbers went back: a new publisher (restarted plant)
            self.get_logger().info(f"the plant's sample numbers restarted (sample {plant_k} after "
                                   f"{self._last_plant_k}): observer re-initialised")
            self._need_init = True
            st.observer_resets += 1
            self._initialise()
            self._plant_offset = plant_k
            return
        if gap == 0:
            return
        st.measurements_lost += gap
        if gap > self.p["max_prediction_samples"]:
            self.get_logger().warning(f"{gap} measurements lost (plant samples {plant_k - gap}..{plant_k - 1}), more "
                                      f"than max_prediction_samples = {self.p['max_prediction_samples']}: observer "
                                      f"re-initialised at t = {ctl.t + gap * ctl.config.h:.10g}")
            t_next = ctl.t + gap * ctl.config.h
            # the news of plant_k and after, taken before this measurement (_take_waiting_news), stay
            ctl.reset(None, t0=t_next, keep_news_from=ctl.k + gap)
            self._plant_offset = plant_k
            st.observer_resets += 1
            return
        for _ in range(gap):
            ctl.predict()
        if self._warned_gap == 0 or st.measurements_lost >= 2 * self._warned_gap:
            self._warned_gap = st.measurements_lost
            self.get_logger().warning(f"{gap} measurement(s) lost before plant sample {plant_k}: the observer "
                                      f"predicted through them ({st.measurements_lost} lost so far)")

    def _on_measurement(self, msg: Any, info: Any = None) -> None:
        """A measurement with its message info (the publisher's sequence number).

        rclpy's executors pass (msg, info) as two arguments; the EventsExecutor of these wheels
        passes the (msg, info) tuple as one (an upstream bug; asking for two raises SystemError
        there), so the subscription is marked as wanting the info and both forms are taken here.
        """
        if info is None and isinstance(msg, tuple):
            msg, info = msg
        if info:
            behind = time.time_ns() - info.get("source_timestamp", 0) > _BEHIND_NS
            self._measure(msg, info.get("publication_sequence_number"), behind)
        else:
            self._measure(msg, None)

    def _take_waiting_news(self) -> None:
        """Take the plant's applied-input news that wait in the queue, before the measurement that came after them.

        A controller that fell behind (descheduled, stalled) finds measurements and news queued; the
        executor would run the measurements' callbacks first, so that the samples through a gap were
        predicted, and the next controls computed, with inputs the plant did not apply.  Taken
        first, the observer integrates what the plant applied from the first sample on.
        """
        sub = self._sub_applied
        if sub is None:
            return
        try:
            with sub.handle:
                for _ in range(2 * C.APPLIED_INPUT_QOS.depth):
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    self._on_applied_input(taken[0])
        except InvalidHandle:  # destroyed (shutting down): its news are not needed any more
            return

    def _measure(self, msg: Float64, seq: Optional[int], behind: bool = False) -> None:
        """One measurement; ``seq``: its publisher's sequence number (None: the one after the last);
        ``behind``: it waited in the queue (this controller is late), see :meth:`_take_waiting_news`."""
        t_in = time.perf_counter_ns()
        st = self.stats
        st.measurements_received += 1
        self._last_meas = time.monotonic()
        if not self._configured:  # lifecycle unconfigured: no observer, an explicit zero for the plant's lockstep
            self._stale = False
            self._answer_zero(t_in)
            return
        if self._stale:
            self._stale = False
            if seq and self._last_plant_k >= 0 and int(seq) - 1 == self._last_plant_k + 1 and not self._need_init:
                # the plant's samples go on where they stopped: it paused (lifecycle inactive, or stalled), none
                # was lost and its state did not move, so the observer's estimates still hold
                self.get_logger().info("measurements are back, the plant's samples continuing where they "
                                       "stopped (it paused): the observer carries on")
            else:
                self._need_init = True
                st.observer_resets += 1
                self.get_logger().info("measurements are back: observer re-initialised (z1 = y, z2 = z3 = 0)")
        applied = self._pending_config is not None
        if applied:
            self.ctl.set_config(self._pending_config)
            self.config = self._pending_config
            self._pending_config = None
        if self._need_init:
            self._initialise()
            self._plant_offset = None
            self._last_plant_k = -1
        if not seq and self._last_plant_k >= 0:
            seq = self._last_plant_k + 2
        if seq:  # the plant publishes sample k's measurement as its (k+1)-th
            plant_k = int(seq) - 1
            if self._plant_offset is not None and (behind or plant_k != self._last_plant_k + 1):
                self._take_waiting_news()
            self._follow_plant_index(plant_k)
            self._last_plant_k = plant_k
        ctl = self.ctl
        if applied:
            self._subscribe_applied_input(self.config)
            self.get_logger().info(f"configuration in force from the sample at t = {ctl.t:.10g}")
        y = msg.data
        if not (abs(y) <= self.p["max_abs_measurement"]):  # also catches nan
            st.measurements_rejected += 1
            if self._warned_rejected == 0 or st.measurements_rejected % 1000 == 0:
                self.get_logger().warning(
                    f"rejected measurement {y!r} (not finite or |y| > max_abs_measurement = "
                    f"{self.p['max_abs_measurement']:g}); holding the last valid control {ctl.v:g} "
                    f"({st.measurements_rejected} rejected so far)")
            self._warned_rejected += 1
            v = ctl.predict()
        else:
            try:
                v = ctl.step(y)
            except (ObserverDivergedError, MeasurementError) as exc:
                self.get_logger().error(f"{exc}; observer re-initialised, control 0 for this sample")
                ctl.reset(y, t0=ctl.t, keep_news_from=ctl.k)
                st.observer_resets += 1
                v = 0.0
            st.samples += 1
        self._msg_v.data = v
        self._pub_v.publish(self._msg_v)
        st.controls_published += 1
        st.compute.add((time.perf_counter_ns() - t_in) * 1e-3)
        z1, z2, z3 = ctl.z
        t_k = ctl.t_last
        self._msg_obs.data = array.array("d", (t_k, z1, z2, z3, v))
        self._pub_obs.publish(self._msg_obs)
        st.t = t_k
        st.v = v

    def _answer_zero(self, t_in: int) -> None:
        """Unconfigured: answer the measurement with v = 0 (no observer, no observer_state)."""
        self._msg_v.data = 0.0
        self._pub_v.publish(self._msg_v)
        st = self.stats
        st.controls_published += 1
        st.v = 0.0
        st.compute.add((time.perf_counter_ns() - t_in) * 1e-3)

    def _check_watchdog(self) -> None:
        if self._stale or self.stats.measurements_received == 0:
            return
        silent = time.monotonic() - self._last_meas
        if silent > self.p["measurement_timeout"]:
            self._stale = True
            self._clock_t = None
            self.stats.watchdog_trips += 1
            self.get_logger().warning(
                f"no measurement for {silent:.2f} s (measurement_timeout = {self.p['measurement_timeout']:g} s): "
                f"plant gone? No control is published until measurements return; the observer will be "
                f"re-initialised then")

    # ------------------------------------------------------------------ diagnostics, end
    def _take_counters(self) -> None:
        """The controller's own counters (whole run: a reset keeps them) into the statistics about to be reported."""
        st, ctl = self.stats, self.ctl
        st.limited = ctl.limited_count
        st.input_corrections = ctl.input_corrections
        st.late_corrections = ctl.late_corrections

    def _publish_diagnostics(self) -> None:
        self._take_counters()
        fields = self.stats.fields()
        self._msg_diag.data = array.array("d", fields.values())
        try:
            self._pub_diag.publish(self._msg_diag)
            self._pub_std_diag.publish(diagnostic_array([self._std_diag.update(fields, state_label(self))],
                                                        self.get_clock().now().to_msg()))
        except Exception:
            pass

    def finish(self, reason: str) -> None:
        if self.context.ok():
            self._publish_diagnostics()
            # the last controls and estimates reach a recorder that is behind before this writer is gone
            # (CI, a loaded lockstep session: the recorder lacked the last 7 controls without it)
            wait_for_acks((self._pub_v, self._pub_obs, self._pub_diag, self._pub_std_diag))
        self._take_counters()
        print(f"controller: stopped ({reason}); final statistics:\n{self.stats.report()}", flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-controller`` and ``ros2 run gear_adrc controller``; returns the exit status."""
    return run_node(PROG, lambda args, stop, context: ControllerNode(stop, context), argv)


if __name__ == "__main__":
    sys.exit(main())
