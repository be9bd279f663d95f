"""``gear-adrc observer-figure``: Fig. 9, the observer's estimates against the truth in each band."""
from __future__ import annotations

import argparse
from dataclasses import replace

from gear_adrc.cli.table import add_loop_arguments, loop_settings, run_loops, run_meta
from gear_adrc.closed_loop import COLUMNS
from gear_adrc.metrics import save_csv, save_json
from gear_adrc.plotting import plot_observer_figure
from gear_sim.cli.common import positive_float

DESCRIPTION = ("Fig. 9: run the observer on the gear pair at each omega (default the five bands, "
               "uncontrolled motion) and plot z1, z2, z3 against the true x1, x2, x3 over the last "
               "--window time units. Writes fig9_observer.png, observer_metrics.json/.csv (maximum and "
               "RMS estimation errors) and one observer_omega_<w>.npz (all samples) plus "
               "observer_omega_<w>.csv (the plotted window) per omega in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_loop_arguments(p, duration=200.0, control_on=None,
                       settle_help="error statistics over t >= T (default 100)")
    p.add_argument("--window", type=positive_float("--window"), default=40.0,
                   help="time shown at the end of each run (default 40)")


def run(args: argparse.Namespace) -> int:
    s = loop_settings(args, default_out="results/adrc_observer")
    runs = run_loops(s, args, "observer runs")
    shown = [r.controlled for r in runs]   # the run as asked (control never on by default)
    ms = [r.metrics for r in runs]
    png = plot_observer_figure(shown, s.out / "fig9_observer.png", window=min(args.window, s.n_samples * s.config.h))
    print(f"{'omega':>6} {'band':>4}  {'max|e1|':>9} {'max|e2|':>9} {'max|e3|':>9} {'rms e3':>9} {'max|x3|':>8} {'e3/x3':>7}")
    for r, m in zip(shown, ms):
        stem = f"observer_omega_{r.plant_params.omega:g}"
        r.save_npz(s.out / f"{stem}.npz")
        w = r.t >= r.t[-1] - args.window - 1e-9
        replace(r, **{k: getattr(r, k)[w] for k in COLUMNS}).save_csv(s.out / f"{stem}.csv")
        print(f"{m.omega:6.2f} {m.band:4d}  {m.err_max[0]:9.2e} {m.err_max[1]:9.2e} {m.err_max[2]:9.2e} "
              f"{m.err_rms[2]:9.2e} {m.x3_max_abs:8.3f} {100 * m.x3_err_max_rel:6.1f}%")
    save_json(ms, s.out / "observer_metrics.json", **run_meta(s))
    save_csv(ms, s.out / "observer_metrics.csv")
    print("estimates aligned to the time they estimate (z after the update with y_k refers to t_k + h)")
    print(f"wrote {png}, observer_metrics.json/.csv and per-omega NPZ/CSV in {s.out}")
    return 0
