"""``ros2 run gear_sim plant`` / ``gear-plant``: the gear pair as a ROS 2 node.

Per sample k (SPEC §3, the same calls in the same order as
:func:`gear_adrc.closed_loop.simulate`):

1. ``y_k = plant.measure()``; publish ``gear/displacement`` = y_k, then ``/clock`` = t_k;
2. the control v_k answering y_k: lockstep waits for it; real time takes what
   has arrived by the next tick (else holds the last valid one: a deadline miss);
3. ``plant.step(v_k)`` (actuator interlock and clamp, zero-order hold, RK4 sub-steps); then y_{k+1}
   goes out, and ``gear/plant_state`` = [t_k, x1, x2, x3, v applied over [t_k, t_k + h)] as soon as
   the control answering y_{k+1} has arrived (or, without one, before sample k+1 is integrated):
   outside the round trip, which it would otherwise slow (bench/bench_loop.py: p99 1244 -> 851 us).
   ``gear/plant/applied_input`` = [t_k, v applied] tells the controller's observer what was applied:
   where the v applied is not the control that answered y_k (clamped, interlocked, held, a timeout),
   before y_{k+1}; in real time also for every other sample, with the state row (which control
   answered which sample is a guess by order, see below, and a wrong guess must not hide a held
   control; outside the round trip, as the state row).

Real time: the main thread runs the samples at ``rate_hz`` against absolute
deadlines; while it waits it spins the node's one executor (callbacks: the
control, parameter services, timers), the last ``busy_wait_us`` before a
deadline by polling; the integration of [t_k, t_k + h) happens at
the tick that ends the interval, with the control that arrived during it, so a
run without deadline misses computes exactly what lockstep computes.
Lockstep: it publishes y_k and spins until the control answering it arrives
(at most ``lockstep_timeout``).  Controls are matched to samples by order (the
controller answers every displacement once; :class:`AnswerMatcher`).

Missing controls (real time), measured by ``bench/bench_gaps.py``: a late or lost control
is replaced by the last valid one (hold) while that is at most ``hold_samples`` sample
periods old; older, it decays to zero with the time constant ``decay_samples``; after
``control_timeout`` wall seconds without any, zero (fail-safe).

Faults: no valid control for ``control_timeout`` (lockstep: one sample not
answered within ``lockstep_timeout``) -> zero control (fail-safe), one
warning, back to closed loop when control returns.  Non-finite controls are
rejected and counted (the last valid value is held); |v| beyond
``actuator_limit`` is clamped and counted.

Managed node (:mod:`gear_sim.ros.lifecycle`; ``autostart`` true: configured and
activated at start-up): the sample loop runs only while the node is active.
``deactivate`` pauses it at the next sample boundary (y_k is out, v_k not yet
applied): the simulation time stands still, nothing but the diagnostics is
published; ``activate`` resumes it where it stopped, and the pause counts as
neither the controller's silence (no fail-safe for it) nor loop time.
Unconfigured (``cleanup``) is the same pause; the simulation state is kept
(the controller and the recorder number the samples by the plant's
publications: a fresh start is a new process).  ``shutdown`` stops the node.

Parameters: :data:`gear_sim.nodes.params.PLANT_PARAMETERS` (the gear pair's, the plant's
settings, the node's own); docs/ros.md.  Topics: :mod:`gear_sim.contract`.
"""
from __future__ import annotations

import array
import ctypes
import math
import os
import sys
import threading
import time
from typing import Any, Optional, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Float64MultiArray
from diagnostic_msgs.msg import DiagnosticArray

from gear_sim import contract as C
from gear_sim.ros.loopstats import AnswerMatcher, PlantLoopStats
from gear_sim.nodes.params import GEAR_FIELDS, PLANT_PARAMETERS
from gear_sim.ros.diagnostics import LoopDiagnostics
from gear_sim.ros.messages import (diagnostic_array, labelled_array, publisher_qos, qos_profile, time_msg,
                                   wait_for_acks, warm_up_messages)
from gear_sim.ros.clock import other_publishers
from gear_sim.ros.lifecycle import guard_change_state, start_up, state_label
from gear_sim.ros.parameters import StartupError, check_change, declare_parameters
from gear_sim.ros.runtime import StopFlag, run_node
from gear_sim.params import GearParams, ParameterError
from gear_sim.transport.progress import Progress, RecorderLag
from gear_sim.plant import GearPlant

