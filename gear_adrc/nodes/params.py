"""The controller node's ROS parameters (:data:`CONTROLLER_NODE_PARAMETERS`, docs/ros.md has the same table).

They are every :class:`gear_adrc.config.ControllerConfig` field (:data:`gear_adrc.config.PARAMETERS`, with
its range and description) and the node's own settings (:data:`NODE_PARAMETERS`), each default written in
its table.
"""
from __future__ import annotations

from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
from gear_adrc.controller import MAX_PREDICTION_SAMPLES
from gear_sim import contract as C
from gear_sim.ros.lifecycle import AUTOSTART
from gear_sim.ros.parameters import DIAGNOSTICS_PERIOD, EXECUTOR, STATE_PUBLISH_EVERY
from gear_sim.spec import ParamSpec, join, names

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
    STATE_PUBLISH_EVERY.with_(description=f"publish {C.OBSERVER_STATE.name} only for the measurements y_k whose "
                                          f"estimates refer to a sample the plant publishes the state of "
                                          f"((k + 1) % N == 0; 1: every measurement); give the plant the same N"),
    ParamSpec("busy_poll", bool, False, read_only=True,
              description="poll for measurements without sleeping: lower and steadier latency for one busy CPU "
                          "core"),
    EXECUTOR,
    AUTOSTART,
)

#: the node's ROS parameters: every ControllerConfig field, then the node's own settings
CONTROLLER_NODE_PARAMETERS: tuple[ParamSpec, ...] = join(CONFIG_PARAMETERS, NODE_PARAMETERS)
CONFIG_FIELDS = names(CONFIG_PARAMETERS)
