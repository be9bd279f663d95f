"""``gear-adrc control-figure``: Fig. 10, controlled against uncontrolled response in each band."""
from __future__ import annotations

import argparse

from gear_adrc.cli.table import add_loop_arguments, loop_settings, print_claims, run_loops, run_meta
from gear_adrc.metrics import format_table, save_csv, save_json
from gear_adrc.plotting import plot_control_figure
from gear_sim.cli.common import positive_float

DESCRIPTION = ("Fig. 10: at each omega (default the five bands) run the gear pair once with the control "
               "switched on at --control-on (uncontrolled, then controlled motion) and once without "
               "control, and plot both with one set of gains. Writes fig10_control.png, "
               "control_metrics.json/.csv and control_omega_<w>.npz (both runs) in --out, and prints "
               "the metrics table.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_loop_arguments(p, duration=450.0, control_on=100.0,
                       settle_help="metrics over t >= T (default: control-on time + 150; with ξ = 0.06 the "
                                   "switch-on transient decays as exp(-0.06 t))")
    p.add_argument("--window", type=positive_float("--window"), default=40.0,
                   help="time shown in the zoomed column (default 40)")


def run(args: argparse.Namespace) -> int:
    s = loop_settings(args, default_out="results/adrc_control", settle_after_on=150.0)
    runs = run_loops(s, args, "control runs")
    png = plot_control_figure(runs, s.out / "fig10_control.png", window=min(args.window, s.n_samples * s.config.h))
    for r in runs:
        stem = f"control_omega_{r.omega:g}"
        r.controlled.save_npz(s.out / f"{stem}.npz")
        r.baseline.save_npz(s.out / f"{stem}_uncontrolled.npz")
    ms = [r.metrics for r in runs]
    print(format_table(ms))
    save_json(ms, s.out / "control_metrics.json", **run_meta(s), claims=print_claims(runs))
    save_csv(ms, s.out / "control_metrics.csv")
    print(f"wrote {png}, control_metrics.json/.csv and per-omega NPZ in {s.out}")
    return 0
