"""``gear-adrc speed-sweep --controlled CONFIG``: ``gear-sim speed-sweep`` with the ADRC loop closed, overlaid."""
from __future__ import annotations

import argparse
import time

import numpy as np

from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.speed_sweep import controlled_run
from gear_sim.cli import speed_sweep as open_loop
from gear_sim.cli.common import UsageError, positive_int

DESCRIPTION = ("The run-up / run-down speed sweep of 'gear-sim speed-sweep' (the same options), and over the "
               "same speeds the closed loop of the controller in --controlled CONFIG (one batched lane per "
               "speed, the control on from the start), overlaid in the figure and added to the table as "
               "direction 'controlled', with its dynamic factor from the same mesh force as the open loop's.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    open_loop.add_arguments(p)
    p.add_argument("--controlled", required=True, metavar="CONFIG",
                   help="controller parameters (YAML mapping or ROS parameter file, as gear-adrc table --config)")
    p.add_argument("--loop-settle", type=positive_int("--loop-settle"), default=30,
                   help="closed loop: forcing periods (of the lowest speed) before the window (default 30)")
    p.add_argument("--loop-record", type=positive_int("--loop-record"), default=20,
                   help="closed loop: forcing periods (of the lowest speed) in the window (default 20)")


def run(args: argparse.Namespace) -> int:
    from gear_adrc.cli.table import _load_yaml  # the one reader of controller YAML files
    try:
        config = ControllerConfig.from_mapping(_load_yaml(args.controlled))
    except ConfigError as exc:
        raise UsageError(f"--controlled {args.controlled}: {exc}") from None
    if args.system != "gear_pair":
        raise UsageError(f"--controlled: the controller drives the gear pair, not --system {args.system}")
    r, ph, out = open_loop.compute(args)
    t0 = time.monotonic()
    run_, batch = controlled_run(r, config, n_settle=args.loop_settle, n_record=args.loop_record)
    wall = time.monotonic() - t0
    lanes = len(batch)
    print(f"closed loop: {lanes} lanes x {batch.n_samples:,} samples in {wall:.2f} s "
          f"({wall / (lanes * batch.n_samples) * 1e9:.0f} ns per sample per lane); "
          f"{int(batch.in_mesh.sum())} of {lanes} speeds stay in mesh, {int(batch.diverged.sum())} diverged")
    open_loop.write(args, r, ph, out, overlay=run_, label="ADRC on",
                    extra=dict(controlled=dict(config=args.controlled, lanes=lanes, n_samples=batch.n_samples,
                                               wall_s=wall, in_mesh=int(batch.in_mesh.sum()),
                                               diverged=int(batch.diverged.sum()),
                                               dynamic_factor=[float(k) for k in run_.dynamic_factor],
                                               dynamic_factor_max=float(np.nanmax(run_.dynamic_factor))
                                               if np.isfinite(run_.dynamic_factor).any() else None)))
    return 0
