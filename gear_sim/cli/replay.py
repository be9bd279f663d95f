"""``ros2 run gear_sim replay FILE`` / ``gear-replay FILE``: republish a recorded session.

Parses the arguments, reads the summary and plans the topics, then runs the player node
(:mod:`gear_sim.transport.player`).  Options, timing and the exit status (0; 2 for bad arguments or a file
that is missing, cut off or damaged; 1 for a failure while running): docs/recording.md.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from gear_sim.cli.common import positive_float, positive_int
from gear_sim.storage.reader import BagReadError, read_summary
from gear_sim.transport.playback import MESSAGE_ORDERS, READ_AHEAD


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gear-replay",
                                description="Republish the topics of a recorded MCAP session with their original timing.")
    p.add_argument("file", metavar="FILE", help="MCAP recording (a finished one; for a .part run 'gear-sim recover')")
    p.add_argument("--rate", type=positive_float("--rate"), default=1.0, metavar="R",
                   help="speed factor (> 0; 2 = twice as fast; default 1)")
    p.add_argument("--start-offset", type=positive_float("--start-offset", inclusive=True), default=0.0, metavar="S",
                   help="start S seconds into the recording (>= 0, less than its length; default 0)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", default=None,
                   help="replay only these recorded topics (default: all)")
    p.add_argument("--loop", action="store_true", help="start again at the start offset when the end is reached")
    p.add_argument("--clock", type=positive_float("--clock"), nargs="?", const=40.0, default=None,
                   metavar="HZ", help="publish the recording time on /clock, HZ times per second "
                                      "(default 40 when given); the recorded /clock is then not replayed")
    p.add_argument("--wait-for-subscribers", type=positive_int("--wait-for-subscribers", 0), default=0, metavar="N",
                   help="before playing, wait until every replayed topic has at least N matched "
                        "subscriptions (default 0: do not wait; DDS discovery can take a second or two)")
    p.add_argument("--wait-timeout", type=positive_float("--wait-timeout"), default=30.0, metavar="S",
                   help="give up waiting for subscribers after S seconds (exit status 1; default 30)")
    p.add_argument("--delay", type=positive_float("--delay", inclusive=True), default=0.5, metavar="S",
                   help="then wait S seconds more before the first message (default 0.5)")
    p.add_argument("--status-interval", type=positive_float("--status-interval"), default=5.0, metavar="S",
                   help="print a status line every S seconds (default 5)")
    p.add_argument("--message-order", choices=MESSAGE_ORDERS, default="received",
                   help="received (default): in the order and with the spacing of the log (receive) times, as "
                        "the recorder got them; sent: of the publish times, as the publishers sent them (what "
                        "a controller fed a replay needs, where a recorder got some messages late)")
    p.add_argument("--read-ahead-queue-size", type=positive_int("--read-ahead-queue-size"), default=READ_AHEAD,
                   metavar="N",
                   help=f"--message-order sent: messages read ahead to sort them (>= 1; default {READ_AHEAD})")
    p.add_argument("--quiet", action="store_true", help="no status lines, only the final summary")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-replay`` / ``ros2 run gear_sim replay``; returns the exit status."""
    from gear_sim.ros.runtime import enable_stack_dumps, run_node, split_ros_args
    from gear_sim.transport.player import ReplayNode, ReplayUsageError, plan_topics

    enable_stack_dumps()
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        summary = read_summary(args.file)
    except BagReadError as exc:
        print(f"gear-replay: error: {exc}", file=sys.stderr)
        return 2
    try:
        topics = plan_topics(summary, args.topics, args.clock is not None)
        if args.start_offset >= summary.duration_s and args.start_offset > 0:
            raise ReplayUsageError(f"--start-offset must be < the recording's length "
                                   f"{summary.duration_s:.3f} s, got {args.start_offset:g}")
    except ReplayUsageError as exc:
        print(f"gear-replay: error: {exc}", file=sys.stderr)
        return 2

    def log(line: str) -> None:
        if not args.quiet:
            print(line, flush=True)

    return run_node("gear-replay", lambda _args, stop, context: ReplayNode(args, summary, topics, stop, context, log),
                    ros_args, init_error_status=1)


if __name__ == "__main__":
    sys.exit(main())
