"""``gear-sim response``: time history, phase diagram, Poincaré section and spectrum (Figs. 4-8)."""
from __future__ import annotations

import argparse

import numpy as np

from gear_sim.analysis.catalog import get_system
from gear_sim.analysis.response import REPRESENTATIVE_OMEGAS, representative_responses
from gear_sim.analysis.table import write_rows
from gear_sim.cli.common import UsageError, output_dir, positive_int
from gear_sim.cli.gearargs import add_gear_arguments, gear_context
from gear_sim.cli.sweepargs import (add_output_arguments, add_system_arguments, progress_for, resolve_system,
                                   write_json)
from gear_sim.params import GearParams, ParameterError
from gear_sim.plotting import plot_responses

DESCRIPTION = ("Steady response at one or more values of omega (default: the paper's 0.5 0.8 1.0 1.2 1.4 "
               "1.6 1.75 1.8 2.0): time history, phase diagram (u, u'), stroboscopic Poincaré section "
               "and amplitude spectrum. Writes response_omega_<w>.png/.npz per value, responses.png "
               "and responses.csv (or .parquet) in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_system_arguments(p)
    p.add_argument("--omega", type=float, nargs="+", default=list(REPRESENTATIVE_OMEGAS),
                   help="forcing frequencies (default: the paper's representative values)")
    p.add_argument("--periods", type=positive_int("--periods"), default=100,
                   help="periods recorded after the transient (default 100)")
    add_gear_arguments(p)
    add_output_arguments(p, "results/response", backend=False)


def run(args: argparse.Namespace) -> int:
    try:
        name = get_system(args.system).name
    except ParameterError:
        name = args.system  # resolve_system names the error
    gear = gear_context(args, name, rpm_list=True)
    system, base = resolve_system(args)
    if gear is not None and args.rpm:
        args.omega = [float(gear.pair.omega_at(n)) for n in args.rpm]
    for w in args.omega:
        if not w > 0:
            raise UsageError(f"--omega must be > 0, got {w:g}")
    out = output_dir(args.out)
    cb = progress_for(args, len(args.omega), "responses")
    rs = representative_responses(system, args.omega, base=base, x0=args.x0,
                                  steps_per_period=args.steps_per_period, n_transient=args.transient,
                                  n_periods=args.periods, progress=cb)
    rows, pngs = [], []
    for r in rs:
        stem = f"response_{system.frequency_param}_{r.omega:.4g}"
        r.save_npz(out / f"{stem}.npz")
        pngs.append(out / f"{stem}.png")
        rows.append(dict(omega=r.omega, motion=r.motion.label, lambda1=float(r.exponents[0]),
                         lambda2=float(r.exponents[1]), u_min=float(r.x[:, 0].min()),
                         u_max=float(r.x[:, 0].max()), u_rms=float((r.x[:, 0] ** 2).mean() ** 0.5)))
        if gear is not None:
            rows[-1] |= physical_row(gear, r, system)
    if args.figures:
        plot_responses(rs, out / "responses.png", each=pngs)
    write_rows(out / "responses", rows, args.format)
    write_json(out / "responses.json", rows if gear is None else dict(responses=rows, gear=gear.describe()))
    print(f"{'omega':>6}  {'motion':<34} {'lambda1':>8} {'u min':>7} {'u max':>7}")
    for r in rows:
        print(f"{r['omega']:6.3f}  {r['motion']:<34} {r['lambda1']:+8.4f} {r['u_min']:7.3f} {r['u_max']:7.3f}")
    if gear is not None:
        print(f"{'rpm':>8}  {'f_m Hz':>8}  {'DTE rms um':>10}  {'DTE p-p um':>10}  {'K_v':>6}")
        for r in rows:
            print(f"{r['speed_rpm']:8.0f}  {r['mesh_frequency_hz']:8.1f}  {r['dte_rms_um']:10.3f}  "
                  f"{r['dte_pp_um']:10.3f}  {r['dynamic_factor']:6.3f}")
    print(f"wrote {str(out / 'responses.png') + ' and one PNG/NPZ' if args.figures else 'one NPZ'} per omega in {out}")
    return 0


def physical_row(gear, r, system) -> dict[str, float]:
    """A steady response in physical units: speed, mesh frequency, DTE [µm], peak mesh force [N], K_v."""
    named = {k: float(v) for k, v in zip(r.param_names, r.params)}
    kappa = None
    if "k_scale" in named:  # driven by mesh tables: k(θ)/k0 is the system's first forcing channel
        pt = tuple(float(v) for v in r.params)
        kappa = np.array([system.forcing(float(t), pt)[0] for t in r.t])
        named = {k: named[k] for k in ("xi", "fav", "omega")} | dict(k1=0.0, fe=0.0)
    p = GearParams(**named)
    dte = gear.pair.dte_um(r.x[:, 0], gear.backlash_um)
    force = gear.pair.mesh_force_N(r.x[:, 0], r.x[:, 1], r.t, p, gear.backlash_um, kappa)
    return dict(speed_rpm=float(gear.pair.rpm_at(r.omega)), mesh_frequency_hz=float(gear.pair.hz_at(r.omega)),
                dte_rms_um=float(np.sqrt(np.mean(dte ** 2))), dte_pp_um=float(np.ptp(dte)),
                mesh_force_max_N=float(np.max(np.abs(force))),
                dynamic_factor=gear.pair.dynamic_factor(r.x[:, 0], r.x[:, 1], r.t, p, gear.backlash_um, kappa))
