"""``gear-sim physical``: dimensionless parameters, ω0 and the time scale from physical quantities."""
from __future__ import annotations

import argparse
import json

from gear_sim.cli.common import UsageError
from gear_sim.cli.gearargs import add_gear_arguments, gear_context
from gear_sim.params import from_physical

DESCRIPTION = ("Convert physical gear pair quantities (SI units), or a gear file (--gear FILE, docs/units.md), "
               "to the dimensionless model: prints xi, k1, fe, fav, omega, the natural frequency omega0 "
               "[rad/s] and the time scale 1/omega0 [s] (with --gear also the mesh frequency and the speed of "
               "the primary resonance).")
FIELDS = (("Ip", "drive gear inertia [kg m^2]"), ("Ig", "driven gear inertia [kg m^2]"),
          ("Rp", "drive base radius [m]"), ("Rg", "driven base radius [m]"),
          ("k0", "mean mesh stiffness [N/m]"), ("k1", "mesh stiffness fluctuation [N/m]"),
          ("C", "mesh damping [N s/m]"), ("b", "half backlash [m] (2b total)"),
          ("em", "transmission error amplitude [m]"), ("Tp", "input torque [N m]"),
          ("Tg", "load torque [N m]"), ("omega_h", "mesh frequency [rad/s]"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    for name, help_ in FIELDS:
        p.add_argument(f"--{name}", type=float, default=None, help=help_ + " (all required without --gear)")
    add_gear_arguments(p, axes=False)
    p.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    gear = gear_context(args)
    given = [f"--{name}" for name, _ in FIELDS if getattr(args, name) is not None]
    if gear is not None:
        if given:
            raise UsageError(f"give either --gear FILE or the quantities, not both (got --gear and {given[0]})")
        nd = gear.pair.scales_at(gear.rpm, gear.torque_Nm, gear.backlash_um)
        extra = {"mesh_frequency_hz": gear.pair.mesh_frequency_hz(gear.rpm),
                 "natural_frequency_hz": gear.pair.natural_frequency_hz, "resonance_rpm": gear.pair.resonance_rpm,
                 "speed_rpm": gear.rpm, "torque_Nm": gear.torque_Nm, "backlash_um": gear.backlash_um}
        extra |= {f"{kind}_table": t.path for kind, t in (("stiffness", gear.pair.stiffness_table),
                                                           ("ste", gear.pair.ste_table)) if t is not None}
    else:
        missing = [f"--{name}" for name, _ in FIELDS if getattr(args, name) is None]
        if missing:
            raise UsageError(f"missing {' '.join(missing)} (or give --gear FILE)")
        nd = from_physical(**{name: getattr(args, name) for name, _ in FIELDS})
        extra = {}
    out = nd.params.to_dict() | {"omega0": nd.omega0, "time_scale_s": nd.time_scale,
                                 "equivalent_mass_kg": nd.equivalent_mass, "mean_force_N": nd.mean_force} | extra
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>20} = {v:.6g}" if not isinstance(v, str) else f"{k:>20} = {v}")
    return 0
