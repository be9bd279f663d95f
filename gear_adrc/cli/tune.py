"""``gear-adrc tune``: gains meeting the targets in all five bands (differential evolution over batched loops)."""
from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

from gear_adrc.cli.table import progress_bar
from gear_adrc.closed_loop import BAND_OMEGAS
from gear_adrc.config import ControllerConfig
from gear_adrc.plotting import plot_tradeoff
from gear_adrc.tune import DEFAULT_PROBLEM, Targets, tune, tuned_yaml
from gear_sim.analysis.table import Column, write_table
from gear_sim.cli.common import UsageError, add_figures_argument, output_dir, positive_float, positive_int
from gear_sim.cli.gearargs import add_sampling_argument, sampling_lines
from gear_sim.execution import add_backend_arguments, backend_from_args

DESCRIPTION = ("Find observer gains (han: beta1 beta2 beta3, with --tune-fal also alpha delta1 delta2; linear: "
               "omega_o) that meet in all five bands at once: teeth in mesh, peak-to-peak reduction >= "
               "--reduction, noise amplification (RMS of the noise-driven v per unit noise std at --probe-noise-std) "
               "<= --noise-bound, and in mesh with --delay samples of delay. scipy differential_evolution, the "
               "population evaluated as one batch of compiled closed loops; deterministic for --seed. The winner "
               "is re-checked with the Python simulate. Writes tuned.yaml (a controller parameter file), "
               "tune.json, tradeoff.png/.csv. Exit 1 if no gain set meets the targets (the best one is printed).")


def add_arguments(p: argparse.ArgumentParser) -> None:
    t = p.add_argument_group("targets")
    t.add_argument("--reduction", type=float, default=Targets.reduction,
                   help=f"peak-to-peak reduction in every band (default {Targets.reduction:g})")
    t.add_argument("--probe-noise-std", type=float, default=Targets.probe_noise_std,
                   help=f"noise std of the amplification test (default {Targets.probe_noise_std:g})")
    t.add_argument("--noise-bound", type=float, default=Targets.noise_bound,
                   help="bound on the noise amplification (default 2500; the paper's gains: about 1540)")
    t.add_argument("--delay", type=int, default=Targets.delay,
                   help=f"delay margin: samples of delay that keep the mesh (default {Targets.delay})")
    s = p.add_argument_group("search")
    s.add_argument("--observer", choices=("han", "linear"), default=None,
                   help=f"the observer whose gains are tuned (default {ControllerConfig().observer})")
    s.add_argument("--tune-fal", action="store_true", help="han: also tune alpha (alpha1 = alpha2), delta1, delta2")
    s.add_argument("--seed", type=positive_int("--seed", 0), default=0)
    s.add_argument("--popsize", type=positive_int("--popsize", 2), default=10, help="DE population per parameter")
    s.add_argument("--maxiter", type=positive_int("--maxiter"), default=25, help="DE generations (default 25)")
    s.add_argument("--duration", type=positive_float("--duration"), default=200.0,
                   help="simulated time per run (default 200)")
    s.add_argument("--settle", type=float, default=100.0, help="metrics over t >= T (default 100)")
    o = p.add_argument_group("output")
    o.add_argument("--out", default="results/adrc_tune")
    add_sampling_argument(o, "the tuned h (in each band)")
    o.add_argument("--quiet", action="store_true")
    add_figures_argument(o)
    add_backend_arguments(p)


