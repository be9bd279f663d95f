"""``gear-sim report SESSION.mcap``: metrics, figures and a Markdown summary of one recorded session.

See :mod:`gear_loop.report` for what is computed and how the topics are
aligned sample by sample.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from gear_loop.cli.recorded import add_recording_arguments, recorded_session
from gear_sim.cli.common import UsageError, add_figures_argument, output_dir, parse_control_on, positive_float
from gear_sim.cli.gearargs import add_sampling_argument, sampling_lines

DESCRIPTION = ("Report on one recorded session (MCAP): metrics of the uncontrolled and the controlled segment "
               "(RMS, peak-to-peak and mean of u, time in mesh, separations, back-side impacts, control "
               "effort, estimation errors |z_i - x_i|, reductions controlled vs uncontrolled), figures (time "
               "history, phase diagram, Poincaré section, segments, observer against truth, loop latency) as "
               "PNG with their numbers, and report.md.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", metavar="SESSION.mcap", help="a finished recording (a .part: run 'gear-sim recover' first)")
    add_recording_arguments(p, omega_help="mesh frequency ω of the plant, for the Poincaré section T = 2π/ω and "
                                          "the band (default: from the session's scenario)",
                            settle_help="time units skipped at the start of each segment before its metrics "
                                        "window (default: half of the segment)")
    p.add_argument("--control-on", default=None, metavar="T",
                   help="simulation time the control switched on, or 'never' (default: from the scenario, else "
                        "the first non-zero control)")
    p.add_argument("--span", type=positive_float("--span"), default=40.0,
                   help="time units shown in the zoomed figures (default 40)")
    add_sampling_argument(p, "the session's h")
    p.add_argument("--out", default=None, help="output folder (default: <session folder>/report)")
    add_figures_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _remove_what_this_run_made(out: Path, created: Path | None, before: set[Path]) -> None:
    """After a failed report: remove the outermost folder this run created, or else the entries of ``out``
    that were not there before (a folder that existed before is never removed)."""
    try:
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
            return
        for entry in out.iterdir():
            if entry not in before:
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)
    except OSError:
        pass


def run(args: argparse.Namespace) -> int:
    from gear_loop.errors import ReportError
    from gear_loop.report.make import make_report

    session = recorded_session(args)
    on = parse_control_on(args.control_on)
    if args.gear is not None:
        sampling_lines(args.gear, 0.01, [])  # a bad gear file is bad input: before any file is written
    target = Path(args.out or session.parent / "report")
    created = next((p for p in reversed((target, *target.parents)) if not p.exists()), None)  # by output_dir
    before = set(target.iterdir()) if created is None and target.is_dir() else set()
    out = output_dir(target)
    log = (lambda s: None) if args.quiet else (lambda s: print(f"report: {s}", file=sys.stderr, flush=True))
    try:
        rep = make_report(session, out, omega=args.omega, settle=args.settle, control_on_time=on,
                          namespace=args.namespace, scenario_path=args.scenario, span=args.span, log=log,
                          figures=args.figures)
    except BaseException as exc:
        _remove_what_this_run_made(out, created, before)
        if isinstance(exc, ReportError):
            raise UsageError(str(exc)) from None
        raise
    for line in rep.summary_lines():
        print(line)
    physical = sampling_lines(args.gear, rep.samples.h, [rep.metrics.plant_params.omega])
    for line in physical:
        print(line)
    if physical:
        with open(rep.files["summary"], "a") as fh:
            fh.write("\n## Physical time\n\n" + "".join(f"- {line.strip()}\n" for line in physical))
    print(f"wrote {len(rep.files)} files to {out}: " + ", ".join(f.name for f in rep.files.values()))
    return 0
