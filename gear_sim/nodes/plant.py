"""``ros2 run gear_sim plant`` / ``gear-plant``: the gear pair as a ROS 2 node.

The node wires ROS to plain classes: the sample loop (:class:`gear_sim.loop.plant_loop.PlantLoop`: per
sample k, y_k out on ``gear/displacement`` and ``/clock``, the control answering it, the integration, the
state row on ``gear/plant_state`` and the applied input on ``gear/plant/applied_input``; lockstep is
bit-identical to :func:`gear_adrc.closed_loop.simulate`), the start-up gates
(:mod:`gear_sim.loop.startup`), run-time parameter changes (:mod:`gear_sim.loop.settings`) and the
recorder's flow control (:mod:`gear_sim.loop.flow`).  The node itself: publishers and subscriptions,
the executor the loop spins while it waits, the lifecycle, the one-``/clock``-per-domain check,
diagnostics, and the final statistics (printed, and as one JSON line ``plant: final statistics (JSON):
{...}``).

Managed node (:mod:`gear_sim.ros.lifecycle`): the loop runs only while active; ``deactivate`` pauses it at
a sample boundary (y_k out, v_k not yet applied), ``activate`` resumes it; the pause counts as neither the
controller's silence nor loop time.  Parameters: :data:`gear_sim.nodes.params.PLANT_PARAMETERS`, docs/ros.md.
"""
from __future__ import annotations

import math
import sys
from typing import Any, Iterator, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray

from gear_sim import contract as C
from gear_sim.loop.answers import spin_for
from gear_sim.loop.budget import PLANT_PARTS, Budget
from gear_sim.loop.flow import RecorderFlow
from gear_sim.loop.plant_loop import CONFIRM_ROWS, PlantLoop
from gear_sim.loop.rows import RowReader
from gear_sim.loop.schedule import SlackPublisher, tune_thread
from gear_sim.loop.settings import PendingChanges
from gear_sim.loop.stats import PlantLoopStats
from gear_sim.loop.startup import CLOCK_DISCOVERY_S, PeerCounts, StartGate, connect
from gear_sim.loop.trajectory import Trajectory
from gear_sim.nodes.params import GEAR_FIELDS, PLANT_PARAMETERS
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import GearPlant
from gear_sim.loop.progress import RecorderLag
from gear_sim.ros.clock import other_publishers
from gear_sim.ros.lifecycle import guard_change_state, start_up, state_label
from gear_sim.ros.messages import (LoopDiagnosticsPublisher, MatchedReaders, packed_array, packed_clock,
                                   packed_float64, packed_rows, publisher_qos, qos_profile, wait_for_acks,
                                   warm_up_messages)
from gear_sim.ros.parameters import StartupError, declare_parameters
from gear_sim.ros.runtime import StopFlag, run_node

PROG = "plant"