def _table(bands, title: str) -> str:
    lines = [title, f"  {'omega':>5} {'in mesh':>7} {'reduction':>9} {'noise amp':>9} {'delay ok':>8} {'v_rms':>6} "
                    f"{'u_min':>6}"]
    for b in bands:
        lines.append(f"  {b.omega:>5.2f} {str(b.in_mesh):>7} {100 * b.ptp_reduction:>8.1f}% "
                     f"{b.noise_amplification:>9.1f} {str(b.delay_in_mesh):>8} {b.v_rms:>6.3f} {b.u_min:>6.3f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if not args.probe_noise_std > 0:
        raise UsageError(f"--probe-noise-std must be > 0 (the noise amplification needs noise), got {args.probe_noise_std:g}")
    if not 0 < args.reduction < 1:
        raise UsageError(f"--reduction must be > 0 and < 1, got {args.reduction:g}")
    if not args.noise_bound > 0:
        raise UsageError(f"--noise-bound must be > 0, got {args.noise_bound:g}")
    if args.delay < 0:
        raise UsageError(f"--delay must be >= 0 samples, got {args.delay}")
    if not 0 <= args.settle < args.duration:
        raise UsageError(f"--settle must be >= 0 and < --duration = {args.duration:g}, got {args.settle:g}")
    if args.tune_fal and args.observer != "han":
        raise UsageError("--tune-fal is for --observer han (the linear observer has no fal)")
    sampling_lines(args.gear, 0.01, [])  # a bad gear file is bad input: before the search
    targets = Targets(args.reduction, args.probe_noise_std, args.noise_bound, args.delay)
    backend = backend_from_args(args)
    out = output_dir(args.out)
    n_par = 6 if args.tune_fal else 3 if args.observer == "han" else 1
    total = args.popsize * n_par * (args.maxiter + 1)
    print(f"tune {args.observer} gains for the five bands: in mesh, reduction >= {100 * args.reduction:g} %, noise "
          f"amplification <= {args.noise_bound:g} at noise std {args.probe_noise_std:g}, in mesh with {args.delay} "
          f"samples of delay; DE seed {args.seed}, population {args.popsize * n_par}, up to {args.maxiter} "
          f"generations; on {backend.describe()}")
    with progress_bar(args, total, "tune (gain sets)") as bar:
        problem = replace(DEFAULT_PROBLEM, duration=args.duration, settle_time=args.settle, backend=backend)
        r = tune(targets, problem, observer=args.observer, tune_fal=args.tune_fal, seed=args.seed,
                 popsize=args.popsize, maxiter=args.maxiter, omegas=BAND_OMEGAS,
                 progress=None if bar is None else bar.update)
    c = r.config
    gains = (f"beta1 = {c.beta1:.6g}, beta2 = {c.beta2:.6g}, beta3 = {c.beta3:.6g}"
             + (f", alpha = {c.alpha1:.4g}, delta1 = {c.delta1:.4g}, delta2 = {c.delta2:.4g}" if args.tune_fal else "")
             if c.observer == "han" else f"omega_o = {c.omega_o:.6g}")
    print(f"{'TUNED' if r.feasible else 'BEST FOUND (targets not met)'}: {c.observer}: {gains} "
          f"({r.evaluations} gain sets evaluated)")
    for line in sampling_lines(args.gear, c.h, BAND_OMEGAS):
        print(line)
    print(_table(r.bands, "per band, batched loop:"))
    print(_table(r.recheck, "per band, re-checked with simulate:"))
    h = r.history
    ok = h["valid"]
    others = ok & h["all_mesh"] & h["delay_ok"] & (h["noise_amp"] <= args.noise_bound)
    worst = min(r.recheck, key=lambda b: b.ptp_reduction)
    if args.figures:
        plot_tradeoff(h["noise_amp"], h["worst_reduction"], out / "tradeoff.png", feasible=others,
                      best=(max(b.noise_amplification for b in r.recheck), worst.ptp_reduction),
                      noise_bound=args.noise_bound, reduction_target=args.reduction,
                      title=f"gear-adrc tune ({c.observer}): every evaluated gain set, worst of the five bands")
    x = np.asarray(r.history_x, dtype=np.float64).reshape(len(h["score"]), len(r.meta["space"]))
    write_table(out / "tradeoff", [Column(f"x_{n}", x[:, j].tolist()) for j, n in enumerate(r.meta["space"])]
                + [Column(k, np.asarray(h[k], dtype=np.float64).tolist()) for k in ("noise_amp", "worst_reduction")]
                + [Column(k, np.asarray(h[k], dtype=np.int64), "d") for k in ("all_mesh", "delay_ok", "feasible")]
                + [Column("score", np.asarray(h["score"], dtype=np.float64).tolist())])
    doc = dict(feasible=r.feasible, recheck_feasible=r.recheck_feasible, controller=c.to_dict(),
               targets=dict(reduction=args.reduction, probe_noise_std=args.probe_noise_std, noise_bound=args.noise_bound,
                            delay=args.delay),
               bands=[b.__dict__ for b in r.bands], recheck=[b.__dict__ for b in r.recheck],
               evaluations=r.evaluations, message=r.message, **r.meta)
    (out / "tune.json").write_text(json.dumps(doc, indent=2, default=lambda o: o.item() if hasattr(o, "item") else str(o)) + "\n")
    (out / "tuned.yaml").write_text(tuned_yaml(r, comment=f"seed {args.seed}, targets met: {r.recheck_feasible}"))
    print(f"wrote {out / 'tuned.yaml'}, tune.json, {'tradeoff.png, ' if args.figures else ''}tradeoff.csv")
    if not (r.feasible and r.recheck_feasible):
        print("no gain set found meets every target in every band" if not r.feasible else
              "the batched loop's winner fails a target when re-run through simulate")
        return 1
    return 0
