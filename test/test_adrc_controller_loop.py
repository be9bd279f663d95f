"""gear_adrc.controller_loop and gear_sim.loop.plant_loop without DDS: the nodes' logic, wired by hand.

The plant's loop and the controller's loop are connected through plain ports (the "executor" delivers
each measurement to the controller inside ``spin_once``), so the lockstep protocol is checked against
:func:`gear_adrc.closed_loop.simulate` bit for bit, and the controller's sample index (gaps, restarts,
pauses), news and faults one measurement at a time.
"""
from __future__ import annotations

import json
import logging
from collections import deque

import numpy as np
import pytest

from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_adrc.controller import Controller
from gear_adrc.controller_loop import ControllerLoop
from gear_sim.loop.plant_loop import PlantLoop
from gear_sim.loop.trajectory import Trajectory
from gear_sim.nodes.params import PLANT_PARAMETERS
from gear_sim.params import GearParams
from gear_sim.plant import GearPlant
from gear_sim.loop.stats import ControllerLoopStats, PlantLoopStats

LOG = logging.getLogger("test.loops")
CTL_SETTINGS = {"max_prediction_samples": 5, "max_abs_measurement": 1000.0, "measurement_timeout": 0.5,
                "sync_time_to_clock": False}


def controller_loop(config: ControllerConfig = ControllerConfig(), **settings) -> ControllerLoop:
    loop = ControllerLoop(config, {**CTL_SETTINGS, **settings}, ControllerLoopStats(), LOG)
    loop.configure()
    loop.ctl.engaged = True  # active
    return loop


class Wire:
    """The plant's ports, with the controller on the other side: sequence numbers from 1, news delivered
    (and kept, one tuple of rows per message, in ``messages``)."""

    def __init__(self, ctl: ControllerLoop) -> None:
        self.ctl, self.plant_loop = ctl, None
        self.queue: deque = deque()
        self.seq = 0
        self.states: list = []
        self.messages: list = []

    def measurement(self, y: float, t: float) -> None:
        self.seq += 1
        self.queue.append((y, self.seq))

    def state(self, row) -> None:
        self.states.append(row)

    def applied(self, rows) -> None:
        self.messages.append(rows)
        self.ctl.news_rows(rows)

    def spin_once(self, timeout_sec: float) -> None:
        if self.queue:
            y, seq = self.queue.popleft()
            v = self.ctl.measure(y, seq)
            self.plant_loop.on_control(0.0 if v is None else v)


def test_lockstep_of_the_two_loops_is_bit_identical_to_the_offline_closed_loop():
    n, on = 3000, 10.0
    settings = {s.name: s.default for s in PLANT_PARAMETERS}
    settings.update(lockstep=True, omega=1.6, max_samples=n, noise_std=0.002, noise_seed=11)
    plant = GearPlant.from_settings(GearParams(omega=1.6), settings)
    ctl = controller_loop(ControllerConfig(enable_time=on))
    wire = Wire(ctl)
    stats = PlantLoopStats(rate_hz=settings["rate_hz"])
    wire.plant_loop = loop = PlantLoop(plant, settings, stats, wire, LOG, lockstep=True, stopped=lambda: False,
                                       trajectory=Trajectory())
    assert loop.run() is True  # max_samples reached
    ref = simulate(GearParams(omega=1.6), ControllerConfig(enable_time=on), n, noise_std=0.002, noise_seed=11)
    got = {c: np.frombuffer(a) for c, a in loop.trajectory._cols.items()}
    for c in ("t", "y", "x1", "x2", "x3", "v"):
        assert np.array_equal(got[c], getattr(ref, c)[:n]), c
    assert got["answered"].all() and np.isnan(got["control_age"]).all()
    assert stats.samples == n and stats.deadline_misses == 0 and stats.controls_received == n
    assert stats.lost_answers == 0 and stats.surplus_answers == 0 and stats.failsafe_samples == 0
    assert [r[0] for r in wire.states] == list(got["t"])  # one state row per sample, the last one too
    assert ctl.stats.samples == n and ctl.stats.measurements_lost == 0 and ctl.ctl.input_corrections == 0
    # the interlock (before control_enable_time) and the clamp are told as news; lockstep applies what was sent
    assert loop.applied_published == 0
    text = loop.final_statistics("plant", "done", "/gear/plant/applied_input")
    assert text.startswith("plant: stopped (done); final statistics:\n")
    assert "0 sample(s), sent on /gear/plant/applied_input\n" in text  # lockstep: no note of every other sample
    row = json.loads(text.rsplit("plant: final statistics (JSON): ", 1)[1])
    assert row["samples"] == n and row["applied_news"] == 0 and row["mode"] == "lockstep" and row["reason"] == "done"


