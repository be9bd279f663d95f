"""Run a command's ``main(argv)`` inside the test process, as ros2cli's own tests do.

The verbs' work is the same in a process of their own (``python -m gear_loop.cli ...``), but each such process
pays for importing numpy, scipy, numba and matplotlib and loading the compiled kernels (1.5-3 s of CPU) before
it parses its first argument.  In the test process those are loaded once.  The console scripts themselves and
their exit status are tested as a user runs them in test_install.py and test_cli_exit_status.py.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from subprocess import CompletedProcess
from typing import Callable, Sequence

#: what a command gave back, named as ``subprocess.run`` names it (returncode, stdout, stderr)
Ran = CompletedProcess


def run_main(main: Callable[[Sequence[str]], int], argv: Sequence[str], capfd, cwd: Path | str | None = None) -> Ran:
    """``main(argv)`` from ``cwd`` (default: the current folder), its exit status and output.

    ``capfd`` is pytest's fixture; what was captured before is dropped.  A ``SystemExit`` (argparse's usage
    errors, ``--help``) gives its code, as the process would exit with it.
    """
    capfd.readouterr()
    with contextlib.chdir(cwd or os.getcwd()):
        try:
            status = main(list(argv))
        except SystemExit as exc:
            status = exc.code
    out, err = capfd.readouterr()
    if isinstance(status, str):  # sys.exit("message"): the interpreter prints it and exits 1
        err, status = err + status + "\n", 1
    return CompletedProcess(list(argv), 0 if status is None else int(status), out, err)


def gear_sim(argv: Sequence[str], capfd, cwd: Path | str | None = None) -> Ran:
    """``gear-sim ARGV`` (every verb, the session's too)."""
    from gear_loop.cli import sim_main

    return run_main(sim_main, argv, capfd, cwd)


def gear_adrc(argv: Sequence[str], capfd, cwd: Path | str | None = None) -> Ran:
    """``gear-adrc ARGV``."""
    from gear_loop.cli import adrc_main

    return run_main(adrc_main, argv, capfd, cwd)
