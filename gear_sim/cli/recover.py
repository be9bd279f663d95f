"""``gear-sim recover FILE.mcap.part`` / ``ros2 run gear_sim recover FILE.mcap.part``.

Turns a recording cut off by a crash or a kill (no summary, no footer, a
partly written last chunk) into a valid MCAP file holding every complete
chunk: see :mod:`gear_sim.recording.recover`.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from gear_sim.cli.common import Progress, run_standalone

#: files smaller than this recover in well under a second: no progress line
PROGRESS_MIN_BYTES = 64 * 1024 * 1024

DESCRIPTION = "Make a valid MCAP file of what a killed recorder left in FILE.mcap.part."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("part", metavar="FILE.part", help="the cut-off recording (e.g. session.mcap.part)")
    parser.add_argument("-o", "--output", default=None,
                        help="file to write (default: the name without .part, e.g. session.mcap)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    parser.add_argument("--quiet", action="store_true", help="only the final summary")


def run(args: argparse.Namespace) -> int:
    from gear_sim.recording.recover import RecoveryError, default_output, recover

    output = args.output or default_output(args.part)
    progress = None
    bar: list[Progress] = []
    if not args.quiet:
        def progress(done: int, total: int) -> None:
            if total < PROGRESS_MIN_BYTES:
                return
            if not bar:
                bar.append(Progress(total, "recover (bytes)"))
            p = bar[0]
            p.update(done - p.done)
    try:
        res = recover(args.part, output, overwrite=args.overwrite, progress=progress)
    except RecoveryError as exc:
        print(f"recover: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if bar:
            bar[0].close()
    dropped = res.bytes_total - res.bytes_used
    print(f"recovered {res.message_count} messages on {len(res.per_topic)} topics "
          f"({res.duration_s:.3f} s of recording, {res.chunk_count} chunks) from {res.source}")
    print(f"  reading stopped at: {res.stop_reason}; {dropped} trailing bytes not used")
    print(f"wrote {res.output}" + (f" and {res.bag_metadata.name} (the folder is a rosbag2 bag)"
                                   if res.bag_metadata is not None else ""))
    for note in res.notes:
        print(f"note: {note}")
    width = max((len(t) for t in res.per_topic), default=10)
    for topic, n in res.per_topic.items():
        print(f"  {topic:<{width}}  {n:>9}")
    if res.complete:
        print("note: the input was a complete file (it has a footer); the output holds the same messages")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run gear_sim recover``; returns the exit status."""
    return run_standalone("recover", sys.modules[__name__], argv)


if __name__ == "__main__":
    sys.exit(main())