def test_the_warm_up_runs_the_step_on_a_twin_and_leaves_the_plant_as_it_was():
    settings = {s.name: s.default for s in PLANT_PARAMETERS}
    plant = GearPlant.from_settings(GearParams(omega=1.6), settings, compiled=False)
    before = (plant.t, plant.k, plant.x1, plant.x2)
    loop = PlantLoop(plant, settings, PlantLoopStats(), Wire(controller_loop()), LOG, lockstep=True,
                     stopped=lambda: False)
    loop.warm_up()
    assert (plant.t, plant.k, plant.x1, plant.x2) == before and plant.clamped_count == 0


def test_lockstep_fails_safe_for_a_sample_never_answered_and_closes_again():
    settings = {s.name: s.default for s in PLANT_PARAMETERS}
    settings.update(lockstep=True, max_samples=6, lockstep_timeout=0.05)
    plant = GearPlant.from_settings(GearParams(), settings)
    answers = deque([0.1, 0.2, None, 0.4, 0.5, 0.6])  # the third measurement gets no answer

    class Ports(Wire):
        def spin_once(self, timeout_sec):
            if self.queue:
                self.queue.popleft()
                v = answers.popleft()
                if v is not None:
                    self.plant_loop.on_control(v)

    ports = Ports(controller_loop())
    stats = PlantLoopStats()
    ports.plant_loop = loop = PlantLoop(plant, settings, stats, ports, LOG, lockstep=True, stopped=lambda: False,
                                        trajectory=Trajectory())
    assert loop.run()
    v = list(np.frombuffer(loop.trajectory._cols["v"]))
    assert v == [0.1, 0.2, 0.0, 0.4, 0.5, 0.6]
    assert stats.deadline_misses == 1 and stats.failsafe_events == 1 and stats.failsafe_samples == 1
    assert loop.applied_published == 1  # the zero applied to sample 2 was told to the observer


def test_a_gap_in_the_sequence_numbers_is_predicted_through_and_counted():
    loop, ref = controller_loop(), Controller(ControllerConfig())
    ys = [1.0 + 0.01 * k for k in range(10)]
    for k in (0, 1, 2):
        assert loop.measure(ys[k], k + 1) == ref.step(ys[k])
    ref.predict()
    ref.predict()  # plant samples 3 and 4 lost on the way
    assert loop.measure(ys[5], 6) == ref.step(ys[5])
    assert loop.stats.measurements_lost == 2 and loop.ctl.t == pytest.approx(6 * ref.config.h)


def test_a_long_gap_or_a_restarted_plant_re_initialises_at_the_plants_time():
    loop = controller_loop(max_prediction_samples=3)
    h = loop.ctl.config.h
    for k in range(3):
        loop.measure(1.0, k + 1)
    loop.measure(1.0, 11)  # 7 lost, more than 3
    assert loop.stats.observer_resets == 1 and loop.stats.measurements_lost == 7
    assert loop.ctl.t_last == pytest.approx(10 * h)
    loop.measure(1.0, 1)  # the numbers went back: a new plant
    assert loop.stats.observer_resets == 2 and loop.ctl.t_last == pytest.approx(0.0)


def test_a_controller_that_starts_late_takes_the_plants_time_and_after_silence_re_initialises():
    loop = controller_loop()
    h = loop.ctl.config.h
    loop.measure(1.0, 501)  # the first measurement it hears is plant sample 500
    assert loop.ctl.t_last == pytest.approx(500 * h)
    loop.stale = True  # the watchdog tripped; the plant's numbers go on where they stopped: a pause
    loop.measure(1.0, 502)
    assert loop.stats.observer_resets == 0
    loop.stale = True  # after silence, numbers that do not continue: re-initialised
    loop.measure(1.0, 900)
    assert loop.stats.observer_resets == 1 and loop.ctl.t_last == pytest.approx(899 * h)


