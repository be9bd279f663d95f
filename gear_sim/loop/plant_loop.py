"""The plant's sample loop (no ROS): measure, wait for or decide the control, integrate, publish.

Per sample k (docs/model.md; the same calls in the same order as :func:`gear_adrc.closed_loop.simulate`,
so lockstep is bit-identical to it):

1. ``y_k = plant.measure()``; :meth:`PlantPorts.measurement` (y_k, then the clock t_k);
2. the control v_k answering y_k: lockstep waits for it (:func:`~gear_sim.loop.answers.spin_until`, at most
   ``lockstep_timeout``); real time takes what has arrived by the next deadline
   (:class:`~gear_sim.loop.schedule.DeadlineSchedule`), the policy deciding the rest
   (:class:`~gear_sim.loop.policy.ControlPolicy`);
3. ``plant.step(v_k)`` (in real time integrated ahead, when the answer to y_k arrives:
   :meth:`GearPlant.prepare <gear_sim.plant.GearPlant.prepare>`; the tick takes that result if it
   applies the same v); then y_{k+1} goes out, and the state row [t_k, x1, x2, x3, v applied] as soon as
   the control answering y_{k+1} has arrived (or before sample k+1 is integrated): outside the round
   trip.  The applied input [t_k, v applied] goes out before y_{k+1} where it is not the control that
   answered y_k (clamped, interlocked, held, timed out); in real time also for every other sample, as the
   match by order is a guess there and a wrong guess must not hide a held control.  Those confirmations
   go out in blocks of :data:`CONFIRM_ROWS` rows, with the state row that completes a block, or with the
   next row that is news (one message: ``[t_a, v_a, t_b, v_b, ...]``), and whatever is left when the
   loop pauses or ends: one message and one wake of the controller per block instead of per sample.

The ports (publishers, the executor's ``spin_once``) are plain callables, so the whole loop runs in a
test against a controller that answers inside ``spin_once`` (test/test_sim_loop_plant_loop.py).
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable, Mapping, Optional, Protocol

from gear_sim.contract import state_row_due
from gear_sim.loop.answers import MAX_OUTSTANDING_ANSWERS, AnswerMatcher, spin_until
from gear_sim.loop.policy import ControlPolicy, Log
from gear_sim.loop.schedule import DeadlineSchedule
from gear_sim.loop.startup import FIRST_ANSWER_TIMEOUT_S
from gear_sim.loop.stats import PlantLoopStats, stats_json_line
from gear_sim.loop.trajectory import Trajectory
from gear_sim.plant import GearPlant

#: real time: the confirmations of the v applied (rows that are no news) sent per message; a wrong guess
#: of which control answered which sample then reaches the controller at most this many samples late,
#: well inside its replay window (the 64 samples of gear_adrc.controller.HISTORY)
CONFIRM_ROWS = 8


class PlantPorts(Protocol):
    """What the loop sends and how it waits (the node: its publishers and its executor)."""

    def measurement(self, y: float, t: float) -> None:
        """Publish y_k, then the clock t_k."""

    def state(self, row: tuple[float, float, float, float, float]) -> None:
        """Publish the state row [t_k, x1, x2, x3, v applied over [t_k, t_k + h)]."""

    def applied(self, rows: tuple[float, ...]) -> None:
        """Publish applied-input rows ``(t_a, v_a, t_b, v_b, ...)``: the v applied over [t_a, t_a + h), ..."""

    def spin_once(self, timeout_sec: float) -> None:
        """Process at most one callback (e.g. a control: :meth:`PlantLoop.on_control`), waiting at most that long."""


class PlantLoop:
    """The sample loop of one plant; see the module docstring.

    Parameters
    ----------
    plant : the simulated gear pair.
    settings : the plant's parameters, read when used (``rate_hz``, ``busy_wait_us``, ``max_samples``,
        ``lockstep_max_rate_hz``, ``wait_for_controller`` and the policy's); ``state_publish_every`` (default 1)
        once: the state rows of the samples k = round(t_k / h) with k % N == 0 go to ``ports.state``, the
        others are only kept (:func:`gear_sim.contract.state_row_due`).
    stats : the loop statistics it keeps.
    ports : publishers and ``spin_once``.
    log : info / warning messages.
    lockstep : wait for every answer (True) or run against deadlines.
    stopped, active : the node's stop flag and lifecycle state (callables).
    boundary : called at each sample boundary before y_{k+1} (run-time parameter changes).
    flow_wait : called after each sample (lockstep flow control), or None.
    trajectory : where every sample's truth goes, or None.
    """

    def __init__(self, plant: GearPlant, settings: Mapping[str, Any], stats: PlantLoopStats, ports: PlantPorts,
                 log: Log, *, lockstep: bool, stopped: Callable[[], bool], active: Callable[[], bool] = lambda: True,
                 boundary: Callable[[], None] = lambda: None, flow_wait: Optional[Callable[[], None]] = None,
                 trajectory: Optional[Trajectory] = None) -> None:
        self.plant, self.p, self.stats, self.ports, self.log = plant, settings, stats, ports, log
        self.lockstep = lockstep
        self.stopped, self.active, self.boundary, self.flow_wait = stopped, active, boundary, flow_wait
        self.trajectory = trajectory
        self.matcher = AnswerMatcher(max_outstanding=MAX_OUTSTANDING_ANSWERS)
        self.policy = ControlPolicy(settings, stats, log)
        self.lock = threading.Lock()  # the matcher and the policy, between callbacks and the loop
        self.started = False
        self.applied_published = 0  # samples whose v applied was not the control received
        self.t_start_ns = 0
        self._first_answer_wait = False  # waiting for the answer to y_0: its round trip is no loop latency
        self._paused_ns: Optional[int] = None
        self._state_row = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.state_every = int(settings.get("state_publish_every", 1))
        self._state_row_due = True  # the kept row's sample is one whose state is published
        self.state_due = False  # the state row of the last integrated sample is not published yet
        self._news_due = False  # real time: its v applied is a confirmation to send
        self._confirm: list[float] = []  # real time: confirmations not sent yet, t_a, v_a, t_b, v_b, ...
        self._y = 0.0

    def warm_up(self) -> None:
        """Run the measurement and the step once now (on a twin of the plant), not in the middle of the first sample."""
        p = self.plant
        twin = GearPlant(p.params, h=p.h, substeps=p.substeps, x0=(p.x1, p.x2), actuator_limit=1.0,
                         compiled=p.compiled)
        twin.measure()
        twin.disturbance()
        twin.step(0.5)

    # ------------------------------------------------------------------ callbacks
    def on_control(self, v: float) -> None:
        """A control arrived (the executor's callback)."""
        now = time.perf_counter_ns()
        if self.state_due:  # the round trip is over: the previous sample's state can go now
            self.publish_state()
        with self.lock:
            m = self.matcher.received(now)
            if m is not None and not self._first_answer_wait:
                self.stats.round_trip.add(m[1] * 1e-3)
            valid = self.policy.received(v, now)
        if valid and not self.lockstep and m is not None and m[0] == self.plant.k:
            # the answer to the outstanding y_k: integrate now, before the tick, which then sends y_{k+1}
            # at once (the tick still decides what is applied; another v is integrated then)
            self.plant.prepare(v)

    def take_answer_counts(self) -> None:
        """The matcher's lost and surplus answers into the statistics (before they are reported)."""
        with self.lock:
            self.stats.lost_answers, self.stats.surplus_answers = self.matcher.lost, self.matcher.surplus

    def final_statistics(self, prog: str, reason: str, applied_topic: str) -> str:
        """What the node prints at its end: the statistics as text (with the applied input sent on
        ``applied_topic``), then as one JSON line (:func:`~gear_sim.loop.stats.stats_json_line`)."""
        mode = "lockstep" if self.lockstep else "real-time"
        report = self.stats.report(mode) + (
            f"\n  applied input other than the control received: {self.applied_published} sample(s), sent on "
            f"{applied_topic}"
            + ("" if self.lockstep else f" (and the v applied at every other sample, {CONFIRM_ROWS} a message)"))
        return (f"{prog}: stopped ({reason}); final statistics:\n{report}\n"
                + stats_json_line(prog, self.stats.fields(), reason=reason, mode=mode,
                                  applied_news=self.applied_published))

    # ------------------------------------------------------------------ the loop
    def run(self) -> bool:
        """Run samples until stopped, deactivated (a second call resumes the pause) or ``max_samples`` are
        integrated: True then (the run is over), else False."""
        st, p, plant, matcher, policy, ports = self.stats, self.p, self.plant, self.matcher, self.policy, self.ports
        stopped, spin_once, perf_ns, lock = self.stopped, ports.spin_once, time.perf_counter_ns, self.lock
        schedule = DeadlineSchedule(p["rate_hz"], p["busy_wait_us"] * 1000)
        if not self.started:
            self.started = True
            self.t_start_ns = perf_ns()
            self._emit_measurement()
            if not self.lockstep and p["wait_for_controller"]:
                self._await_first_answer()
                self.t_start_ns = perf_ns()  # the schedule starts with the loop closed
            st.tick(self.t_start_ns, None if self.lockstep else 0)
            schedule.start(self.t_start_ns)
        else:
            schedule.start(self._resume())
        while not stopped():
            if not self.active():  # deactivated: pause here, y_k out, v_k not yet applied
                self.send_confirmations()
                self._paused_ns = perf_ns()
                self.log.info(f"paused at t = {plant.t:.10g} (sample {plant.k})")
                return False
            k = plant.k
            if self.lockstep:
                answered = spin_until(lambda: matcher.answered(k), policy.lockstep_wait_s(), spin_once, stopped)
                if stopped():
                    break
                with lock:
                    if not answered:
                        matcher.resync()
                    v = policy.lockstep(answered, k, plant.t)
                st.tick(perf_ns(), None)
            else:
                now = schedule.wait(spin_once, stopped)
                if now is None:
                    return False
                st.tick(now, now - schedule.deadline)
                with lock:
                    matcher.late_ns = schedule.period_ns
                    v = policy.realtime(matcher.answered(k), now, self.t_start_ns, schedule.period_ns, k, plant.t)
            t_work = perf_ns()
            if self.state_due:  # no control came for y_k: its predecessor's state goes out now
                self.publish_state()
            self._finish_sample(v)
            if p["max_samples"] and st.samples >= p["max_samples"]:
                self.publish_state()
                self.send_confirmations()
                self.take_answer_counts()
                return True
            self.boundary()
            self._emit_measurement()
            self.state_due = True
            st.work.add((perf_ns() - t_work) * 1e-3)
            if self.lockstep and p["lockstep_max_rate_hz"] > 0:  # pace: sample k+1 not before t_start + (k+1)/max_rate
                target = self.t_start_ns + int(plant.k * 1e9 / p["lockstep_max_rate_hz"])
                while target > (now := perf_ns()) and not stopped():
                    spin_once(timeout_sec=min((target - now) * 1e-9, 0.05))
            if self.flow_wait is not None:
                self.flow_wait()
            if not self.lockstep and schedule.advance(p["rate_hz"]):
                st.overruns += 1
        return False

    def _await_first_answer(self) -> None:
        """Real time, ``wait_for_controller``: y_0 is out; wait for its answer (at most FIRST_ANSWER_TIMEOUT_S).

        Matched both ways is not yet delivered (docs/ros.md): without this the schedule could start with
        fail-safe samples.  The simulation does not move meanwhile.
        """
        t0, k = time.monotonic(), self.plant.k
        self._first_answer_wait = True
        try:
            answered = spin_until(lambda: self.matcher.answered(k), FIRST_ANSWER_TIMEOUT_S, self.ports.spin_once,
                                  lambda: self.stopped() or not self.active())
        finally:
            self._first_answer_wait = False
        waited = time.monotonic() - t0
        if answered and waited > 0.1:
            self.log.info(f"the first answer took {waited:.2f} s (the controller's control was not yet delivered "
                          f"here); the schedule starts now")
        elif not answered and not self.stopped() and self.active():
            self.log.warning(f"no answer to the first measurement within {FIRST_ANSWER_TIMEOUT_S:g} s although the "
                             f"controller is connected: starting anyway (fail-safe until control arrives)")

    def _resume(self) -> int:
        """After a pause, which counts as neither silence of the controller nor loop time; returns now (ns).

        y_k went out before the pause and the plant did not move since, so a control answering it is
        still the right one."""
        now = time.perf_counter_ns()
        paused = now - (self._paused_ns if self._paused_ns is not None else now)
        self._paused_ns = None
        self.t_start_ns += paused
        with self.lock:
            self.policy.paused(paused)
        if self.stats.first_tick_ns is not None:
            self.stats.first_tick_ns += paused  # the achieved rate is the rate while running
        self.log.info(f"resumed at t = {self.plant.t:.10g} after a pause of {paused * 1e-9:.3g} s")
        return now

    # ------------------------------------------------------------------ one sample
    def _emit_measurement(self) -> None:
        """Measure y_k and send it (then the clock t_k); the sample is then outstanding."""
        plant = self.plant
        self._y = y = plant.measure()
        with self.lock:
            self.matcher.sent(plant.k, time.perf_counter_ns())
        self.ports.measurement(y, plant.t)

    def publish_state(self) -> None:
        """The state row of the sample last integrated (and, real time, the block of confirmations it completes)."""
        self.state_due = False
        if self._news_due:
            self._news_due = False
            confirm = self._confirm
            confirm += (self._state_row[0], self._state_row[4])
            if len(confirm) >= 2 * CONFIRM_ROWS:
                self.send_confirmations()
        if self._state_row_due:
            self.ports.state(self._state_row)

    def send_confirmations(self) -> None:
        """Send the confirmations not sent yet (at a pause, at the end, with a row of news)."""
        if self._confirm:
            rows, self._confirm = tuple(self._confirm), []
            self.ports.applied(rows)

    def _finish_sample(self, v: float) -> None:
        """Apply v over [t_k, t_k + h) (the plant's interlock and clamp, integration); keep sample k's truth row."""
        plant, st, policy = self.plant, self.stats, self.policy
        t, x1, x2, x3 = plant.t, plant.x1, plant.x2, plant.disturbance()
        plant.step(v)
        v = plant.v_applied
        if not policy.answered or v != policy.v_received:
            # not the control that answered y_k: the observer hears it before y_{k+1}, with the
            # confirmations waiting (one message)
            self._confirm += (t, v)
            self.send_confirmations()
            self.applied_published += 1
        elif not self.lockstep:
            self._news_due = True  # real time: with the state row, as the match by order is a guess
        st.samples += 1
        st.sim_time = plant.t
        st.controls_clamped = plant.clamped_count
        st.interlock_samples = plant.interlocked_count
        self._state_row = (t, x1, x2, x3, v)
        if self.state_every != 1:
            self._state_row_due = state_row_due(round(t / plant.h), self.state_every)
        if self.trajectory is not None:
            self.trajectory.add(t, self._y, x1, x2, x3, v, policy.answered, policy.control_age)
