"""``gear-sim recover FILE.mcap.part`` / ``ros2 run gear_sim recover FILE.mcap.part``.

A valid MCAP file of every intact chunk of a cut-off or damaged recording (:mod:`gear_sim.storage.recover`),
and what was skipped.  Exit status (docs/recording.md): 0 when a valid file was written, 2 for an input it
cannot recover or an output that exists, 1 if writing the output fails.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from gear_sim.cli.common import Progress, run_standalone

#: files smaller than this recover in well under a second: no progress line
PROGRESS_MIN_BYTES = 64 * 1024 * 1024

DESCRIPTION = ("Make a valid MCAP file of what a killed recorder left in FILE.mcap.part, "
               "or of every intact chunk of a damaged file.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("part", metavar="FILE.part", help="the cut-off recording (e.g. session.mcap.part), or a "
                        "finished file with damaged chunks")
    parser.add_argument("-o", "--output", default=None,
                        help="file to write (default: the name without .part, e.g. session.mcap; for another "
                             "name, NAME.recovered.mcap)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    parser.add_argument("--quiet", action="store_true", help="only the final summary")


def run(args: argparse.Namespace) -> int:
    from gear_sim.storage.recover import RecoveryError, RecoveryInputError, default_output, recover

    output = args.output or default_output(args.part)
    bar: list[Progress] = []  # made at the first report of a file large enough to show it

    def progress(done: int, total: int) -> None:
        if total >= PROGRESS_MIN_BYTES:
            if not bar:
                bar.append(Progress(total, "recover (bytes)"))
            bar[0].update(done - bar[0].done)
    try:
        res = recover(args.part, output, overwrite=args.overwrite, progress=None if args.quiet else progress)
    except RecoveryError as exc:
        print(f"recover: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, RecoveryInputError) else 1
    finally:
        if bar:
            bar[0].close()
    trailing = res.bytes_total - res.stop_offset
    print(f"recovered {res.message_count} messages on {len(res.per_topic)} topics "
          f"({res.duration_s:.3f} s of recording, {res.chunk_count} chunks) from {res.source}")
    print(f"  reading stopped at: {res.stop_reason}; {trailing} trailing bytes not used")
    if res.skipped:
        lost = res.messages_skipped
        print(f"  skipped {len(res.skipped)} damaged range(s), "
              f"{sum(r.end - r.start for r in res.skipped)} bytes, messages lost in them: "
              f"{'unknown' if lost is None else lost}")
        for r in res.skipped:
            print(f"    bytes {r.start}-{r.end}: {r.reason}; messages lost: {r.messages_text}")
    for start, end, n in res.unverified_chunks:
        print(f"  kept a chunk without a CRC (bytes {start}-{end}, {n} messages): it decompresses and every "
              "record in it parses, but its contents cannot be verified")
    if res.expected_messages is not None and (res.skipped or res.dropped_no_channel):
        print(f"  the input's statistics count {res.expected_messages} messages: "
              f"{res.messages_lost} not recovered")
    for note in res.notes:
        print(f"  note: {note}")
    print(f"wrote {res.output}" + (f" and {res.bag_metadata.name} (the folder is a rosbag2 bag)"
                                   if res.bag_metadata is not None else ""))
    width = max((len(t) for t in res.per_topic), default=10)
    for topic, n in res.per_topic.items():
        print(f"  {topic:<{width}}  {n:>9}")
    if res.complete and not res.skipped and not res.dropped_no_channel:
        print("note: the input was a complete file (it has a footer); the output holds the same messages")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run gear_sim recover``; returns the exit status."""
    return run_standalone("recover", sys.modules[__name__], argv)


if __name__ == "__main__":
    sys.exit(main())
