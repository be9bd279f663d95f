"""``gear-adrc evaluate SESSION.mcap``: re-run a differently tuned observer on a recorded session.

Feeds the recorded measurements y_k and the applied control to a fresh
controller with the recorded configuration changed by ``--set`` /
``--observer`` / ``--config``, and compares its estimates (and those of the
recorded controller, and of a re-run with the recorded gains as a check)
with the recorded truth x1, x2, x3.  Prints a table, writes
``evaluation.json``, ``evaluation.npz`` and ``evaluation.png``.
"""
from __future__ import annotations

import argparse

import numpy as np

from gear_adrc.cli.table import controller_changes
from gear_adrc.config import ConfigError
from gear_loop.cli.recorded import add_recording_arguments, recorded_session
from gear_sim import contract as C
from gear_sim.cli.common import UsageError, name_value, output_dir, positive_float

DESCRIPTION = ("Re-run a differently tuned observer/controller offline on a recorded session's measurements "
               f"({C.DISPLACEMENT.resolve()}, with the applied control from {C.PLANT_STATE.resolve()}) and "
               "compare its estimates and those of the recorded controller with the recorded truth "
               f"({C.PLANT_STATE.resolve()} x1, x2, x3): table on stdout, evaluation.json/.npz/.png in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", metavar="SESSION.mcap", help="a recorded session (from gear-sim session or gear-record)")
    c = p.add_argument_group("the re-tuned controller (changes to the recorded configuration)")
    c.add_argument("--observer", choices=("han", "linear", "plain"), default=None,
                   help="observer of the re-tuned controller (default: the recorded one)")
    c.add_argument("--set", dest="ctl_sets", action="append", type=name_value, default=[], metavar="NAME=VALUE",
                   help="controller parameter to change, e.g. --set beta3=7e4 (repeatable; see docs/adrc.md)")
    c.add_argument("--config", default=None, metavar="YAML",
                   help="parameters to change from a YAML mapping (plain or a ROS parameter file); "
                        "--observer/--set override it")
    s = p.add_argument_group("the recording")
    add_recording_arguments(s, omega_help="mesh frequency of the plant (default: from the session's scenario)",
                            settle_help="time units skipped at the start of each segment for the segment "
                                        "windows (default: half of the segment)")
    s.add_argument("--feed", choices=("applied", "commanded"), default="applied",
                   help="control passed to the observer as v_applied: the plant's applied v (default) or the "
                        "recorded controller's own previous output")
    o = p.add_argument_group("output")
    o.add_argument("--out", default=None, help="output folder (default: <session folder>/evaluation)")
    o.add_argument("--span", type=positive_float("--span"), default=20.0,
                   help="time units shown in the estimates panel (default 20)")


def run(args: argparse.Namespace) -> int:
    from gear_loop.errors import ReportError
    from gear_loop.evaluate import EvaluationError, evaluate_recording, plot_evaluation

    session = recorded_session(args)
    changes = controller_changes(args)
    out = output_dir(args.out or session.parent / "evaluation")
    try:
        ev = evaluate_recording(session, changes, omega=args.omega, feed=args.feed, settle=args.settle,
                                namespace=args.namespace, scenario_path=args.scenario)
    except ConfigError as exc:
        raise UsageError(f"re-tuned controller: {exc}") from None
    except (ReportError, EvaluationError) as exc:
        raise UsageError(str(exc)) from None
    rec, cand = ev.runs[0].config, ev.runs[-1].config
    print(f"session {session}: {ev.meta['samples']} samples (h = {ev.meta['h']:g}), omega = "
          f"{ev.plant_params.omega:g}; control fed to the observers: {ev.feed}")
    if not changes:
        print("note: no change given (--set/--observer/--config): the re-tuned controller is the recorded one")
    else:
        print("re-tuned: " + ", ".join(f"{k} = {getattr(rec, k)!r} -> {getattr(cand, k)!r}" for k in changes))
    print(ev.format_table())
    d = ev.reproduction_max_abs
    print(f"re-run with the recorded gains against the recorded estimates: max |dz1|, |dz2|, |dz3| = "
          f"{d[0]:.3g}, {d[1]:.3g}, {d[2]:.3g}")
    if ev.meta.get("controller_missed"):
        print(f"note: the recorded controller never received {ev.meta['controller_missed']} measurements "
              f"(it fell behind the loop topic's history); the re-runs skip them as it did")
    n_rec = int(ev.reconstructed.sum())
    n_x1 = ev.meta.get("measurements_taken_from_x1", 0)
    if n_x1:
        print(f"note: {n_x1} measurements missing from the recording were taken from the recorded x1 "
              f"(noise-free session: y = x1 exactly)")
    if n_rec:
        e = ev.reproduction_before(ev.exact_until)
        print(f"note: {n_rec} samples lost both their measurement and their truth in the recording; their y was "
              f"interpolated (cubic Hermite on x1, x2), the first at t = {ev.exact_until:g}; before it the "
              f"re-run matches the recorded estimates to max |dz| = {e[0]:.3g}, {e[1]:.3g}, {e[2]:.3g}")
    elif not ev.meta.get("noise_free", True) and int(np.count_nonzero(~np.isfinite(ev.runs[1].z1))) > 0:
        print("note: measurements missing from the recording (noisy session) were skipped by the re-runs")
    print("columns: e_i = |z_i - x_i| with z_i aligned to the time it estimates (t_{k+1}); e3_rel = e3_max / "
          "max|x3|; v_rms = RMS of the control that estimator would command (not applied)")
    if ev.runs[-1].diverged_at is not None:
        print(f"warning: the re-tuned observer diverged at t = {ev.runs[-1].diverged_at:g}")
    j = ev.save_json(out / "evaluation.json")
    z = ev.save_npz(out / "evaluation.npz")
    png = plot_evaluation(ev, out / "evaluation.png", span=args.span)
    print(f"wrote {j}, {z} and {png}")
    return 0
