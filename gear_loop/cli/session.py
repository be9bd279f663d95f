"""``gear-sim session`` / ``gear-session`` / ``ros2 run gear_sim session``: one recorded loop session.

The plant, the controller and the recorder as three processes, then the report (docs/session.md: the
output folder, the stop and the exit status).  The verb only parses and prints: the plan is
:mod:`gear_loop.session.plan`, the run :mod:`gear_loop.session.run`.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from gear_loop.session.plan import plan_from_args
from gear_loop.session.run import run_session
from gear_sim.cli.common import name_value, run_standalone
from gear_sim.ros.runtime import enable_stack_dumps

DESCRIPTION = ("Run one recorded loop session: plant, controller and recorder as separate processes for a "
               "scenario (a band's YAML from msg_configs/ or a path), the control switched on part-way, "
               "progress while it runs, a clean stop, then the MCAP file, the scenario and the report in the "
               "output folder.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="band4",
                   help="a scenario name from msg_configs/ (e.g. band1 .. band5) or a path to a ROS parameter "
                        "YAML (default band4)")
    p.add_argument("--duration", type=float, default=None, metavar="T",
                   help="simulation time to run, dimensionless (default: 300 in lockstep; 60 s of wall time in "
                        "real time, i.e. 60 * rate_hz * h)")
    p.add_argument("--control-on", default=None, metavar="T",
                   help="simulation time the control switches on, or 'never' (default: a third of the duration)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true",
                      help="the plant waits for the control of each sample: deterministic, as fast as the machine "
                           "allows, reproduces the offline closed loop (the default)")
    mode.add_argument("--realtime", action="store_true",
                      help="real time at the scenario's rate_hz (or --rate) samples per wall second")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="samples per wall second in real time (default: the scenario's rate_hz)")
    p.add_argument("--state-every", type=int, default=None, metavar="N",
                   help="the plant and the controller publish their state rows (gear/plant_state, "
                        "gear/observer_state) for every N-th sample only (state_publish_every; default: every "
                        "sample); the report then takes the truth and the estimates from those samples")
    p.add_argument("--plant", dest="plant_sets", action="append", type=name_value, default=[],
                   metavar="NAME=VALUE", help="override a plant node parameter (repeatable)")
    p.add_argument("--set", dest="ctl_sets", action="append", type=name_value, default=[], metavar="NAME=VALUE",
                   help="override a controller node parameter, e.g. --set beta3=7e4 (repeatable)")
    p.add_argument("--domain-id", type=int, default=None, metavar="N",
                   help="ROS_DOMAIN_ID for all processes (0..232; default: $ROS_DOMAIN_ID, else 100 + pid %% 100)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: results/session_<scenario>_<date>_<time>); must not hold a "
                        "session.mcap already")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="give up after S seconds of wall time (default: 3x the expected time + 60 s in real time, "
                        "600 s in lockstep)")
    p.add_argument("--stop-timeout", type=float, default=10.0, metavar="S",
                   help="seconds each process gets to stop after SIGINT before SIGTERM (default 10)")
    p.add_argument("--no-report", action="store_true", help="only record; run 'gear-sim report' later")
    p.add_argument("--live", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                   help="also serve the loop live to Foxglove (gear-sim live) on ws://127.0.0.1:PORT "
                        "(default port 8765; 0: a free port, printed)")



def run(args: argparse.Namespace) -> int:
    plan = plan_from_args(args)

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    outcome = run_session(plan, say=say)
    for line in outcome.report_lines:
        print(line, flush=True)
    print(f"session folder: {plan.out}" + (f" (recording {outcome.mcap.name})" if outcome.mcap else
                                            " (no recording)"), flush=True)
    if outcome.problems:
        print("session: problems: " + "; ".join(outcome.problems), file=sys.stderr, flush=True)
    return outcome.status


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-session`` and ``ros2 run gear_sim session``; returns the exit status."""
    enable_stack_dumps()
    return run_standalone("gear-session", sys.modules[__name__], argv)


if __name__ == "__main__":
    sys.exit(main())
