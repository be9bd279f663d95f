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

Faults:

* a measurement that is not finite or beyond ``max_abs_measurement`` never
  reaches the observer: it is counted and the last valid control is sent
  again (the sample's time still advances);
* no measurement for ``measurement_timeout`` wall seconds (the plant is gone):
  the watchdog reports it once; no control is published while there is no
  measurement; when measurements return the observer is re-initialised
  (z1 = y, z2 = z3 = 0) and its time restarts at 0 (a restarted plant starts
  at t = 0), or, with ``sync_time_to_clock``, at the plant's ``/clock``.
"""
from __future__ import annotations

import array
import sys
import time
from typing import Any, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray

from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.controller import Controller, MeasurementError, ObserverDivergedError
from gear_sim import contract as C
from gear_sim.ros.loopstats import ControllerLoopStats
from gear_sim.ros.parameters import DIAGNOSTICS_PERIOD, EXECUTOR, StartupError, check_change, declare_parameters
from gear_sim.spec import ParamSpec, join, names
from gear_sim.ros.messages import labelled_array, measurement_qos, qos_profile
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
)

#: the node's ROS parameters: every ControllerConfig field, then the node's own settings
CONTROLLER_NODE_PARAMETERS: tuple[ParamSpec, ...] = join(CONFIG_PARAMETERS, NODE_PARAMETERS)
CONFIG_FIELDS = names(CONFIG_PARAMETERS)
_WATCHDOG_PERIOD_S = 0.05


class ControllerNode(Node):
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
        self.stats = ControllerLoopStats()
        self._pending_config: Optional[ControllerConfig] = None
        self._candidate = self.config
        self._need_init = True
        self._stale = False
        self._last_meas = time.monotonic()
        self._clock_t: Optional[float] = None
        self._warned_rejected = 0

        self._pub_v = self.create_publisher(Float64, C.CONTROL.name, qos_profile(C.CONTROL))
        self._pub_obs = self.create_publisher(Float64MultiArray, C.OBSERVER_STATE.name,
                                              qos_profile(C.OBSERVER_STATE))
        self._pub_diag = self.create_publisher(Float64MultiArray, C.CONTROLLER_DIAGNOSTICS.name,
                                               qos_profile(C.CONTROLLER_DIAGNOSTICS))
        self._sub_y = self.create_subscription(Float64, C.DISPLACEMENT.name, self._on_measurement,
                                               measurement_qos(self.p["measurement_queue_depth"]))
        if self.p["sync_time_to_clock"]:
            self._sub_clock = self.create_subscription(ClockMsg, C.CLOCK_TOPIC.name, self._on_clock,
                                                       qos_profile(C.CLOCK_SUBSCRIPTION_QOS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(_WATCHDOG_PERIOD_S, self._check_watchdog, clock=steady)
        self._diag_timer = self.create_timer(self.p["diagnostics_period"], self._publish_diagnostics, clock=steady)
        self._msg_v = Float64()
        self._msg_obs = labelled_array(C.OBSERVER_STATE.label, len(C.OBSERVER_STATE.labels))
        self._msg_diag = labelled_array(",".join(ControllerLoopStats.LABELS), len(ControllerLoopStats.LABELS))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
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

    # ------------------------------------------------------------------ loop
    def start(self, executor: Any) -> None:
        pass

    def _on_clock(self, msg: ClockMsg) -> None:
        self._clock_t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _initialise(self) -> None:
        t0 = 0.0
        if self.p["sync_time_to_clock"] and self._clock_t is not None:
            t0 = round(self._clock_t / self.ctl.config.h) * self.ctl.config.h
        self.ctl.reset(None, t0=t0)
        self._need_init = False

    def _on_measurement(self, msg: Float64) -> None:
        t_in = time.perf_counter_ns()
        st = self.stats
        st.measurements_received += 1
        self._last_meas = time.monotonic()
        if self._stale:
            self._stale = False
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
        ctl = self.ctl
        if applied:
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
            v = ctl.skip()
        else:
            try:
                v = ctl.step(y)
            except (ObserverDivergedError, MeasurementError) as exc:
                self.get_logger().error(f"{exc}; observer re-initialised, control 0 for this sample")
                ctl.reset(y, t0=ctl.t)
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
        st.limited = ctl.limited_count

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
    def _publish_diagnostics(self) -> None:
        self._msg_diag.data = array.array("d", self.stats.fields().values())
        try:
            self._pub_diag.publish(self._msg_diag)
        except Exception:
            pass

    def finish(self, reason: str) -> None:
        if self.context.ok():
            self._publish_diagnostics()
        print(f"controller: stopped ({reason}); final statistics:\n{self.stats.report()}", flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-controller`` and ``ros2 run gear_adrc controller``; returns the exit status."""
    return run_node(PROG, lambda args, stop, context: ControllerNode(stop, context), argv)


if __name__ == "__main__":
    sys.exit(main())
