"""``gear-adrc table``: the five representative ω with one set of gains, metrics table (+ JSON/CSV).

Also home of the options shared by ``observer-figure`` and ``control-figure``
(:func:`add_loop_arguments`, :func:`loop_settings`).
"""
from __future__ import annotations

import argparse
import math
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Optional

from gear_adrc.closed_loop import BAND_OMEGAS
from gear_adrc.config import PARAMETERS, ConfigError, ControllerConfig
from gear_adrc.design import DesignPoint, Problem
from gear_adrc.metrics import BandRun, format_table, run_bands, save_csv, save_json
from gear_sim.cli.common import (Progress, UsageError, name_value, number, output_dir, parse_control_on,
                                 positive_float, positive_int)
from gear_sim.cli.gearargs import add_sampling_argument, sampling_lines
from gear_sim.params import GEAR_PARAMETERS, GearParams, ParameterError
from gear_sim.plant import PLANT_DEFAULTS
from gear_sim.spec import defaults_text

DESCRIPTION = ("Run the closed loop (plant + observer + control law, sampled as docs/model.md says) at the five "
               "representative omega values 0.5 0.8 1.4 1.6 2.0 with one set of gains (the paper's by "
               "default), each with and without control, and print the metrics after the settling time: "
               "peak-to-peak/RMS of u and their reduction, time in mesh, separations, back-side impacts, "
               "control effort, estimation errors. Writes metrics.json and metrics.csv in --out.")

_TYPES = {p.name: p.type for p in PARAMETERS}


def _controller_value(name: str, text: str) -> Any:
    typ = _TYPES.get(name)
    if typ is None:
        raise UsageError(f"--set {name}: unknown controller parameter; known: {sorted(_TYPES)}")
    if typ is bool:
        low = text.lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise UsageError(f"--set {name}: must be true or false, got {text!r}")
    return text if typ is str else number("--set", name, text)


def add_loop_arguments(p: argparse.ArgumentParser, *, duration: float, control_on: float | None,
                       settle_help: str, omegas: tuple[float, ...] = BAND_OMEGAS) -> None:
    """The options of the closed-loop verbs (plant, controller, run length, outputs)."""
    g = p.add_argument_group("run")
    g.add_argument("--omega", type=positive_float("--omega"), nargs="+", default=list(omegas),
                   help=f"mesh frequencies, one run each (default: {' '.join(f'{w:g}' for w in omegas)}"
                        f"{', bands 1-5' if tuple(omegas) == BAND_OMEGAS else ''})")
    g.add_argument("--duration", type=positive_float("--duration"), default=duration,
                   help=f"simulated time per run, dimensionless (default {duration:g}; h = 0.01 -> 100 samples per unit)")
    on_default = "never" if control_on is None else f"{control_on:g}"
    g.add_argument("--control-on", default=on_default, metavar="T",
                   help=f"time the control switches on, or 'never' (default {on_default})")
    g.add_argument("--settle", type=float, default=None, metavar="T", help=settle_help)
    x0 = (PLANT_DEFAULTS["initial_u"], PLANT_DEFAULTS["initial_du"])
    g.add_argument("--x0", type=float, nargs=2, default=x0, metavar=("U", "DU"),
                   help=f"initial plant state (default {x0[0]:g} {x0[1]:g}, the controlled rest point 1 + fav)")
    g.add_argument("--substeps", type=positive_int("--substeps"), default=PLANT_DEFAULTS["substeps"],
                   help="RK4 steps of the plant per sample (default %(default)s)")
    g.add_argument("--noise-std", type=float, default=PLANT_DEFAULTS["noise_std"],
                   help="measurement noise std, units of u (default %(default)g)")
    g.add_argument("--noise-seed", type=int, default=PLANT_DEFAULTS["noise_seed"],
                   help="seed of the measurement noise (default %(default)s)")
    g.add_argument("--actuator-limit", type=float, default=PLANT_DEFAULTS["actuator_limit"],
                   help="|v| clamp in the plant (default %(default)g)")
    g.add_argument("--delay", type=positive_int("--delay", 0), default=0,
                   help="extra transport delay of the control, in samples (default 0)")
    g.add_argument("--plant", dest="plant_sets", action="append", type=name_value, default=[],
                   metavar="NAME=VALUE", help="plant parameter other than omega, e.g. --plant fav=0.3 "
                   f"(defaults {defaults_text(GEAR_PARAMETERS, exclude=('omega',))}); the observer's model keeps its own xi, fav")
    c = p.add_argument_group("controller")
    c.add_argument("--observer", choices=("han", "linear", "plain"), default=None,
                   help="han: paper's model-assisted nonlinear ESO (default); linear: Gao bandwidth ESO; "
                        "plain: ESO without model + PD to the set point")
    c.add_argument("--set", dest="ctl_sets", action="append", type=name_value, default=[],
                   metavar="NAME=VALUE", help="controller parameter, e.g. --set beta3=6e4 --set omega_o=40 "
                   "(see docs/adrc.md for all)")
    c.add_argument("--config", default=None, metavar="YAML",
                   help="controller parameters from a YAML mapping (plain, or a ROS parameter file "
                        "'<node>: {ros__parameters: {...}}'); --observer/--set override it")
    o = p.add_argument_group("output")
    add_sampling_argument(o)
    o.add_argument("--out", default=None, help="output folder")
    o.add_argument("--quiet", action="store_true", help="no progress lines")