class PlantNode(LifecycleNode):
    """The plant node; see the module docstring."""

    def __init__(self, stop: StopFlag, context: Any) -> None:
        super().__init__("plant", context=context)
        self._stop, self.exit_status = stop, 0
        self._changes = PendingChanges({s.name: s for s in PLANT_PARAMETERS}, GEAR_FIELDS)
        self.p = p = declare_parameters(self, PLANT_PARAMETERS, "plant")
        try:
            gear = GearParams(**{k: p[k] for k in GEAR_FIELDS})
            self.plant = GearPlant.from_settings(gear, p, compiled=False)  # no numba in the node
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        self.executor_kind = p["executor"]
        self.lockstep = bool(p["lockstep"])
        self.mode = "lockstep" if self.lockstep else "real-time"
        self.stats = PlantLoopStats(rate_hz=p["rate_hz"])
        self._gate = StartGate(p["wait_for_subscriptions"], p["wait_for_state_subscriptions"], p["wait_for_recorder"])
        self._executor: Any = None
        self._finished = self._active = False

        pub = self.create_publisher
        self._pub_y = pub(Float64, C.DISPLACEMENT.name, publisher_qos(C.DISPLACEMENT))
        self._state_readers, self._clock_readers = MatchedReaders(), MatchedReaders()
        self._pub_state = self._state_readers.attach(pub(Float64MultiArray, C.PLANT_STATE.name,
                                                         publisher_qos(C.PLANT_STATE),
                                                         event_callbacks=self._state_readers.callbacks()))
        self._pub_applied = pub(Float64MultiArray, C.APPLIED_INPUT.name, qos_profile(C.APPLIED_INPUT))
        # no /clock publisher at all without publish_clock: another loop's plant may then be the clock
        self._pub_clock = self._clock_readers.attach(pub(ClockMsg, C.CLOCK_TOPIC.name, publisher_qos(C.CLOCK_TOPIC),
                                                         event_callbacks=self._clock_readers.callbacks())
                                                     ) if p["publish_clock"] else None
        self._diag = LoopDiagnosticsPublisher(self, C.PLANT_DIAGNOSTICS, PlantLoopStats.LABELS, "plant")
        # raw: v is read from the control's CDR bytes, no message object is built (gear_sim.loop.rows)
        self._read_v = RowReader(C.CONTROL.type, 1)
        self._sub_v = self.create_subscription(Float64, C.CONTROL.name, self._on_control, qos_profile(C.CONTROL),
                                              raw=True)
        self._published = {self.resolve_topic_name(t.name): 0 for t in (C.DISPLACEMENT, C.PLANT_STATE, C.CLOCK_TOPIC)}
        self._topic_y, self._topic_state, self._topic_clock = self._published
        self._topic_control = self.resolve_topic_name(C.CONTROL.name)
        flow = None
        if self.lockstep and p["lockstep_recorder_lag"] > 0:  # wait while the recorder lags too far behind
            flow = RecorderFlow(RecorderLag(int(p["lockstep_recorder_lag"]), float(p["lockstep_recorder_timeout"])),
                                self._published, self._topic_control, lambda: self.stats.controls_received,
                                self.get_logger(), C.RECORDER_PROGRESS.name)
            self._sub_progress = self.create_subscription(
                Float64MultiArray, C.RECORDER_PROGRESS.name,
                lambda m: flow.progress(m.layout.dim[0].label if len(m.layout.dim) else "", m.data),
                qos_profile(C.RECORDER_PROGRESS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_slot = SlackPublisher(self._diagnostics_steps, lambda: self.stats.samples)
        self._diag_timer = self.create_timer(p["diagnostics_period"], self._diag_slot.period, clock=steady)
        # every per-sample message goes out as its CDR bytes, packed in place (gear_sim.ros.messages.Packed)
        self._pack_y, self._pack_clock = packed_float64(), packed_clock()
        self._pack_state = packed_array(C.PLANT_STATE.label, len(C.PLANT_STATE.labels))
        # rows -> Packed: news, one row (with the confirmations waiting, more); confirmations, full blocks
        self._pack_applied = {n: packed_rows(C.APPLIED_INPUT.label, len(C.APPLIED_INPUT.labels), n)
                              for n in (1, CONFIRM_ROWS)}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(lambda params: self._changes.accept({p.name: p.value for p in params}))
        guard_change_state(self)
        self.loop = PlantLoop(self.plant, p, self.stats, self, self.get_logger(), lockstep=self.lockstep,
                              stopped=stop.is_set, active=lambda: self._active, boundary=self._apply_pending,
                              flow_wait=None if flow is None else (lambda: flow.wait(self.spin_once, stop.is_set)),
                              trajectory=Trajectory() if p["trajectory_file"] else None)
        self.loop.warm_up()
        warm_up_messages()
        self._budget = Budget.from_env()
        if self._budget is not None:  # GEAR_LOOP_BUDGET: each part of a sample timed
            self._budget.time_parts(self, PLANT_PARTS)
        self.get_logger().info(
            f"plant ready: {self.mode}" + ("" if self.lockstep else f" at {p['rate_hz']:g} samples/s")
            + f", h = {p['h']:g}, omega = {gear.omega:g}, x0 = ({p['initial_u']:g}, {p['initial_du']:g}); "
            f"publishing {self.resolve_topic_name(C.DISPLACEMENT.name)}, subscribed to {self._topic_control}")

    # ------------------------------------------------------------------ parameters (gear_sim.loop.settings)
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        reason = self._changes.check(self.plant, {prm.name: prm.value for prm in params})
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_pending(self) -> None:
        """At a sample boundary: bring the accepted run-time changes into force."""
        changes = self._changes.apply(self.plant, self.p)
        if changes:
            if "rate_hz" in changes:
                self.stats.rate_hz = changes["rate_hz"]
            self.get_logger().info("in force from sample %d (t = %g): %s" % (
                self.plant.k, self.plant.t, ", ".join(f"{k} = {v!r}" for k, v in changes.items())))

    # ------------------------------------------------------------------ lifecycle (docs/ros.md, "Managed nodes")
    def _entered(self, message: str) -> TransitionCallbackReturn:
        self.get_logger().info(message)
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._entered(f"configured (inactive): the simulation stands at t = {self.plant.t:.10g} until "
                             f"activated")

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        return self._entered(f"active: the simulation runs from t = {self.plant.t:.10g}")

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        return self._entered("inactive: the simulation pauses at the next sample boundary (nothing is published "
                             "but the diagnostics; activate resumes it where it stopped)")

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._entered(f"unconfigured: the simulation stands at t = {self.plant.t:.10g} (its state is kept: "
                             f"the controller and the recorder number the samples; a fresh start is a new process)")

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._stop.set("lifecycle shutdown")
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ start-up
    def start(self, executor: Any) -> None:
        self._executor = executor
        start_up(self, self.p["autostart"])

    def _spin_for(self, seconds: float) -> None:
        spin_for(seconds, self._executor.spin_once, self._stop.is_set)

    def _counts(self) -> PeerCounts:
        rec = self.p["wait_for_recorder"]  # the graph, not matching: this plant's own gear/control reader excluded
        return PeerCounts(self._sub_v.get_publisher_count(), self._pub_y.get_subscription_count(),
                          self._pub_state.get_subscription_count(),
                          self.count_subscribers(self._topic_control) - 1 if rec else None,
                          self.count_subscribers(self.resolve_topic_name(C.OBSERVER_STATE.name)) if rec else None)

    def _wait_for_peers(self) -> bool:
        ok = connect(self._gate, self._counts, self._spin_for, self._stop.is_set, self.get_logger(),
                     topic=self._topic_control, limit_s=self.p["startup_timeout"])
        if ok is False:
            self.exit_status = 1
            self._stop.set("startup_timeout")
        return bool(ok)

    def _clock_is_free(self) -> bool:
        """False (and exit status 2) if another node publishes /clock: one clock per domain (gear_sim.ros.clock)."""
        others = other_publishers(self, C.CLOCK_TOPIC.name)
        if others:
            self.get_logger().error(
                f"refusing to start: {', '.join(others)} already publish(es) {C.CLOCK_TOPIC.name}, and "
                f"publish_clock is true; one clock per ROS domain: run this plant with -p publish_clock:=false "
                f"(launch: publish_clock:=false)")
            self.exit_status = 2
            self._stop.set("another /clock publisher")
        return not others

    # ------------------------------------------------------------------ the loop
    def run(self) -> None:
        """The sample loop; runs in the main thread and spins the node's executor while it waits."""
        try:
            tune_thread(self.p["realtime_priority"], self.get_logger().warning)
            while not self._stop.is_set():
                if not self._active:  # lifecycle unconfigured or inactive: the simulation stands still
                    self._spin_for(0.02)
                    continue
                if not self.loop.started:
                    if self.lockstep or self.p["wait_for_controller"]:
                        if not self._wait_for_peers():
                            return
                    elif self.p["publish_clock"]:
                        self._spin_for(CLOCK_DISCOVERY_S)  # see another /clock publisher before the check
                    if self.p["publish_clock"] and not self._clock_is_free():
                        return
                if self._budget is not None and not self.loop.started:
                    self._budget.start()
                self._state_readers.refresh()  # the gates counted them; their matched events may still wait
                self._clock_readers.refresh()
                if self.loop.run():  # until stopped, finished or deactivated
                    # the run is over: say so at once (a session then stops the controller before the silence
                    # looks like a lost plant to its watchdog), then let the subscribers acknowledge
                    self._diag_slot.now()
                    self._wait_acked()
                    self._stop.set(f"finished max_samples = {self.p['max_samples']}")
        except Exception as exc:  # the node reports and stops instead of dying silently
            self.get_logger().error(f"plant loop failed: {type(exc).__name__}: {exc}")
            self.exit_status = 1
            self._stop.set("error")

    # ------------------------------------------------------------------ topics out (the loop's ports)
    # /clock and the state rows are volatile: a reader gets only what is written once it is matched, so
    # they are built and written only while one is (a write no one reads costs the plant about 35 us a
    # sample at 1 kHz; gear_sim.ros.messages.MatchedReaders)
    def measurement(self, y: float, t: float) -> None:
        self._pub_y.publish(self._pack_y(y))
        self._published[self._topic_y] += 1
        clock = self._pub_clock
        if clock is not None and self._clock_readers.count:
            clock.publish(self._pack_clock(t))
            self._published[self._topic_clock] += 1
        if not self.loop.policy.answered:  # no control came for the last sample: no round trip to wait for
            self._diag_slot.slack()

    def state(self, row: tuple) -> None:
        if self._state_readers.count:
            self._pub_state.publish(self._pack_state(*row))
            self._published[self._topic_state] += 1

    def applied(self, rows: tuple) -> None:
        width = len(C.APPLIED_INPUT.labels)
        n = len(rows) // width
        pack = self._pack_applied.get(n)
        if pack is None:
            pack = self._pack_applied[n] = packed_rows(C.APPLIED_INPUT.label, width, n)
        self._pub_applied.publish(pack(*rows))

    def _on_control(self, data: bytes) -> None:
        row = self._read_v(data)
        self.loop.on_control(row[0] if row is not None else math.nan)  # bytes that are no Float64: rejected
        self._diag_slot.slack()  # the round trip is over: the sample's slack

    def spin_once(self, timeout_sec: float) -> None:
        self._executor.spin_once(timeout_sec=timeout_sec)

    def _wait_acked(self, timeout_s: float = 1.0) -> None:
        """Before a planned exit: give reliable subscribers (a recorder) time to acknowledge the last samples."""
        wait_for_acks((self._pub_y, self._pub_state, self._pub_applied, self._pub_clock), timeout_s)

    def _diagnostics_steps(self) -> Iterator[None]:
        self.loop.take_answer_counts()
        return self._diag.steps(self.stats, lambda: state_label(self))

    # ------------------------------------------------------------------ the end
    def finish(self, reason: str) -> None:
        if self._finished:
            return
        self._finished = True
        self._stop.set(reason)
        if self._budget is not None:
            self._budget.stop()
        self.loop.take_answer_counts()
        if self.context.ok():
            if self.loop.state_due:  # stopped between samples: the last integrated sample's state too
                try:
                    self.loop.publish_state()
                except Exception:
                    pass
            try:
                self.loop.send_confirmations()
            except Exception:
                pass
            self._diag_slot.now()
        print(self.loop.final_statistics(PROG, reason, self.resolve_topic_name(C.APPLIED_INPUT.name)), flush=True)
        if self._budget is not None:
            print(self._budget.json_line(PROG, self.stats.samples), flush=True)
        if self.loop.trajectory is not None:
            path = self.p["trajectory_file"]
            try:
                self.loop.trajectory.save(path)
                print(f"plant: wrote {len(self.loop.trajectory)} samples to {path}", flush=True)
            except OSError as exc:
                print(f"plant: error: cannot write trajectory_file {path!r}: {exc}", file=sys.stderr, flush=True)
                self.exit_status = 1


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-plant`` and ``ros2 run gear_sim plant``; returns the exit status."""
    return run_node(PROG, lambda args, stop, context: PlantNode(stop, context), argv)


if __name__ == "__main__":
    sys.exit(main())
