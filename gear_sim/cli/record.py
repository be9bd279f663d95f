"""``ros2 run gear_sim record`` / ``gear-record``: record ROS 2 topics to one MCAP file.

Parses the arguments, preallocates the readers' sample pools (:mod:`gear_sim.transport.reader_pools`) and
runs the recorder node (:mod:`gear_sim.transport.recorder`) into a
:class:`~gear_sim.storage.writer.McapSessionWriter`.  What is written, the stop on SIGINT/SIGTERM and the
exit status (0; 2 for bad arguments or an output that exists; 1 if the file cannot be written): docs/recording.md.
"""
from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path
from typing import Optional, Sequence

from gear_sim import contract as C
from gear_sim.cli.common import positive_float, positive_int
from gear_sim.storage.partfile import OutputExistsError, RecordingError
from gear_sim.storage.writer import DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, McapSessionWriter

#: a flush at least this often, s (half of the 0.5 s a SIGKILL may lose)
MAX_FLUSH_INTERVAL_S = 0.25


def _flush_interval(text: str) -> float:
    v = positive_float("--flush-interval")(text)
    if v > MAX_FLUSH_INTERVAL_S:
        raise argparse.ArgumentTypeError(f"--flush-interval must be <= {MAX_FLUSH_INTERVAL_S}, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gear-record",
        description="Record ROS 2 topics (default: the gear loop's, /clock and diagnostics) "
                    "to one rosbag2-compatible MCAP file.")
    p.add_argument("-o", "--output", default=None,
                   help="MCAP file to write (default: session_<date>_<time>.mcap in the current folder); "
                        "it is written as OUTPUT.part and renamed when recording stops cleanly")
    p.add_argument("topics", nargs="*", metavar="TOPIC",
                   help="topics to record (default: %s)" % " ".join(C.TOPIC_NAMES))
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUTPUT / OUTPUT.part")
    p.add_argument("--flush-interval", type=_flush_interval,
                   default=DEFAULT_FLUSH_INTERVAL_S, metavar="S",
                   help=f"longest time a message waits in memory before it is written to disk, s "
                        f"(0 < S <= {MAX_FLUSH_INTERVAL_S}; default {DEFAULT_FLUSH_INTERVAL_S})")
    p.add_argument("--chunk-size", type=positive_int("--chunk-size"), default=DEFAULT_CHUNK_SIZE,
                   metavar="BYTES", help=f"close a chunk early above this size (default {DEFAULT_CHUNK_SIZE})")
    p.add_argument("--compression", choices=("zstd", "none"), default="zstd", help="chunk compression")
    p.add_argument("--queue-depth", type=positive_int("--queue-depth"), default=1000, metavar="N",
                   help="subscription queue depth per topic (keep-last; default 1000)")
    p.add_argument("--no-preallocate", dest="preallocate", action="store_false",
                   help="let the middleware's sample pools grow on demand instead of holding --queue-depth "
                        "samples per topic from the start (Fast DDS; see docs/recording.md, 'Memory')")
    p.add_argument("--duration", type=positive_float("--duration"), default=None, metavar="S",
                   help="stop after S seconds of wall time (default: until SIGINT/SIGTERM)")
    p.add_argument("--status-interval", type=positive_float("--status-interval"), default=5.0, metavar="S",
                   help="print a status line every S seconds (default 5)")
    p.add_argument("--quiet", action="store_true", help="no status lines, only the final summary")
    return p


def default_output_name(now: Optional[datetime] = None) -> str:
    return (now or datetime.now()).strftime("session_%Y%m%d_%H%M%S.mcap")


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``gear-record`` / ``ros2 run gear_sim record``; returns the exit status."""
    from gear_sim.ros.runtime import enable_stack_dumps, run_node, split_ros_args
    from gear_sim.transport import reader_pools
    from gear_sim.transport.recorder import NODE_NAME, RecorderNode

    enable_stack_dumps()
    # ROS arguments (--ros-args ... [--]) go to rclpy, the rest to argparse
    argv, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    topics = args.topics or list(C.TOPIC_NAMES)
    output = Path(args.output or default_output_name())
    if output.suffix != ".mcap":
        print(f"gear-record: warning: output {output} does not end in .mcap", file=sys.stderr)

    def log(line: str) -> None:
        if not args.quiet:
            print(line, flush=True)

    try:
        writer = McapSessionWriter(output, chunk_size=args.chunk_size, compression=args.compression,
                                   flush_interval_s=args.flush_interval, overwrite=args.overwrite)
    except RecordingError as exc:
        print(f"gear-record: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, OutputExistsError) else 1
    built = []
    pools = None
    if args.preallocate:
        pools = reader_pools.install(reader_pools.expected_topic_names(topics, ros_args, NODE_NAME),
                                     args.queue_depth)
        for note in pools.notes:
            log(f"gear-record: note: reader pools not preallocated: {note}")

    def build(_args, stop, context):
        try:
            built.append(RecorderNode(args, writer, topics, stop, context, log=log))
        finally:
            if pools is not None:
                pools.restore()  # the node's participant has read the profiles
        if pools is not None and pools.installed:
            _report_pools(built[0].recorder, pools, log)
        return built[0]

    try:
        status = run_node("gear-record", build, ros_args, init_error_status=1)
    finally:
        if pools is not None:
            pools.restore()
    if not built:  # ROS refused to start: nothing was recorded, leave nothing behind
        writer.abort()
        Path(writer.part_path).unlink(missing_ok=True)
    return status


def _report_pools(recorder, pools, log) -> None:
    """Say which topics' readers hold ``--queue-depth`` samples from the start, and which do not."""
    uncovered = [t for t in recorder.wanted if not pools.covers(t)]
    log(f"gear-record: reader pools preallocated: {pools.samples} samples for each of "
        f"{len(recorder.wanted) - len(uncovered)} topics (Fast DDS profiles)")
    for topic in uncovered:
        log(f"gear-record: note: {topic} resolved to a name the profiles did not expect; "
            "its reader's pool grows on demand")


if __name__ == "__main__":
    sys.exit(main())
