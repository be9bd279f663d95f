"""``gear-adrc robustness``: seeded Monte Carlo of one controller in every band (mismatch, noise, delay, clamp)."""
from __future__ import annotations

import argparse

from gear_adrc.cli.table import add_loop_arguments, design_problem, loop_settings, progress_bar
from gear_adrc.plotting import plot_histograms
from gear_adrc.robustness import MISMATCH_PARAMS, SUMMARY_METRICS, format_summary, monte_carlo
from gear_sim.cli.common import add_figures_argument, name_value, number, positive_int
from gear_sim.execution import add_backend_arguments, backend_from_args

DESCRIPTION = ("Monte Carlo robustness: N seeded closed loops per band, the plant's xi, fav, k1, fe drawn "
               "within +-fractions of nominal (the observer keeps its model), a noise seed and a random extra "
               "delay per run, with the given noise std and actuator limit. Prints per band the probability of "
               "staying in mesh, the distribution of the peak-to-peak reduction and the worst case with its "
               "draw; writes robustness.csv/.npz/.json and histograms.png. The same seed gives the same "
               "numbers whatever the backend or worker count.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("Monte Carlo")
    g.add_argument("--runs", type=positive_int("--runs"), default=200, help="runs per band (default %(default)s)")
    g.add_argument("--seed", type=positive_int("--seed", 0), default=0, help="seed of the draws (default 0)")
    g.add_argument("--mismatch", action="append", type=name_value, default=[], metavar="NAME=FRACTION",
                   help="relative plant error drawn uniformly in +-FRACTION, NAME one of "
                        f"{' '.join(MISMATCH_PARAMS)} (default: xi=0.2 fav=0.2 k1=0.2 fe=0.1)")
    g.add_argument("--delay-max", type=positive_int("--delay-max", 0), default=0,
                   help="extra delay drawn uniformly from 0 .. N samples, on top of --delay (default 0)")
    add_loop_arguments(p, duration=300.0, control_on=0.0,
                       settle_help="metrics over t >= T (default: control-on time + 100)")
    add_backend_arguments(p)
    add_figures_argument(p)


def parse_mismatch(items: list[tuple[str, str]]) -> dict[str, float]:
    """The fractions of ``--mismatch NAME=FRACTION`` (default xi=0.2 fav=0.2 k1=0.2 fe=0.1)."""
    if not items:
        return dict(xi=0.2, fav=0.2, k1=0.2, fe=0.1)
    return {name: number("--mismatch", name, text, "the fraction ") for name, text in items}


def run(args: argparse.Namespace) -> int:
    mismatch = parse_mismatch(args.mismatch)
    s = loop_settings(args, default_out="results/adrc_robustness")
    backend = backend_from_args(args)
    problem = design_problem(s, backend)
    base = problem.base
    total = args.runs * len(s.omegas)
    print(f"robustness: {args.runs} runs x {len(s.omegas)} bands = {total} closed loops of {s.n_samples} samples, "
          f"seed {args.seed}, mismatch {' '.join(f'{k}=±{100 * v:g}%' for k, v in mismatch.items())}, "
          f"noise std {base.noise_std:g}, delay {base.delay}+U(0..{args.delay_max}), actuator limit "
          f"{base.actuator_limit:g}; observer {s.config.observer}; on {backend.describe()}")
    with progress_bar(args, total, "robustness") as bar:
        r = monte_carlo(problem, args.runs, args.seed, mismatch=mismatch, delay_max=args.delay_max,
                        omegas=s.omegas, progress=None if bar is None else bar.update)
    print(format_summary(r))
    labels = {"ptp_reduction": "peak-to-peak reduction", "mesh_fraction": "time in mesh", "v_rms": "v RMS",
              "u_min": "min u (mesh: > 1)", "err_max_3": "max |z3 - x3|", "err_rms_3": "RMS z3 - x3",
              "separations": "tooth separations"}
    paths = [r.save_csv(s.out / "robustness.csv"), r.save_npz(s.out / "robustness.npz"),
             r.save_json(s.out / "robustness.json")]
    if args.figures:
        paths.append(plot_histograms({n: r.metrics[n] for n in SUMMARY_METRICS}, s.out / "histograms.png",
                             title=f"{args.runs} Monte Carlo runs per band, seed {args.seed}", labels=labels,
                             bands=sorted(set(r.band.tolist())), band_index=r.band))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
