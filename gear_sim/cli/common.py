"""Helpers shared by the command-line verbs: argument validators, output folders, progress."""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Optional, Sequence


class UsageError(Exception):
    """An error in what the user asked for; the verb exits with status 2."""


def parse_control_on(text: Optional[str]) -> Optional[float]:
    """``--control-on``: 'never'/'off'/'none'/'inf' -> inf, a number >= 0 -> float, None -> None;
    UsageError otherwise."""
    if text is None:
        return None
    low = str(text).strip().lower()
    if low in ("never", "off", "inf", "none"):
        return math.inf
    try:
        v = float(low)
    except ValueError:
        raise UsageError(f"--control-on must be a time >= 0 or 'never', got {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise UsageError(f"--control-on must be a time >= 0 or 'never', got {text!r}")
    return v


def name_value(text: str) -> tuple[str, str]:
    """An argparse type for ``NAME=VALUE`` (``--set``, ``--plant``, ``--mismatch``): the two texts, stripped."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    return name.strip(), value.strip()


def number(flag: str, name: str, text: str, what: str = "") -> float:
    """The value of ``flag NAME=TEXT`` as a float; UsageError ``flag name: <what>must be a number`` if it is not."""
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"{flag} {name}: {what}must be a number, got {text!r}") from None


def run_verb(label: str, verb: ModuleType, args: argparse.Namespace) -> int:
    """``verb.run(args)``'s exit status; an error of the user's making (UsageError, or a ParameterError or
    BackendError raised by what the verb called) prints ``label: error: ...`` on stderr and gives 2."""
    from gear_sim.execution import BackendError
    from gear_sim.params import ParameterError

    try:
        return int(verb.run(args) or 0)
    except (UsageError, ParameterError, BackendError) as exc:
        print(f"{label}: error: {exc}", file=sys.stderr)
        return 2


def run_standalone(prog: str, verb: ModuleType, argv: Optional[Sequence[str]] = None) -> int:
    """A verb module (``DESCRIPTION``, ``add_arguments``, ``run``) as a command of its own, e.g. for
    ``ros2 run``: parse ``argv`` (default: the process's) and :func:`run_verb`."""
    parser = argparse.ArgumentParser(prog=prog, description=verb.DESCRIPTION)
    verb.add_arguments(parser)
    return run_verb(prog, verb, parser.parse_args(list(sys.argv[1:] if argv is None else argv)))


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None


def positive_float(name: str, inclusive: bool = False):
    """An argparse type: a finite number > 0 (``inclusive``: >= 0), else an error naming ``name``."""
    def conv(text: str) -> float:
        v = _number(name, text)
        if not (v >= 0 if inclusive else v > 0) or v != v or v == float("inf"):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number {'>=' if inclusive else '>'} 0, "
                                             f"got {text}")
        return v
    return conv


def finite_float(name: str):
    def conv(text: str) -> float:
        v = _number(name, text)
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text}")
        return v
    return conv


def positive_int(name: str, minimum: int = 1):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {v}")
        return v
    return conv


def output_dir(path: str | os.PathLike) -> Path:
    """Create the output folder (and parents) or raise UsageError naming it."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create output folder {str(p)!r}: {exc.strerror}") from None
    if not os.access(p, os.W_OK):
        raise UsageError(f"output folder {str(p)!r} is not writable")
    return p


class Progress:
    """A one-line progress indicator on stderr: a bar on a terminal, periodic lines otherwise."""

    def __init__(self, total: int, label: str, stream=None, every_s: float = 2.0) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.done = 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self.t0 = time.monotonic()
        self._last = -1e9

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.monotonic()
        if self.done >= self.total or now - self._last >= (0.1 if self.tty else self.every_s):
            self._last = now
            frac = self.done / self.total
            el = now - self.t0
            eta = el / frac - el if frac > 0 else float("nan")
            if self.tty:
                bar = "#" * int(30 * frac)
                self.stream.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {el:5.1f}s eta {eta:5.1f}s")
                if self.done >= self.total:
                    self.stream.write("\n")
            else:
                self.stream.write(f"{self.label}: {self.done}/{self.total} ({100*frac:.0f}%) {el:.1f}s elapsed, eta {eta:.1f}s\n")
            self.stream.flush()

    def close(self) -> None:
        if self.done < self.total and self.tty:
            self.stream.write("\n")


def add_figures_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--no-figures`` (``args.figures`` False): write the result files but no PNG figure, and never import
    matplotlib; for runs whose computing is short next to drawing (docs/benchmarks.md, "Writing results")."""
    p.add_argument("--no-figures", dest="figures", action="store_false",
                   help="write no PNG figure (the tables and the other result files only)")