def test_news_of_the_applied_input_corrects_the_observer_and_unplaceable_news_count_as_late():
    loop = controller_loop()
    loop.news(0.0, 0.5)  # no sample numbers yet
    assert loop.ctl.late_corrections == 0  # before the first measurement the observer is not initialised
    loop.measure(1.0, 1)
    loop.plant_offset = None
    loop.news(0.0, 0.5)
    assert loop.ctl.late_corrections == 1
    loop = controller_loop()
    loop.measure(1.0, 1)
    v0 = loop.ctl.v
    loop.news(0.0, v0 + 0.3)  # the plant applied something else to sample 0
    loop.measure(1.01, 2)
    assert loop.ctl.input_corrections == 1


def test_a_late_measurement_takes_the_waiting_news_first():
    taken = []
    loop = ControllerLoop(ControllerConfig(), CTL_SETTINGS, ControllerLoopStats(), LOG, take_news=lambda: taken.append(1))
    loop.configure()
    loop.measure(1.0, 1)
    loop.measure(1.0, 2)
    assert taken == []
    loop.measure(1.0, 3, behind=True)
    loop.measure(1.0, 6)  # after a gap
    assert taken == [1, 1]


def test_bad_measurements_unconfigured_and_the_watchdog():
    loop = controller_loop()
    v1 = loop.measure(1.0, 1)
    assert loop.measure(float("nan"), 2) == loop.ctl.v and loop.stats.measurements_rejected == 1
    assert loop.measure(5e6, 3) is not None and loop.stats.measurements_rejected == 2
    assert loop.stats.samples == 1 and v1 is not None
    loop.cleanup()
    assert loop.measure(1.0, 4) is None and loop.stats.controls_published == 4  # answered with zero, no observer
    loop.last_meas -= 1.0
    loop.watchdog()
    assert loop.stale and loop.stats.watchdog_trips == 1
    loop.watchdog()
    assert loop.stats.watchdog_trips == 1  # reported once


def test_a_configuration_change_comes_into_force_at_the_next_measurement():
    seen = []
    loop = ControllerLoop(ControllerConfig(), CTL_SETTINGS, ControllerLoopStats(), LOG, on_config=seen.append)
    loop.configure()
    loop.measure(1.0, 1)
    loop.pending_config = loop.config.replace(setpoint=1.1)
    assert loop.ctl.config.setpoint == 1.2
    loop.measure(1.0, 2)
    assert loop.ctl.config.setpoint == 1.1 and loop.config.setpoint == 1.1 and loop.pending_config is None
    assert [c.setpoint for c in seen] == [1.1]


def test_parameter_changes_are_checked_as_a_whole_and_set_in_force_at_the_next_measurement():
    from gear_adrc.nodes.params import CONTROLLER_NODE_PARAMETERS

    specs = {s.name: s for s in CONTROLLER_NODE_PARAMETERS}
    settings = {**CTL_SETTINGS, "measurement_timeout": 0.5}
    loop = ControllerLoop(ControllerConfig(), settings, ControllerLoopStats(), LOG)
    loop.configure()
    loop.measure(1.0, 1)
    assert "measurement_timeout" in loop.check(specs, {"measurement_timeout": -1.0})  # out of its range
    assert "read-only" in loop.check(specs, {"measurement_queue_depth": 3})
    assert loop.check(specs, {"use_sim_time": True}) is None  # not the node's own: rclpy's to check
    # each value in range, but the linear observer is unstable with omega_o h >= 2: refused as a whole
    reason = loop.check(specs, {"observer": "linear", "omega_o": 500.0})
    assert reason is not None and "omega_o" in reason and loop.pending_config is None
    assert loop.check(specs, {"setpoint": 1.1, "measurement_timeout": 2.0}) is None
    assert loop.pending_config is None  # checked, not yet set
    loop.accept({"setpoint": 1.1, "measurement_timeout": 2.0})
    assert settings["measurement_timeout"] == 2.0 and loop.config.setpoint == 1.2
    loop.measure(1.0, 2)
    assert loop.config.setpoint == 1.1 and loop.ctl.config.setpoint == 1.1
    loop.accept({"measurement_timeout": 3.0})  # a node setting only: no configuration change waits
    assert loop.pending_config is None and settings["measurement_timeout"] == 3.0


