"""``ros2 run gear_adrc controller`` / ``gear-controller``: the ADRC controller as a ROS 2 node.

One observer update per displacement received (docs/model.md): ``v_k =
Controller.step(y_k)``, published on ``gear/control`` (exactly one control per
displacement, so the plant can match answers to samples by order), then
``gear/observer_state`` = [t_k, z1, z2, z3, v_k] (t_k: the sample processed;
the estimates z refer to t_k + h, see docs/adrc.md; with ``state_publish_every`` N only where
k + 1 is a multiple of N, :func:`gear_sim.contract.state_row_due`).

Every :class:`gear_adrc.config.ControllerConfig` field is a ROS parameter
(with its range and description from :data:`gear_adrc.config.PARAMETERS`);
run-time changes are validated as a whole configuration (e.g. the observer's
stability check) and take effect at the next sample.

The node wires ROS to :class:`gear_adrc.controller_loop.ControllerLoop` (the plant's sample index from
the displacements' publication sequence numbers, gaps, re-initialisation, the plant's news of the
applied input on ``gear/plant/applied_input``, rejected measurements, the watchdog); see there.  In
lockstep the loop stays bit-identical to :func:`gear_adrc.closed_loop.simulate`.  At the end it prints
its statistics, and the same as one JSON line (``controller: final statistics (JSON): {...}``).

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

import math
import sys
import time
from typing import Any, Iterator, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.subscription import Subscription
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray

from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.controller_loop import ControllerLoop
from gear_adrc.nodes.params import CONFIG_FIELDS, CONTROLLER_NODE_PARAMETERS, NODE_PARAMETERS  # noqa: F401
from gear_sim import contract as C
from gear_sim.contract import state_row_due
from gear_sim.loop.budget import CONTROLLER_PARTS, Budget
from gear_sim.loop.rows import RowReader
from gear_sim.loop.schedule import SlackPublisher
from gear_sim.loop.stats import ControllerLoopStats, stats_json_line
from gear_sim.ros.lifecycle import guard_change_state, start_up, state_label
from gear_sim.ros.messages import (LoopDiagnosticsPublisher, MatchedReaders, measurement_qos, packed_array,
                                   packed_float64, publisher_qos, qos_profile, wait_for_acks, warm_up_messages)
from gear_sim.ros.parameters import StartupError, declare_parameters
from gear_sim.ros.runtime import StopFlag, run_node

PROG = "controller"

_WATCHDOG_PERIOD_S = 0.05
#: a measurement taken this long (wall ns) after the plant published it means this controller is behind:
#: the plant's news of the samples meanwhile are taken first (:meth:`ControllerNode._take_waiting_news`)
_BEHIND_NS = 500_000


class ControllerNode(LifecycleNode):
    """The controller node; see the module docstring."""

    def __init__(self, stop: StopFlag, context: Any) -> None:
        super().__init__("controller", context=context)
        self._stop, self.exit_status = stop, 0
        specs = CONTROLLER_NODE_PARAMETERS
        self._specs = {s.name: s for s in specs}
        values = declare_parameters(self, specs, "controller")
        try:
            config = ControllerConfig.from_mapping({k: values[k] for k in CONFIG_FIELDS})
        except ConfigError as exc:
            raise StartupError(str(exc)) from None
        self.p = {s.name: values[s.name] for s in NODE_PARAMETERS}
        self.executor_kind = self.p["executor"]
        self.busy_poll = bool(self.p["busy_poll"])
        self._state_every = int(self.p["state_publish_every"])
        self.stats = ControllerLoopStats()
        self.loop = ControllerLoop(config, self.p, self.stats, self.get_logger(), take_news=self._take_waiting_news,
                                   on_config=self._subscribe_applied_input)
        self.ctl = self.loop.ctl
        self._sub_applied = None
        self._applied_rows = RowReader(C.APPLIED_INPUT.type, None)  # (t_a, v_a, t_b, v_b, ...)
        self._read_y = RowReader(C.DISPLACEMENT.type, 1)
        pub = self.create_publisher
        self._pub_v = pub(Float64, C.CONTROL.name, publisher_qos(C.CONTROL))
        self._obs_readers = MatchedReaders()
        self._pub_obs = self._obs_readers.attach(pub(Float64MultiArray, C.OBSERVER_STATE.name,
                                                     publisher_qos(C.OBSERVER_STATE),
                                                     event_callbacks=self._obs_readers.callbacks()))
        self._diag = LoopDiagnosticsPublisher(self, C.CONTROLLER_DIAGNOSTICS, ControllerLoopStats.LABELS, "controller")
        self._diag_slot = SlackPublisher(self._diagnostics_steps, lambda: self.stats.measurements_received)
        self._budget = Budget.from_env()
        if self._budget is not None:  # GEAR_LOOP_BUDGET: each part timed, before the subscriptions take the callbacks
            self._budget.time_parts(self, CONTROLLER_PARTS)
        # raw, as the applied input: y is read from its CDR bytes, no message object is built
        self._sub_y = self.create_subscription(Float64, C.DISPLACEMENT.name, self._on_measurement,
                                               measurement_qos(self.p["measurement_queue_depth"]), raw=True)
        # with the message info (see _on_measurement): its signature alone would make it message-only
        self._sub_y._callback_type = Subscription.CallbackType.WithMessageInfo
        self._subscribe_applied_input(config)
        if self.p["sync_time_to_clock"]:
            self._sub_clock = self.create_subscription(ClockMsg, C.CLOCK_TOPIC.name, self._on_clock,
                                                       qos_profile(C.CLOCK_SUBSCRIPTION_QOS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._watchdog = self.create_timer(_WATCHDOG_PERIOD_S, self.loop.watchdog, clock=steady)
        self._diag_timer = self.create_timer(self.p["diagnostics_period"], self._diag_slot.period, clock=steady)
        # the control and the estimates go out as their CDR bytes, packed in place (gear_sim.ros.messages.Packed)
        self._pack_v = packed_float64()
        self._pack_obs = packed_array(C.OBSERVER_STATE.label, len(C.OBSERVER_STATE.labels))
        warm_up_messages()  # type support loaded now, not at the first diagnostics period
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(lambda params: self.loop.accept({p.name: p.value for p in params}))
        guard_change_state(self)
        c = config
        self.get_logger().info(
            f"controller ready: observer {c.observer}, h = {c.h:g}, gains {c.gains}, control "
            + (f"on from t = {c.enable_time:g}" if c.enabled else "off")
            + f"; subscribed to {self.resolve_topic_name(C.DISPLACEMENT.name)}, publishing "
            f"{self.resolve_topic_name(C.CONTROL.name)}")

    @property
    def config(self) -> ControllerConfig:
        return self.loop.config

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        reason = self.loop.check(self._specs, {prm.name: prm.value for prm in params})
        return SetParametersResult(successful=reason is None, reason=reason or "")

    # ------------------------------------------------------------------ lifecycle (docs/ros.md, "Managed nodes")
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.loop.configure()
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
        self.loop.cleanup()
        self.get_logger().info("unconfigured: every measurement is answered with v = 0, no observer")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.ctl.engaged = False
        self.loop.configured = False
        self._stop.set("lifecycle shutdown")
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ topics in
    def start(self, executor: Any) -> None:
        start_up(self, self.p["autostart"])
        if self._budget is not None:
            self._budget.start()

    def _subscribe_applied_input(self, config: ControllerConfig) -> None:
        if config.observer_input == "applied" and self._sub_applied is None:
            # raw: the two numbers are read from the CDR bytes (rclpy's deserialisation of a labelled
            # array costs more than the observer update itself)
            self._sub_applied = self.create_subscription(Float64MultiArray, C.APPLIED_INPUT.name,
                                                         self._on_applied_input, qos_profile(C.APPLIED_INPUT),
                                                         raw=True)

    def _on_applied_input(self, data: bytes) -> None:
        """Rows [t_j, v applied over [t_j, t_j + h)] from the plant (:meth:`ControllerLoop.news_rows`)."""
        if self.loop.need_init:
            return
        rows = self._applied_rows(data)
        if rows is not None:
            self.loop.news_rows(rows)

    def _take_waiting_news(self) -> None:
        """Take the plant's applied-input news that wait in the queue, before the measurement that came after them.

        The executor would run the queued measurements' callbacks first, so that the samples through a gap
        were predicted, and the next controls computed, with inputs the plant did not apply.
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

    def _on_clock(self, msg: ClockMsg) -> None:
        self.loop.clock_t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _on_measurement(self, msg: Any, info: Any = None) -> None:
        """A measurement's CDR bytes with its message info (the publisher's sequence number): answered at once.

        rclpy's executors pass (msg, info) as two arguments; the EventsExecutor of these wheels passes the
        (msg, info) tuple as one (asking for two raises SystemError there), so both forms are taken.  Bytes
        that are no Float64 count as a measurement that is not finite (rejected).
        """
        if info is None and isinstance(msg, tuple):
            msg, info = msg
        t_in = time.perf_counter_ns()
        row = self._read_y(msg)
        y = row[0] if row is not None else math.nan
        if info:
            behind = time.time_ns() - info.get("source_timestamp", 0) > _BEHIND_NS
            v = self.loop.measure(y, info.get("publication_sequence_number"), behind)
        else:
            v = self.loop.measure(y, None)
        self._pub_v.publish(self._pack_v(0.0 if v is None else v))
        self.stats.compute.add((time.perf_counter_ns() - t_in) * 1e-3)
        # unconfigured: no observer, no observer state; volatile, so written only while a reader is matched;
        # with state_publish_every N, only where the estimates refer to a sample whose truth the plant publishes
        if v is not None and self._obs_readers.count:
            ctl = self.ctl
            every = self._state_every
            if every == 1 or state_row_due(round(ctl.t_last / ctl.config.h) + 1, every):
                z1, z2, z3 = ctl.z
                self._pub_obs.publish(self._pack_obs(ctl.t_last, z1, z2, z3, v))
        self._diag_slot.slack()  # the control is out: the sample's slack

    # ------------------------------------------------------------------ diagnostics, end
    def _diagnostics_steps(self) -> Iterator[None]:
        self.loop.take_counters()
        return self._diag.steps(self.stats, lambda: state_label(self))

    def finish(self, reason: str) -> None:
        if self._budget is not None:
            self._budget.stop()
        if self.context.ok():
            self._diag_slot.now()
            # the last controls and estimates reach a recorder that is behind before this writer is gone
            wait_for_acks((self._pub_v, self._pub_obs, self._diag.row, self._diag.status))
        self.loop.take_counters()
        print(f"controller: stopped ({reason}); final statistics:\n{self.stats.report()}\n"
              + stats_json_line(PROG, self.stats.fields(), reason=reason), flush=True)
        if self._budget is not None:
            print(self._budget.json_line(PROG, self.stats.measurements_received), flush=True)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-controller`` and ``ros2 run gear_adrc controller``; returns the exit status."""
    return run_node(PROG, lambda args, stop, context: ControllerNode(stop, context), argv)


if __name__ == "__main__":
    sys.exit(main())
