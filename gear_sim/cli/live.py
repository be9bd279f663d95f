"""``gear-sim live``: serve the loop's topics to Foxglove over its WebSocket protocol (:mod:`gear_sim.nodes.live`)."""
from __future__ import annotations

import argparse

from gear_sim.cli.common import UsageError, positive_int

DESCRIPTION = ("Serve the loop's topics live to Foxglove (Foxglove WebSocket protocol on 127.0.0.1, no C++ "
               "bridge); open ws://127.0.0.1:PORT in Foxglove with the layout share/gear_sim/foxglove/gear_loop.json.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("topics", nargs="*", metavar="TOPIC",
                   help="topics to serve (default: the loop's, as gear-record records them)")
    p.add_argument("--port", type=int, default=8765,
                   help="TCP port on 127.0.0.1 (default 8765, Foxglove's; 0: a free port, printed at start)")
    p.add_argument("--namespace", default="", metavar="NS",
                   help="the loop's namespace (e.g. /robot1): its relative topic names resolve in it")
    p.add_argument("--queue-depth", type=positive_int("--queue-depth"), default=1000, metavar="N",
                   help="subscription depth per topic")
    p.add_argument("--status-interval", type=float, default=5.0, metavar="S",
                   help="a status line every S seconds (default 5)")
    p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=None,
                   help="ROS arguments for the node (the rest of the command line)")


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be in 0..65535, got {args.port}")
    if not args.status_interval > 0:
        raise UsageError(f"--status-interval must be > 0, got {args.status_interval}")
    ros_args = ["--ros-args", *args.ros_args] if args.ros_args is not None else []
    if args.namespace:
        ns = "/" + args.namespace.strip("/")
        ros_args = (ros_args or ["--ros-args"]) + ["-r", f"__ns:={ns}"]
    from gear_sim.nodes.live import serve  # rclpy and foxglove only when the verb runs

    return serve(args.port, args.topics, args.queue_depth, ros_args, args.status_interval)