@pytest.mark.realtime
def test_real_time_tells_every_samples_applied_input_once_confirmations_in_blocks():
    """Real time (a short run against the wall clock): each sample's v applied reaches the controller
    exactly once, as news (a message before the next measurement) or as a confirmation; confirmations
    go in blocks of CONFIRM_ROWS rows, so there are about n / CONFIRM_ROWS messages, not n."""
    from gear_sim.loop.plant_loop import CONFIRM_ROWS

    n = 123  # at 250 Hz: half a second, 4 ms of slack per sample for a loaded machine
    settings = {s.name: s.default for s in PLANT_PARAMETERS}
    settings.update(lockstep=False, omega=1.6, max_samples=n, rate_hz=250.0, busy_wait_us=0)
    plant = GearPlant.from_settings(GearParams(omega=1.6), settings, compiled=False)

    ports = Wire(controller_loop())
    ports.plant_loop = loop = PlantLoop(plant, settings, PlantLoopStats(rate_hz=250.0), ports, LOG, lockstep=False,
                                        stopped=lambda: False, trajectory=Trajectory())
    assert loop.run() is True
    traj = {c: np.frombuffer(a) for c, a in loop.trajectory._cols.items()}
    told = [(m[i], m[i + 1]) for m in ports.messages for i in range(0, len(m), 2)]
    assert sorted(t for t, _ in told) == list(traj["t"])  # every sample once
    assert dict(told) == dict(zip(traj["t"], traj["v"]))  # with the v the plant applied
    assert all(len(m) <= 2 * CONFIRM_ROWS + 2 for m in ports.messages)
    news = loop.applied_published
    assert len(ports.messages) <= -(-(n - news) // CONFIRM_ROWS) + news
    assert len(ports.messages) < n // 2
    assert ports.ctl.ctl.input_corrections == news  # a confirmation changes nothing
    # every answered sample was integrated when its answer came, before its tick
    assert plant.prepared_steps == n - news


@pytest.mark.parametrize("lockstep", [True, False])
def test_state_publish_every_n_sends_the_rows_of_every_nth_sample_and_changes_nothing_else(lockstep):
    """state_publish_every = 7: the state rows of the samples k % 7 == 0 go out, with the values the
    per-sample run sends for them; the trajectory and (real time) every sample's confirmation stay."""
    n, every = 150, 7
    runs = {}
    for each in (1, every):
        settings = {s.name: s.default for s in PLANT_PARAMETERS}
        settings.update(lockstep=lockstep, omega=1.6, max_samples=n, rate_hz=250.0, busy_wait_us=0,
                        state_publish_every=each)
        plant = GearPlant.from_settings(GearParams(omega=1.6), settings, compiled=False)

        ports = Wire(controller_loop())
        ports.plant_loop = loop = PlantLoop(plant, settings, PlantLoopStats(rate_hz=250.0), ports, LOG,
                                            lockstep=lockstep, stopped=lambda: False, trajectory=Trajectory())
        assert loop.run() is True
        runs[each] = (ports, {c: np.frombuffer(a) for c, a in loop.trajectory._cols.items()}, plant.h)
    (full, traj_full, h), (thin, traj_thin, _) = runs[1], runs[every]
    assert len(full.states) == n
    assert [round(r[0] / h) for r in thin.states] == list(range(0, n, every))
    if lockstep:  # deterministic: the same rows, bit for bit, and the same samples
        assert thin.states == [r for r in full.states if round(r[0] / h) % every == 0]
        for c in ("t", "y", "x1", "x2", "x3", "v"):
            assert np.array_equal(traj_thin[c], traj_full[c]), c
    else:  # every sample's v applied still reaches the controller once
        told = [m[i] for m in thin.messages for i in range(0, len(m), 2)]
        assert sorted(told) == list(traj_thin["t"])