PROG = "plant"
_MAX_CATCH_UP_S = 0.05  # real time: behind schedule by more than this, restart the schedule (overrun)
# real time without waiting for a controller: discovery time before the one-/clock check.  2 s was too short
# on a loaded machine (a CI run: a second plant saw no /clock publisher within 2 s and started); Fast DDS's
# shared-memory port lock alone can take 2 s during discovery (eProsima/Fast-DDS#6117)
_CLOCK_DISCOVERY_S = 4.0
#: displacements waiting for their answers; more, and the oldest are declared lost (the loop queues hold 10)
MAX_OUTSTANDING_ANSWERS = 12
_SETTLE_S = 1.0  # after discovery, before the first sample: let both directions of the loop match
#: real time with wait_for_controller: at most this many wall s for the answer to y_0 before the schedule
#: starts (a plant started soon after another left often gets no control for about 1.1 s more here; docs/ros.md)
FIRST_ANSWER_TIMEOUT_S = 5.0


def _set_timer_slack_ns(ns: int) -> None:
    """Linux: make sleeps of this thread wake up closer to their deadline (PR_SET_TIMERSLACK)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(29, ctypes.c_ulong(ns), 0, 0, 0)
    except Exception:
        pass


class PlantNode(LifecycleNode):
    """The plant node; see the module docstring."""

    def __init__(self, stop: StopFlag, context: Any) -> None:
        super().__init__("plant", context=context)
        self._stop = stop
        self.exit_status = 0
        self._specs = {s.name: s for s in PLANT_PARAMETERS}
        p = declare_parameters(self, PLANT_PARAMETERS, "plant")
        self.p = p
        try:
            gear = GearParams(**{k: p[k] for k in GEAR_FIELDS})
            self.plant = GearPlant.from_settings(gear, p)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        self._warm_up()
        self.executor_kind = p["executor"]
        self.lockstep = bool(p["lockstep"])
        self.mode = "lockstep" if self.lockstep else "real-time"
        self.stats = PlantLoopStats(rate_hz=p["rate_hz"])
        self._matcher = AnswerMatcher(max_outstanding=MAX_OUTSTANDING_ANSWERS)
        self._lock = threading.Lock()
        self._awaiting = -1
        self._v_valid = 0.0
        self._have_control = False
        self._last_valid_ns = 0
        self._pending: dict[str, Any] = {}
        self._failsafe = False
        self._failsafe_since_k = 0
        self._warned_rejected = False
        self._record = bool(p["trajectory_file"])
        self._state_row = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._state_due = False  # the state row of the last integrated sample is not published yet
        self._news_due = False  # real time: its v applied (the control received) goes out with it
        self._rows = ({c: array.array("d") for c in ("t", "y", "x1", "x2", "x3", "v",
                                                         "answered", "control_age")}
                      if self._record else None)
        self._answered = True  # the control of the sample being integrated came in time
        self._control_age = math.nan  # real time: age of the last valid control at the tick, in periods
        self._v_received = math.nan  # the value of the last control received (finite or not)
        self._applied_published = 0  # samples whose v applied was not the control received (all are sent in real time)
        self._executor: Any = None
        self._finished = False
        self._active = False  # lifecycle: the sample loop runs only while active
        self._started = False  # the first sample went out (the start-up checks are done)
        self._first_answer_wait = False  # waiting for the answer to y_0: its round trip is no loop latency
        self._paused_ns: Optional[int] = None  # when the running loop paused (deactivate)

        self._pub_y = self.create_publisher(Float64, C.DISPLACEMENT.name, publisher_qos(C.DISPLACEMENT))
        self._pub_state = self.create_publisher(Float64MultiArray, C.PLANT_STATE.name, publisher_qos(C.PLANT_STATE))
        self._pub_applied = self.create_publisher(Float64MultiArray, C.APPLIED_INPUT.name,
                                                  qos_profile(C.APPLIED_INPUT))
        # no /clock publisher at all without publish_clock: another loop's plant may then be the clock
        self._pub_clock = (self.create_publisher(ClockMsg, C.CLOCK_TOPIC.name, publisher_qos(C.CLOCK_TOPIC))
                           if p["publish_clock"] else None)
        self._pub_diag = self.create_publisher(Float64MultiArray, C.PLANT_DIAGNOSTICS.name,
                                               qos_profile(C.PLANT_DIAGNOSTICS))
        # the standard /diagnostics: one status per period, its level from the loop statistics
        self._pub_std_diag = self.create_publisher(DiagnosticArray, C.DIAGNOSTICS.name, qos_profile(C.DIAGNOSTICS))
        self._std_diag = LoopDiagnostics("plant", self.get_fully_qualified_name())
        self._sub_v = self.create_subscription(Float64, C.CONTROL.name, self._on_control, qos_profile(C.CONTROL))
        # lockstep flow control: wait while the recorder's reported progress lags too far behind
        self._recorder_lag: Optional[RecorderLag] = None
        self._published = {self.resolve_topic_name(t.name): 0 for t in (C.DISPLACEMENT, C.PLANT_STATE, C.CLOCK_TOPIC)}
        self._topic_y, self._topic_state, self._topic_clock = self._published
        self._topic_control = self.resolve_topic_name(C.CONTROL.name)
        self._warned_progress = False
        if self.lockstep and p["lockstep_recorder_lag"] > 0:
            self._recorder_lag = RecorderLag(int(p["lockstep_recorder_lag"]), float(p["lockstep_recorder_timeout"]))
            self._sub_progress = self.create_subscription(Float64MultiArray, C.RECORDER_PROGRESS.name,
                                                          self._on_progress, qos_profile(C.RECORDER_PROGRESS))
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(p["diagnostics_period"], self._publish_diagnostics, clock=self._steady)
        self._msg_y = Float64()
        self._msg_state = labelled_array(C.PLANT_STATE.label, len(C.PLANT_STATE.labels))
        self._msg_applied = labelled_array(C.APPLIED_INPUT.label, len(C.APPLIED_INPUT.labels))
        self._msg_diag = labelled_array(",".join(PlantLoopStats.LABELS), len(PlantLoopStats.LABELS))
        self._msg_clock = ClockMsg()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        guard_change_state(self)
        self.get_logger().info(
            f"plant ready: {self.mode}" + ("" if self.lockstep else f" at {p['rate_hz']:g} samples/s")
            + f", h = {p['h']:g}, omega = {gear.omega:g}, x0 = ({p['initial_u']:g}, {p['initial_du']:g}); "
            f"publishing {self.resolve_topic_name(C.DISPLACEMENT.name)}, subscribed to "
            f"{self.resolve_topic_name(C.CONTROL.name)}")

    def _warm_up(self) -> None:
        """Load/compile the numba kernels now, not in the middle of the first sample."""
        p = self.plant
        twin = GearPlant(p.params, h=p.h, substeps=p.substeps, x0=(p.x1, p.x2), actuator_limit=1.0)
        twin.measure()
        twin.disturbance()
        twin.step(0.5)
        time_msg(0.5)
        warm_up_messages()

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        gear_changes = {}
        for prm in params:
            reason = check_change(self._specs, prm.name, prm.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            if prm.name in GEAR_FIELDS:
                gear_changes[prm.name] = prm.value
        if gear_changes:
            with self._lock:
                base = {k: self._pending.get(k, getattr(self.plant.params, k)) for k in GEAR_FIELDS}
            base.update(gear_changes)
            try:
                GearParams(**base)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list) -> None:
        with self._lock:
            for prm in params:
                if prm.name in self._specs:
                    self._pending[prm.name] = prm.value

    def _apply_pending(self) -> None:
        """At a sample boundary (tick thread): bring the accepted run-time changes into force."""
        with self._lock:
            if not self._pending:
                return
            changes, self._pending = self._pending, {}
        gear = {k: changes[k] for k in GEAR_FIELDS if k in changes}
        if gear:
            self.plant.set_params(self.plant.params.with_(**gear))
        if "noise_std" in changes:
            self.plant.noise_std = float(changes["noise_std"])
        if "actuator_limit" in changes:
            self.plant.set_actuator_limit(changes["actuator_limit"])
        if "control_enable_time" in changes:
            self.plant.set_control_enable_time(changes["control_enable_time"])
        if "rate_hz" in changes:
            self.stats.rate_hz = changes["rate_hz"]
        self.p.update(changes)
        self.get_logger().info("in force from sample %d (t = %g): %s" % (
            self.plant.k, self.plant.t, ", ".join(f"{k} = {v!r}" for k, v in changes.items())))

    # ------------------------------------------------------------------ control in
    def _on_control(self, msg: Float64) -> None:
        now = time.perf_counter_ns()
        if self._state_due:  # the round trip is over: the previous sample's state can go now
            self._publish_state()
        v = msg.data
        warn = False
        with self._lock:
            st = self.stats
            st.controls_received += 1
            self._v_received = v
            m = self._matcher.received(now)
            if m is not None and not self._first_answer_wait:
                st.round_trip.add((m[1]) * 1e-3)
            if math.isfinite(v):
                self._v_valid = v
                self._have_control = True
                self._last_valid_ns = now
            else:
                st.controls_rejected += 1
                warn = not self._warned_rejected
                self._warned_rejected = True
        if warn:
            self.get_logger().warning(f"rejected a non-finite control ({v!r}); holding the last valid control "
                                      f"{self._v_valid:g} (further rejections are counted, not logged)")

    def _on_progress(self, msg: Float64MultiArray) -> None:
        label = msg.layout.dim[0].label if len(msg.layout.dim) else ""
        try:
            progress = Progress.from_array(label, msg.data)
        except ValueError as exc:
            if not self._warned_progress:
                self._warned_progress = True
                self.get_logger().warning(f"ignoring a bad message on {C.RECORDER_PROGRESS.name}: {exc} "
                                          "(further ones are ignored silently)")
            return
        self._recorder_lag.update(progress, time.monotonic())

    def _wait_for_recorder(self) -> None:
        """Lockstep: before the next sample, wait while the recorder lags more than lockstep_recorder_lag."""
        lag = self._recorder_lag
        published = self._published
        with self._lock:
            published[self._topic_control] = self.stats.controls_received
        if not lag.must_wait(published, time.monotonic()):
            return
        spin_once = self._executor.spin_once
        while not self._stop.is_set() and lag.must_wait(published, time.monotonic()):
            spin_once(timeout_sec=0.01)
            with self._lock:
                published[self._topic_control] = self.stats.controls_received
        if lag.gave_up:
            self.get_logger().warning(
                f"the recorder reported no progress on {C.RECORDER_PROGRESS.name} for "
                f"lockstep_recorder_timeout = {lag.timeout_s:g} s while the loop was "
                f"{lag.ahead(published)} messages ahead; no longer waiting for it (the recording may miss messages)")

    # ------------------------------------------------------------------ lifecycle (docs/ros.md, "Managed nodes")
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().info(f"configured (inactive): the simulation stands at t = {self.plant.t:.10g} until "
                               f"activated")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self.get_logger().info(f"active: the simulation runs from t = {self.plant.t:.10g}")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self.get_logger().info("inactive: the simulation pauses at the next sample boundary (nothing is published "
                               "but the diagnostics; activate resumes it where it stopped)")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().info(f"unconfigured: the simulation stands at t = {self.plant.t:.10g} (its state is kept: "
                               f"the controller and the recorder number the samples; a fresh start is a new process)")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._stop.set("lifecycle shutdown")
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ the loop
    def start(self, executor: Any) -> None:
        self._executor = executor
        start_up(self, self.p["autostart"])

    def _spin_for(self, seconds: float) -> None:
        """Process callbacks for about this long (or until stopped)."""
        end = time.monotonic() + seconds
        while not self._stop.is_set():
            left = end - time.monotonic()
            if left <= 0:
                return
            self._executor.spin_once(timeout_sec=min(left, 0.05))

    def _connected(self) -> bool:
        if not (self._pub_y.get_subscription_count() >= self.p["wait_for_subscriptions"]
                and self._pub_state.get_subscription_count() >= self.p["wait_for_state_subscriptions"]
                and self._sub_v.get_publisher_count() > 0):
            return False
        if self.p["wait_for_recorder"]:
            # the graph: subscriptions of the controller's topics (this plant's own one to gear/control
            # does not count), so that a recorder has subscribed to them before the first sample
            own = 1
            return (self.count_subscribers(self.resolve_topic_name(C.CONTROL.name)) > own
                    and self.count_subscribers(self.resolve_topic_name(C.OBSERVER_STATE.name)) > 0)
        return True

    def _wait_for_controller(self) -> bool:
        t0 = time.monotonic()
        next_note = t0 + 5.0
        limit = self.p["startup_timeout"]
        self.get_logger().info(f"waiting for a controller on {self.resolve_topic_name(C.CONTROL.name)}")
        while not self._stop.is_set():
            if self._connected():
                self._spin_for(_SETTLE_S)
                if self._connected():
                    self.get_logger().info(f"controller connected after {time.monotonic() - t0:.2f} s")
                    return True
            now = time.monotonic()
            if limit > 0 and now - t0 > limit:
                self.get_logger().error(f"no controller connected within startup_timeout = {limit:g} s")
                self.exit_status = 1
                self._stop.set("startup_timeout")
                return False
            if now >= next_note:
                self.get_logger().info(
                    f"still waiting for a controller ({now - t0:.0f} s): {self._sub_v.get_publisher_count()} "
                    f"publisher(s) of gear/control; matched subscriptions of gear/displacement "
                    f"{self._pub_y.get_subscription_count()} of {self.p['wait_for_subscriptions']}, of "
                    f"gear/plant_state {self._pub_state.get_subscription_count()} of "
                    f"{self.p['wait_for_state_subscriptions']}")
                next_note = now + 5.0
            self._spin_for(0.02)
        return False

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

    def _emit_measurement(self) -> None:
        """Measure y_k and publish it (after /clock = t_k); the sample is then outstanding."""
        plant = self.plant
        y = plant.measure()
        self._y = y
        self._msg_y.data = y
        with self._lock:
            self._awaiting = plant.k
            self._matcher.sent(plant.k, time.perf_counter_ns())
        self._pub_y.publish(self._msg_y)
        self._published[self._topic_y] += 1
        if self.p["publish_clock"]:
            self._msg_clock.clock = time_msg(plant.t)
            self._pub_clock.publish(self._msg_clock)
            self._published[self._topic_clock] += 1

    def _publish_state(self) -> None:
        """gear/plant_state for the sample last integrated (due since y_{k+1} went out; see the module)."""
        self._state_due = False
        if self._news_due:
            self._news_due = False
            self._publish_applied(self._state_row[0], self._state_row[4])
        self._msg_state.data = array.array("d", self._state_row)
        self._pub_state.publish(self._msg_state)
        self._published[self._topic_state] += 1

    def _publish_applied(self, t: float, v: float) -> None:
        """gear/plant/applied_input = [t, v applied over [t, t + h)]."""
        self._msg_applied.data = array.array("d", (t, v))
        self._pub_applied.publish(self._msg_applied)

    def _finish_sample(self, v: float) -> None:
        """Apply v over [t_k, t_k + h) (the plant's interlock and clamp, integration); keep the truth row of sample k."""
        plant = self.plant
        st = self.stats
        t, x1, x2, x3 = plant.t, plant.x1, plant.x2, plant.disturbance()
        y = self._y
        plant.step(v)
        v = plant.v_applied
        other = not self._answered or v != self._v_received
        if other:
            # tell an observer that integrates the applied input what it was, before y_{k+1}: it is not
            # the control that answered y_k (clamped, interlocked, held, timed out)
            self._publish_applied(t, v)
            self._applied_published += 1
        elif not self.lockstep:
            # real time: the others too, with the state row (outside the round trip), as "the control
            # that answered y_k" is the matcher's guess by order: after a lost answer or a realignment it
            # can take the answer to y_{k-1} for y_k's, and the observer, told nothing, would integrate
            # a control that was not applied
            self._news_due = True
        st.samples += 1
        st.sim_time = plant.t
        st.controls_clamped = plant.clamped_count
        st.interlock_samples = plant.interlocked_count
        self._state_row = (t, x1, x2, x3, v)
        if self._rows is not None:
            r = self._rows
            r["t"].append(t)
            r["y"].append(y)
            r["x1"].append(x1)
            r["x2"].append(x2)
            r["x3"].append(x3)
            r["v"].append(v)
            r["answered"].append(1.0 if self._answered else 0.0)
            r["control_age"].append(self._control_age)

    def _enter_failsafe(self, why: str) -> None:
        if not self._failsafe:
            self._failsafe = True
            self._failsafe_since_k = self.plant.k
            self.stats.failsafe_events += 1
            self.get_logger().warning(f"{why}: applying zero control (fail-safe) from t = {self.plant.t:g}; "
                                      f"the plant keeps running and resumes closed loop when control returns")

    def _leave_failsafe(self) -> None:
        if self._failsafe:
            self._failsafe = False
            n = self.plant.k - self._failsafe_since_k
            self.get_logger().info(f"control is back at t = {self.plant.t:g} after {n} fail-safe sample(s): "
                                   f"closed loop resumed")

    def _decide_realtime(self, now: int, k: int, period_ns: int) -> float:
        st = self.stats
        with self._lock:
            self._matcher.late_ns = period_ns
            answered = self._matcher.answered(k)
            v, have, last = self._v_valid, self._have_control, self._last_valid_ns
            st.lost_answers, st.surplus_answers = self._matcher.lost, self._matcher.surplus
        self._answered = answered
        if not answered:
            st.deadline_misses += 1
        silent_ns = now - (last if have else self._t_start_ns)
        self._control_age = silent_ns / period_ns if have else math.nan
        if silent_ns > self.p["control_timeout"] * 1e9:
            self._enter_failsafe(f"no valid control for {silent_ns * 1e-9:.3g} s "
                                 f"(control_timeout = {self.p['control_timeout']:g} s)")
            st.failsafe_samples += 1
            return 0.0
        if self._failsafe:
            self._leave_failsafe()
        if not have:
            return 0.0
        over = silent_ns / period_ns - self.p["hold_samples"]
        if over > 0.0:  # stale: decay instead of holding (bench/bench_gaps.py)
            st.decayed_samples += 1
            return v * math.exp(-over / self.p["decay_samples"])
        return v

    def _decide_lockstep(self, k: int) -> float:
        st = self.stats
        wait_s = (1.0 / self.p["rate_hz"]) if self._failsafe else self.p["lockstep_timeout"]
        answered = self._spin_until_answered(k, wait_s)
        if self._stop.is_set():
            return 0.0
        with self._lock:
            v, have = self._v_valid, self._have_control
            if not answered:
                self._matcher.resync()
            st.lost_answers, st.surplus_answers = self._matcher.lost, self._matcher.surplus
        self._answered = answered
        if not answered:
            st.deadline_misses += 1
            st.failsafe_samples += 1
            self._enter_failsafe(f"no control for sample {k} within "
                                 + (f"lockstep_timeout = {self.p['lockstep_timeout']:g} s" if not self._failsafe
                                    else "one period"))
            return 0.0
        if self._failsafe:
            self._leave_failsafe()
        return v if have else 0.0

    def _spin_until_answered(self, k: int, wait_s: float, *, while_active: bool = False) -> bool:
        """Process callbacks until the answer to sample k is in (True), or the node is stopped, or wait_s
        wall s have passed (False); with ``while_active``, also stop waiting when it is deactivated."""
        end = time.monotonic() + wait_s
        spin_once = self._executor.spin_once
        matcher = self._matcher
        while True:
            if matcher.answered(k):
                return True
            if self._stop.is_set() or (while_active and not self._active):
                return False
            left = end - time.monotonic()
            if left <= 0:
                return False
            spin_once(timeout_sec=min(left, 0.05))

    def run(self) -> None:
        """The sample loop; runs in the main thread and spins the node's executor while it waits."""
        try:
            _set_timer_slack_ns(1)
            prio = self.p["realtime_priority"]
            if prio > 0:
                try:
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
                except (OSError, AttributeError) as exc:
                    self.get_logger().warning(f"realtime_priority = {prio}: cannot set SCHED_FIFO ({exc}); "
                                              f"running with normal scheduling")
            while not self._stop.is_set():
                if not self._active:  # lifecycle unconfigured or inactive: the simulation stands still
                    self._spin_for(0.02)
                    continue
                if not self._started:
                    if self.lockstep or self.p["wait_for_controller"]:
                        if not self._wait_for_controller():
                            return
                    elif self.p["publish_clock"]:
                        self._spin_for(_CLOCK_DISCOVERY_S)  # see another /clock publisher before the check
                    if self.p["publish_clock"] and not self._clock_is_free():
                        return
                self._loop()  # until stopped, finished or deactivated
        except Exception as exc:  # the node reports and stops instead of dying silently
            self.get_logger().error(f"plant loop failed: {type(exc).__name__}: {exc}")
            self.exit_status = 1
            self._stop.set("error")

    def _loop(self) -> None:
        """Run samples until stopped, finished (max_samples) or deactivated; a second call resumes a pause."""
        st = self.stats
        max_samples = self.p["max_samples"]
        busy_ns = self.p["busy_wait_us"] * 1000
        period = int(round(1e9 / self.p["rate_hz"]))
        if not self._started:
            self._started = True
            self._t_start_ns = time.perf_counter_ns()
            self._emit_measurement()
            if not self.lockstep and self.p["wait_for_controller"]:
                self._await_first_answer()
                self._t_start_ns = time.perf_counter_ns()  # the schedule starts with the loop closed
            st.tick(self._t_start_ns, None if self.lockstep else 0)
            deadline = self._t_start_ns + period
        else:
            deadline = self._resume(period)
        stop = self._stop
        spin_once = self._executor.spin_once
        perf_ns = time.perf_counter_ns
        while not stop.is_set():
            if not self._active:  # deactivated: pause here, y_k out, v_k not yet applied
                self._paused_ns = perf_ns()
                self.get_logger().info(f"paused at t = {self.plant.t:.10g} (sample {self.plant.k})")
                return
            k = self.plant.k
            if self.lockstep:
                v = self._decide_lockstep(k)
                if stop.is_set():
                    break
                st.tick(time.perf_counter_ns(), None)
            else:
                now = perf_ns()
                while deadline - now > busy_ns:
                    spin_once(timeout_sec=min((deadline - now - busy_ns) * 1e-9, 0.05))
                    if stop.is_set():
                        return
                    now = perf_ns()
                while now < deadline:  # the last stretch: poll for callbacks, no sleeping
                    spin_once(timeout_sec=0.0)
                    now = perf_ns()
                late = now - deadline
                st.tick(now, late)
                v = self._decide_realtime(now, k, period)
            t_work = time.perf_counter_ns()
            if self._state_due:  # no control came for y_k: its predecessor's state goes out now
                self._publish_state()
            self._finish_sample(v)
            if max_samples and st.samples >= max_samples:
                self._publish_state()
                # the run is over: say so at once (gear-sim session then stops the controller, before
                # the silence that follows looks like a lost plant to its watchdog), then give the
                # subscribers time to acknowledge (wait_for_all_acked often takes its full timeout)
                with self._lock:
                    st.lost_answers, st.surplus_answers = self._matcher.lost, self._matcher.surplus
                self._publish_diagnostics()
                self._wait_acked()
                stop.set(f"finished max_samples = {max_samples}")
                return
            self._apply_pending()
            self._emit_measurement()
            self._state_due = True
            st.work.add((time.perf_counter_ns() - t_work) * 1e-3)
            if self.lockstep and self.p["lockstep_max_rate_hz"] > 0:
                # pace: sample k+1 not before t_start + (k+1)/max_rate
                target = self._t_start_ns + int(self.plant.k * 1e9 / self.p["lockstep_max_rate_hz"])
                now = perf_ns()
                while target > now and not stop.is_set():
                    spin_once(timeout_sec=min((target - now) * 1e-9, 0.05))
                    now = perf_ns()
            if self._recorder_lag is not None and not self._recorder_lag.gave_up:
                self._wait_for_recorder()
            if not self.lockstep:
                new_period = int(round(1e9 / self.p["rate_hz"]))
                if new_period != period:
                    period = new_period
                deadline += period
                # a late tick is caught up by running the next ones at once; only when the loop is
                # far behind (a stall) does the schedule restart, so that it does not race through
                # hundreds of samples
                if time.perf_counter_ns() - deadline > max(_MAX_CATCH_UP_S * 1e9, 3 * period):
                    st.overruns += 1
                    deadline = time.perf_counter_ns() + period

    def _await_first_answer(self) -> None:
        """Real time, ``wait_for_controller``: y_0 is out; spin until its answer is in (at most
        :data:`FIRST_ANSWER_TIMEOUT_S`), so that the fixed-rate schedule starts with the loop closed.

        Matched both ways is not yet delivered: a plant started a second or so after another one left
        often gets no control for about 1.1 s more here (Fast DDS, with the default transports and with
        UDP alone, when its participant takes the ID and ports of the one that left; docs/ros.md), which
        would be fail-safe samples from sample 0.  The simulation does not move meanwhile.
        """
        t0 = time.monotonic()
        self._first_answer_wait = True
        try:
            answered = self._spin_until_answered(self.plant.k, FIRST_ANSWER_TIMEOUT_S, while_active=True)
        finally:
            self._first_answer_wait = False
        waited = time.monotonic() - t0
        if answered:
            if waited > 0.1:
                self.get_logger().info(f"the first answer took {waited:.2f} s (the controller's control was not "
                                       f"yet delivered here); the schedule starts now")
        elif not self._stop.is_set() and self._active:
            self.get_logger().warning(
                f"no answer to the first measurement within {FIRST_ANSWER_TIMEOUT_S:g} s although the "
                f"controller is connected: starting anyway (fail-safe until control arrives)")

    def _resume(self, period_ns: int) -> int:
        """After a pause: the pause counts as neither silence of the controller nor loop time; the next deadline.

        The measurement y_k went out before the pause and the plant did not move since, so a control
        answering it is still the right one (real time holds it as if no time had passed).
        """
        now = time.perf_counter_ns()
        paused = now - (self._paused_ns if self._paused_ns is not None else now)
        self._paused_ns = None
        self._t_start_ns += paused
        with self._lock:
            if self._have_control:
                self._last_valid_ns += paused
        if self.stats.first_tick_ns is not None:
            self.stats.first_tick_ns += paused  # the achieved rate is the rate while running
        self.get_logger().info(f"resumed at t = {self.plant.t:.10g} after a pause of {paused * 1e-9:.3g} s")
        return now + period_ns

    def _wait_acked(self, timeout_s: float = 1.0) -> None:
        """Before a planned exit: give reliable subscribers (a recorder) time to acknowledge the last samples."""
        wait_for_acks((self._pub_y, self._pub_state, self._pub_applied, self._pub_clock), timeout_s)

    # ------------------------------------------------------------------ diagnostics, end
    def _publish_diagnostics(self) -> None:
        fields = self.stats.fields()
        self._msg_diag.data = array.array("d", fields.values())
        try:
            self._pub_diag.publish(self._msg_diag)
            self._pub_std_diag.publish(diagnostic_array([self._std_diag.update(fields, state_label(self))],
                                                        self.get_clock().now().to_msg()))
        except Exception:
            pass

    def finish(self, reason: str) -> None:
        if self._finished:
            return
        self._finished = True
        self._stop.set(reason)
        with self._lock:
            self.stats.lost_answers, self.stats.surplus_answers = self._matcher.lost, self._matcher.surplus
        if self.context.ok():
            if self._state_due:  # stopped between samples: the last integrated sample's state too
                try:
                    self._publish_state()
                except Exception:
                    pass
            self._publish_diagnostics()
        report = self.stats.report(self.mode)
        report += (f"\n  applied input other than the control received: {self._applied_published} sample(s), "
                   f"sent on {self.resolve_topic_name(C.APPLIED_INPUT.name)}"
                   + ("" if self.lockstep else " (with the v applied at every other sample)"))
        print(f"plant: stopped ({reason}); final statistics:\n{report}", flush=True)
        if self._rows is not None:
            self._write_trajectory()

    def _write_trajectory(self) -> None:
        import numpy as np

        path = self.p["trajectory_file"]
        try:
            np.savez(path, **{c: np.frombuffer(a, dtype=np.float64) if len(a) else np.zeros(0)
                              for c, a in self._rows.items()})
            print(f"plant: wrote {len(self._rows['t'])} samples to {path}", flush=True)
        except OSError as exc:
            print(f"plant: error: cannot write trajectory_file {path!r}: {exc}", file=sys.stderr, flush=True)
            self.exit_status = 1


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-plant`` and ``ros2 run gear_sim plant``; returns the exit status."""
    sys.setswitchinterval(1e-4)  # the tick thread gets the GIL back quickly from the executor thread
    return run_node(PROG, lambda args, stop, context: PlantNode(stop, context), argv)


if __name__ == "__main__":
    sys.exit(main())
