"""The plant node's ROS parameters (:data:`PLANT_PARAMETERS`, docs/ros.md has the same table).

They are the gear pair's parameters (:data:`gear_sim.params.GEAR_PARAMETERS`),
the sampled plant's settings (:data:`gear_sim.plant.PLANT_SETTINGS`) and the
node's own settings (:data:`NODE_SETTINGS`), each default written in its table.
"""
from __future__ import annotations

from gear_sim import contract as C
from gear_sim.params import GEAR_PARAMETERS
from gear_sim.plant import PLANT_SETTINGS
from gear_sim.ros.lifecycle import AUTOSTART
from gear_sim.ros.parameters import DIAGNOSTICS_PERIOD, EXECUTOR, STATE_PUBLISH_EVERY
from gear_sim.spec import INT64_MAX, ParamSpec, join, names

P = ParamSpec

#: the settings of the plant node itself (mode, pace, fail-safe timeouts, outputs)
NODE_SETTINGS: tuple[ParamSpec, ...] = (
    P("lockstep", bool, False, read_only=True,
      description="true: wait for the control of each sample before integrating it (deterministic, as fast as "
                  "the machine allows); false: real time, rate_hz samples per wall second"),
    P("rate_hz", float, 100.0, 0.0, 20000.0, min_inclusive=False,
      description="real-time mode: samples per wall-clock second (each advances simulation time by h); "
                  "lockstep: the pace while the controller is silent"),
    P("control_timeout", float, 0.1, 0.0, 3600.0, min_inclusive=False,
      description="real time: wall seconds without a valid control before the plant applies zero control "
                  "(fail-safe)"),
    P("hold_samples", float, 30.0, 0.0, 1.0e9,
      description="real time: a control older than this many sample periods (none arrived since) is no longer "
                  "held as it is but decays to zero (bench/bench_gaps.py: holding is best up to about 30 "
                  "samples, beyond that a stale value does more harm than none)"),
    P("decay_samples", float, 10.0, 0.0, 1.0e9, min_inclusive=False,
      description="real time: time constant, in sample periods, of that decay: v * exp(-(age - hold_samples) / "
                  "decay_samples)"),
    P("lockstep_timeout", float, 2.0, 0.0, 3600.0, min_inclusive=False,
      description="lockstep: wall seconds to wait for the control of one sample before fail-safe"),
    P("lockstep_max_rate_hz", float, 0.0, 0.0, 1.0e6,
      description="lockstep: at most this many samples per wall second (0: as fast as the machine allows)"),
    P("lockstep_recorder_lag", int, 0, 0, C.PUBLISHER_HISTORY_DEPTH - C.LAG_MARGIN, read_only=True,
      description="lockstep: wait before a sample while one of the plant's topics (or the controls it received) "
                  "is more than this many messages ahead of what a recorder reports it took on "
                  "gear/recorder/progress (0: do not wait for a recorder; at most the writers' history less "
                  "the messages in flight, so that the writers still hold every message the recorder lacks)"),
    P("lockstep_recorder_timeout", float, 5.0, 0.0, 3600.0, min_inclusive=False, read_only=True,
      description="lockstep: wall seconds a wait for the recorder may last without progress before the plant "
                  "stops waiting for it (and says so)"),
    P("wait_for_controller", bool, False, read_only=True,
      description="real time: do not start before a controller is connected and its answer to the first "
                  "measurement is in (at most 5 s; lockstep always waits)"),
    P("wait_for_subscriptions", int, 1, 1, 1000, read_only=True,
      description="while waiting for a controller, also wait until gear/displacement has at least this many "
                  "matched subscriptions (1: the controller; a recording session sets 2, the controller and "
                  "the recorder, so that the recording starts with sample 0)"),
    P("wait_for_state_subscriptions", int, 0, 0, 1000, read_only=True,
      description="while waiting for a controller, also wait until gear/plant_state has at least this many "
                  "matched subscriptions (0: do not wait; a recording session counts the recorder and a "
                  "live view), so that every reader of the "
                  "plant's state has been matched by its writer before sample 0"),
    P("wait_for_recorder", bool, False, read_only=True,
      description="while waiting for a controller, also wait until the controller's topics (gear/control, "
                  "gear/observer_state) are subscribed by a node other than this plant (a recorder), so that a "
                  "recording started beside the loop (ros2 launch) holds the controller's first answers too"),
    P("startup_timeout", float, 0.0, 0.0, 86400.0,
      read_only=True, description="give up (exit status 1) when no controller connected within this many wall "
                                  "seconds while waiting for one (0: wait for ever)"),
    P("max_samples", int, 0, 0, INT64_MAX, read_only=True,
      description="stop cleanly after this many samples (0: run until stopped)"),
    P("publish_clock", bool, True, read_only=True,
      description="publish the simulation time on /clock (one message per sample); false: no /clock publisher, "
                  "for every loop in a ROS domain but one (a plant that should publish refuses while another does)"),
    DIAGNOSTICS_PERIOD.with_(description=f"wall seconds between loop statistics on {C.PLANT_DIAGNOSTICS.name}"),
    STATE_PUBLISH_EVERY.with_(description=f"publish {C.PLANT_STATE.name} for the samples k with k % N == 0 only "
                                          f"(1: every sample; at rate_hz samples/s the state goes out at "
                                          f"rate_hz / N Hz, as ros2_control's state_publish_rate); give the "
                                          f"controller the same N"),
    P("trajectory_file", str, "", read_only=True,
      description="if set, write every sample (t, y, x1, x2, x3, v, answered, control_age: real time, the "
                  "age of the last valid control in sample periods) to this .npz file at shutdown"),
    P("busy_wait_us", int, 200, 0, 100000, read_only=True,
      description="real time: the tick thread sleeps until this many microseconds before each deadline, then "
                  "spins (trades CPU for jitter)"),
    P("realtime_priority", int, 0, 0, 99, read_only=True,
      description="SCHED_FIFO priority of the tick thread (0: normal scheduling; needs the privilege)"),
    EXECUTOR,
    AUTOSTART,
)

#: the plant node's parameters (docs/ros.md has the same table)
PLANT_PARAMETERS: tuple[ParamSpec, ...] = join(GEAR_PARAMETERS, PLANT_SETTINGS, NODE_SETTINGS)

#: the plant parameters that are the gear model's (GearParams fields)
GEAR_FIELDS = names(GEAR_PARAMETERS)