def _load_yaml(path: str) -> dict[str, Any]:
    import yaml
    try:
        with open(path) as fh:
            doc = yaml.safe_load(fh)
    except OSError as exc:
        raise UsageError(f"--config {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"--config {path}: not valid YAML ({exc})") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise UsageError(f"--config {path}: expected a mapping of controller parameters")
    # ROS parameter file: {node: {ros__parameters: {...}}}, one node's section, or the controller's
    # section of a file for both nodes (msg_configs/*.yaml: '/**/plant', '/**/controller')
    sections = {str(name).rsplit("/", 1)[-1]: inner for name, inner in doc.items()
                if isinstance(inner, dict) and "ros__parameters" in inner}
    if sections and len(sections) == len(doc):
        if len(sections) == 1:
            (inner,) = sections.values()
        elif "controller" in sections:
            inner = sections["controller"]
        else:
            raise UsageError(f"--config {path}: a parameter file of several nodes needs a 'controller' section, "
                             f"got {sorted(doc)}")
        doc = inner["ros__parameters"] or {}
    return dict(doc)


@dataclass
class LoopSettings:
    config: ControllerConfig
    plant: GearParams
    omegas: list[float]
    n_samples: int
    settle_time: float
    sim: dict[str, Any] = field(default_factory=dict)
    out: Path | None = None


def controller_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The controller parameters ``--config``, ``--set`` and ``--observer`` give (in that order of precedence)."""
    values: dict[str, Any] = _load_yaml(args.config) if args.config else {}
    for name, text in args.ctl_sets:
        values[name] = _controller_value(name, text)
    if args.observer:
        values["observer"] = args.observer
    return values


def loop_settings(args: argparse.Namespace, *, default_out: str, settle_after_on: float = 100.0) -> LoopSettings:
    """Validate the shared options into a :class:`LoopSettings` (UsageError naming the option)."""
    try:
        config = ControllerConfig.from_mapping(controller_changes(args))
    except ConfigError as exc:
        raise UsageError(f"controller: {exc}") from None
    plant_values: dict[str, float] = {}
    for name, text in args.plant_sets:
        if name not in ("xi", "k1", "fe", "fav"):
            raise UsageError(f"--plant {name}: unknown plant parameter; known: xi k1 fe fav (omega: use --omega)")
        plant_values[name] = number("--plant", name, text)
    try:
        plant = GearParams(**plant_values)
    except ParameterError as exc:
        raise UsageError(f"--plant: {exc}") from None
    on = parse_control_on(args.control_on)
    n = int(round(args.duration / config.h))
    if n < 2:
        raise UsageError(f"--duration {args.duration:g} is shorter than two samples (h = {config.h:g})")
    if args.settle is None:
        settle = (on if math.isfinite(on) else 0.0) + settle_after_on
        if settle >= args.duration:
            raise UsageError(f"the default settling time (control-on + {settle_after_on:g} = {settle:g}) is not "
                             f"shorter than --duration {args.duration:g}; give a longer --duration or --settle")
    else:
        settle = args.settle
    if not (0 <= settle < args.duration):
        raise UsageError(f"--settle must be >= 0 and < --duration = {args.duration:g}, got {settle:g}")
    if not args.noise_std >= 0 or not math.isfinite(args.noise_std):
        raise UsageError(f"--noise-std must be a finite number >= 0, got {args.noise_std:g}")
    if not args.actuator_limit > 0:
        raise UsageError(f"--actuator-limit must be > 0 (inf: none), got {args.actuator_limit:g}")
    sim = dict(x0=tuple(args.x0), substeps=args.substeps, noise_std=args.noise_std, noise_seed=args.noise_seed,
               actuator_limit=args.actuator_limit, delay_samples=args.delay, control_on_time=on)
    for line in sampling_lines(args.gear, config.h, args.omega):
        print(line, file=sys.stderr if line.startswith("warning:") else sys.stdout)
    out = output_dir(args.out or default_out)
    return LoopSettings(config, plant, [float(w) for w in args.omega], n, float(settle), sim, out)


def design_problem(s: LoopSettings, backend: Any, omega: float | None = None) -> Problem:
    """The :class:`gear_adrc.design.Problem` of the shared options (the plant at ``omega`` if given)."""
    plant = s.plant if omega is None else s.plant.with_(omega=omega)
    base = DesignPoint(plant, s.config, noise_std=s.sim["noise_std"], noise_seed=s.sim["noise_seed"],
                       delay=s.sim["delay_samples"], actuator_limit=s.sim["actuator_limit"])
    on = s.sim["control_on_time"]
    return Problem(base, duration=s.n_samples * s.config.h, settle_time=s.settle_time,
                   control_on_time=on if math.isfinite(on) else math.inf, substeps=s.sim["substeps"],
                   x0=s.sim["x0"], backend=backend)


@contextmanager
def progress_bar(args: argparse.Namespace, total: int, label: str) -> Iterator[Optional[Progress]]:
    """Progress lines on stderr for the block (None with ``--quiet``), the bar closed at its end."""
    bar = None if args.quiet else Progress(total, label)
    try:
        yield bar
    finally:
        if bar is not None:
            bar.close()


def run_loops(s: LoopSettings, args: argparse.Namespace, label: str) -> list[BandRun]:
    """Print the settings (:func:`describe`), run every ω (with its uncontrolled twin), with progress lines
    on stderr."""
    print(describe(s))
    with progress_bar(args, 2 * (s.n_samples + 1) * len(s.omegas), label) as bar:
        try:
            return run_bands(s.omegas, s.config, s.n_samples, settle_time=s.settle_time, plant_base=s.plant,
                             progress=bar, **s.sim)
        except (ParameterError, ValueError) as exc:
            raise UsageError(str(exc)) from None


def describe(s: LoopSettings) -> str:
    c = s.config
    on = s.sim["control_on_time"]
    return (f"observer {c.observer}, h = {c.h:g}, beta = {c.gains[0]:g}/{c.gains[1]:g}/{c.gains[2]:g}, "
            f"alpha = {c.alpha1:g}/{c.alpha2:g}, delta = {c.delta1:g}/{c.delta2:g}; "
            f"{s.n_samples} samples ({s.n_samples * c.h:g} time units), "
            f"{'control never on' if math.isinf(on) else f'control on at t = {on:g}'}, "
            f"metrics over t >= {s.settle_time:g}")


def run_meta(s: LoopSettings) -> dict[str, Any]:
    """The settings of a closed-loop verb, for its JSON."""
    return dict(settings=describe(s), controller=s.config.to_dict(), plant=s.plant.to_dict(), sim=s.sim)


def print_claims(runs: list[BandRun]) -> list[dict[str, Any]]:
    """Print the paper's claims per band as checks; returns them (claim, holds, detail) for the JSON."""
    checks = []
    for r in runs:
        m = r.metrics
        detail = (f"u_min = {m.u_min:.4f}, ptp reduction = "
                  f"{'-' if m.ptp_reduction is None else f'{100 * m.ptp_reduction:.1f} %'}, "
                  f"max|z3-x3|/max|x3| = {100 * m.x3_err_max_rel:.1f} %")
        checks.append(dict(claim=f"omega = {r.omega:g}: in mesh throughout", holds=m.mesh_fraction == 1.0,
                           detail=detail))
        checks.append(dict(claim=f"omega = {r.omega:g}: peak-to-peak >= 90 % smaller",
                           holds=m.ptp_reduction is not None and m.ptp_reduction >= 0.9, detail=detail))
    for c in checks:
        print(f"  [{'ok' if c['holds'] else 'NO'}] {c['claim']}  ({c['detail']})")
    return checks


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_loop_arguments(p, duration=300.0, control_on=0.0,
                       settle_help="metrics over t >= T (default: control-on time + 100)")
    p.add_argument("--check", action="store_true",
                   help="exit with status 1 unless every run stays in mesh with >= 90 %% smaller peak-to-peak")


def run(args: argparse.Namespace) -> int:
    s = loop_settings(args, default_out="results/adrc_table")
    runs = run_loops(s, args, "closed loop")
    ms = [r.metrics for r in runs]
    print(format_table(ms))
    print("columns: _c controlled, _uc uncontrolled; ptp = peak-to-peak of u, rms = RMS of u about its mean; "
          "mesh = time with u > 1; sep = tooth separations (u crossing 1 downwards); back = back-side "
          "impacts (u entering u < -1); e_i = max |z_i - x_i|, e3_rel relative to max |x3|")
    checks = print_claims(runs)
    jpath = save_json(ms, s.out / "metrics.json", settings=describe(s), controller=s.config.to_dict(),
                      plant=s.plant.to_dict(), n_samples=s.n_samples, settle_time=s.settle_time, sim=s.sim,
                      claims=checks)
    cpath = save_csv(ms, s.out / "metrics.csv")
    print(f"wrote {jpath} and {cpath}")
    return 1 if args.check and not all(c["holds"] for c in checks) else 0
