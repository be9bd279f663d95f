"""The loop's wiring: the parameters and arguments of the plant, the controller and the recorder.

One function, :func:`loop_wiring`, for ``gear-session`` (:mod:`gear_loop.session.plan`)
and for ``launch/gear_loop.launch.py``, so that both start the three nodes with
the same start-up gates and the same lockstep flow control:

* the plant waits before sample 0 until the controller and the recorder (and a
  live view) have subscribed to its topics and the recorder to the
  controller's, so that the recording starts with sample 0 on every topic;
* in lockstep the plant never runs more than :data:`LOCKSTEP_RECORDER_LAG`
  messages ahead of what the recorder reports it took, and the controller's
  watchdog outlasts the plant's longest designed pause.

The launch file runs ``python -m gear_loop.session.wiring`` (with the
interpreter of the package's install prefix, as the ``ros2 run`` launchers do)
and reads the wiring as JSON from its output.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from typing import Any, Mapping, Optional, Sequence

#: lockstep: messages a plant topic may be ahead of the recorder's reported progress (the plant then
#: waits; see gear_sim.loop.progress); well below the recorder's 1000-message queues
LOCKSTEP_RECORDER_LAG = 200
#: seconds between the recorder's status lines
RECORDER_STATUS_INTERVAL_S = 5.0


@dataclass(frozen=True)
class LoopWiring:
    """What the three nodes are started with.

    Attributes
    ----------
    plant, controller : ROS parameters set on top of the scenario's parameter file.
    recorder : the recorder's arguments (after its executable).
    """

    plant: dict[str, Any]
    controller: dict[str, Any]
    recorder: list[str]


def measurement_timeout(plant: Mapping[str, Any]) -> float:
    """Lockstep: the controller's watchdog, wall s, longer than any pause the plant takes by design.

    A lockstep plant stops publishing while it waits for the recorder (up to
    ``lockstep_recorder_timeout`` without progress) and for a control (up to
    ``lockstep_timeout``); on a loaded machine such a wait outlasts the real-time
    default of 0.5 s, and the silence is flow control, not a lost plant.
    ``plant``: the plant's parameters (the defaults are filled in).
    """
    from gear_sim.nodes.params import PLANT_PARAMETERS

    values = {sp.name: sp.default for sp in PLANT_PARAMETERS}
    values.update(plant)
    return float(values["lockstep_recorder_timeout"]) + float(values["lockstep_timeout"]) + 1.0


def loop_wiring(*, output: str, lockstep: bool, control_on: float, scenario_plant: Mapping[str, Any] = {},
                rate_hz: Optional[float] = None, max_samples: Optional[int] = None,
                publish_clock: Optional[bool] = None, state_every: Optional[int] = None,
                live: bool = False, plant_overrides: Mapping[str, Any] = {},
                controller_overrides: Mapping[str, Any] = {}) -> LoopWiring:
    """The nodes' parameters and the recorder's arguments for one loop.

    Parameters
    ----------
    output : the MCAP file the recorder writes.
    lockstep : the plant waits for each control (True) or runs in real time.
    control_on : simulation time the control switches on (inf: never).
    scenario_plant : the plant's parameters from the scenario file (for the watchdog).
    rate_hz : real-time samples per wall second (None: the scenario's).
    max_samples : the plant stops after this many samples (0: when stopped; None: the node's default).
    publish_clock : the plant publishes /clock (one loop per ROS domain should; None: the node's default).
    state_every : both nodes' ``state_publish_every`` (the state rows of every N-th sample; None: the
        nodes' default, every sample).
    live : a live view (gear-sim live) also reads the plant's topics.
    plant_overrides, controller_overrides : the user's own settings, applied last.
    """
    readers = 1 + (1 if live else 0)  # the recorder, and the live view
    plant: dict[str, Any] = {"lockstep": bool(lockstep), "wait_for_controller": True,
                             "wait_for_subscriptions": 1 + readers, "wait_for_state_subscriptions": readers,
                             "wait_for_recorder": True}
    if max_samples is not None:
        plant["max_samples"] = int(max_samples)
    if publish_clock is not None:
        plant["publish_clock"] = bool(publish_clock)
    if lockstep:
        # as fast as the machine allows, but never further ahead of the recorder than it can queue
        plant["lockstep_recorder_lag"] = LOCKSTEP_RECORDER_LAG
    if rate_hz is not None:
        plant["rate_hz"] = float(rate_hz)
    if state_every is not None:
        plant["state_publish_every"] = int(state_every)
    plant.update(plant_overrides)
    on = float(control_on)
    controller: dict[str, Any] = {"enabled": True, "enable_time": on} if math.isfinite(on) else {"enabled": False}
    if state_every is not None:
        controller["state_publish_every"] = int(state_every)
    if lockstep:
        controller["measurement_timeout"] = measurement_timeout({**scenario_plant, **plant})
    controller.update(controller_overrides)
    recorder = ["-o", str(output), "--status-interval", f"{RECORDER_STATUS_INTERVAL_S:g}"]
    return LoopWiring(plant, controller, recorder)


def _bool(text: str) -> bool:
    if text.lower() in ("true", "1"):
        return True
    if text.lower() in ("false", "0"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m gear_loop.session.wiring``: the wiring of one loop as JSON (for the launch file)."""
    p = argparse.ArgumentParser(prog="python -m gear_loop.session.wiring", description=main.__doc__)
    p.add_argument("--params-file", required=True, help="the scenario's ROS parameter file")
    p.add_argument("--output", required=True, help="the MCAP file the recorder writes")
    p.add_argument("--lockstep", type=_bool, required=True)
    p.add_argument("--control-on", default="0.0", help="simulation time, or never")
    p.add_argument("--publish-clock", type=_bool, required=True)
    p.add_argument("--state-publish-every", type=int, default=None, metavar="N",
                   help="both nodes' state_publish_every (default: the nodes' own, every sample)")
    args = p.parse_args(argv)
    from pathlib import Path

    from gear_loop.scenario import read_scenario
    from gear_sim.cli.common import UsageError, parse_control_on

    try:
        on = parse_control_on(args.control_on)
        scn = read_scenario(Path(args.params_file))
    except UsageError as exc:
        p.error(str(exc))
    wiring = loop_wiring(output=args.output, lockstep=args.lockstep, control_on=on,
                         scenario_plant=scn.plant, publish_clock=args.publish_clock,
                         state_every=args.state_publish_every)
    json.dump(asdict(wiring), sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
