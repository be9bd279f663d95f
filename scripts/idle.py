"""Run a command in the idle scheduling class (Linux ``SCHED_IDLE``): ``python scripts/idle.py CMD ARGS...``.

The command and every process it starts get only the CPU time that no other process wants: test.sh
runs the offline tests this way beside the real-time loops, which then get the CPU whenever they ask.
SIGINT is back to its default disposition in the command (a shell's ``CMD &`` ignores it).
(``chrt --idle 0 CMD`` sets the same class where util-linux is installed, but leaves SIGINT as it was.)
"""
from __future__ import annotations

import os
import signal
import sys


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python scripts/idle.py CMD [ARGS...]", file=sys.stderr)
        return 2
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    # started in the background (``CMD &``), a non-interactive shell hands CMD SIGINT ignored, and every
    # process it starts inherits that: the tests' children would not see SIGINT (test.sh starts it so)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.execvp(argv[0], argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
