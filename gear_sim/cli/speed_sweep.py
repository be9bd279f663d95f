"""``gear-sim speed-sweep``: run-up then run-down over the forcing frequency, the state carried along."""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.analysis.speed_sweep import QUANTITIES, SpeedRun, SpeedSweep, speed_sweep
from gear_sim.analysis.table import Column, write_table
from gear_sim.cli.common import UsageError, output_dir, positive_float, positive_int
from gear_sim.cli.gearargs import add_gear_arguments, gear_context
from gear_sim.cli.sweepargs import add_output_arguments, add_system_arguments, resolve_system, write_json
from gear_sim.speedplot import SpeedAxes, plot_speed_sweep

DESCRIPTION = ("Run-up / run-down speed sweep as a test rig does it: the forcing frequency steps up through "
               "--num values and back down, the state carried from each speed to the next. Per speed: DTE RMS "
               "and peak-to-peak, dynamic factor, fraction of time out of contact, back-side impacts per period, "
               "motion class. Marks the jumps of each direction with their cause (the fold or grazing met by "
               "continuing the last orbit before the jump), the hysteresis band between them and the speeds "
               "where a mesh harmonic meets the natural frequency. With --gear FILE --rpm START STOP the speeds "
               "are in rpm and the results in Hz, µm and N. Writes speed_sweep.png, speed_sweep.csv "
               "(or .parquet) and speed_sweep.json in --out.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--omega", type=positive_float("--omega"), nargs=2, metavar=("START", "STOP"), default=None,
                   help="dimensionless speed range ω = ω_h/ω0 (default 0.5 0.9)")
    add_gear_arguments(p)
    p.add_argument("--num", type=positive_int("--num", 2), default=400, help="number of speeds (default 400)")
    add_system_arguments(p)
    p.add_argument("--settle", type=positive_int("--settle", 0), default=100,
                   help="forcing periods settled at each later speed (--transient: at the first; default 100)")
    p.add_argument("--record", type=positive_int("--record", 2), default=50,
                   help="forcing periods recorded at each speed after settling (default 50)")
    p.add_argument("--jump-fraction", type=positive_float("--jump-fraction"), default=0.2,
                   help="a step is a jump if DTE peak-to-peak changes by more than this fraction of its range "
                        "(default 0.2)")
    p.add_argument("--no-causes", action="store_true", help="do not continue the orbits to find the jumps' causes")
    add_output_arguments(p, backend=False)


def sweep_columns(param: str, runs: Sequence[SpeedRun]) -> list[Column]:
    """The result table: one row per run (direction) and speed (ascending in each)."""
    cat = lambda xs: (lambda labs: (np.array([labs.index(x) for x in xs]), labs))(sorted(set(xs)))  # noqa: E731
    direction, dlabels = cat([run.direction for run in runs for _ in run.values])
    motion, mlabels = cat([c.kind for run in runs for c in run.classes])
    regime, rlabels = cat([c.regime for run in runs for c in run.classes])
    join = lambda name: np.concatenate([getattr(run, name) for run in runs])  # noqa: E731
    cols = [Column("direction", direction, labels=dlabels), Column(param, join("values"), ".10g")]
    cols += [Column(q, join(q), ".8g") for q in QUANTITIES]
    cols += [Column("force_max", join("force_max"), ".8g"), Column("force_mean", join("force_mean"), ".8g"),
             Column("motion", motion, labels=mlabels),
             Column("period", np.array([c.period for run in runs for c in run.classes]), "d"),
             Column("regime", regime, labels=rlabels)]
    return cols


def _check_range(name: str, pair: tuple[float, float], num: int) -> np.ndarray:
    start, stop = pair
    if not stop > start:
        raise UsageError(f"{name}: STOP must be > START, got {start:g} {stop:g}")
    return np.linspace(start, stop, num)


@dataclass
class Physical:
    """A gear file's pair at the sweep's torque and backlash: the speeds in rpm and the scales back."""

    pair: Any
    rpm: np.ndarray
    torque_Nm: float
    backlash_um: float

    @property
    def dte_um(self) -> float:
        """µm of DTE per unit u (the half backlash b)."""
        return float(self.pair.dte_um(1.0, self.backlash_um))

    @property
    def force_N(self) -> float:
        """N of mesh force per unit of the dimensionless force (b k0)."""
        return self.dte_um * 1e-6 * self.pair.stiffness_N_per_m

    def at(self, w: float) -> str:
        n = float(self.pair.rpm_at(w))
        return f"{n:.1f} rpm ({float(self.pair.mesh_frequency_hz(n)):.1f} Hz mesh, ω = {w:.5g})"

    def axes(self) -> SpeedAxes:
        gp = self.pair
        return SpeedAxes("pinion speed [rpm]", gp.rpm_at, self.dte_um, "DTE [µm]",
                         ("mesh frequency [Hz]", gp.mesh_frequency_hz, lambda hz: hz * 60.0 / gp.teeth))


def _physical(args: argparse.Namespace, system: Any) -> Physical | None:
    """The --gear form's pair and speeds (gear_sim.cli.gearargs; UsageError for a mix of the two forms),
    or None without --gear."""
    ctx = gear_context(args, system.name)
    if ctx is None:
        return None
    if args.omega is not None:
        raise UsageError("--omega and --gear: give the speeds as --rpm START STOP with a gear file")
    if len(args.rpm or ()) != 2:
        raise UsageError("--gear needs --rpm START STOP (the pinion speeds of the sweep)")
    if len(args.torque or ()) == 2:
        raise UsageError("--torque: one value (the sweep is over speed), got START STOP")
    if len(args.backlash_um or ()) == 2:
        raise UsageError("--backlash-um: one value (the sweep is over speed), got START STOP")
    rpm = np.linspace(args.rpm[0], args.rpm[1], args.num)
    return Physical(ctx.pair, rpm, ctx.torque_Nm, ctx.backlash_um)


def physical_columns(param: str, runs: Sequence[SpeedRun], ph: Physical) -> list[Column]:
    """The table of :func:`sweep_columns` with the speeds in rpm and Hz, DTE in µm and forces in N."""
    cols = sweep_columns(param, runs)
    rpm = np.concatenate([ph.pair.rpm_at(run.values) for run in runs])
    scale = {"dte_mean": ("dte_mean_um", ph.dte_um), "dte_rms": ("dte_rms_um", ph.dte_um),
             "dte_ptp": ("dte_ptp_um", ph.dte_um), "force_max": ("force_max_N", ph.force_N),
             "force_mean": ("force_mean_N", ph.force_N)}
    out = [cols[0], Column("rpm", rpm, ".10g"), Column("mesh_frequency_Hz", ph.pair.mesh_frequency_hz(rpm), ".10g")]
    for c in cols[1:]:
        name, k = scale.get(c.name, (c.name, None))
        out.append(c if k is None else Column(name, np.asarray(c.values) * k, c.fmt))
    return out


def _jump_line(j: Any, fmt: Callable[[float], str]) -> str:
    arrow = "->" if j.direction == "up" else "<-"
    cause = f"{j.cause} at {fmt(j.cause_value)} {j.detail}".rstrip() if j.cause else f"cause not found: {j.note}"
    return (f"jump {j.direction}: {fmt(j.before)} {arrow} {fmt(j.after)} ({j.motion_before} -> {j.motion_after}); "
            f"{cause}")


def report(r: SpeedSweep, fmt: Callable[[float], str] | None = None) -> list[str]:
    """The lines printed: each jump with its cause, the band, the resonances, the time taken
    (speeds as ``fmt(ω)``; default the jumps' own text in ω)."""
    lines = [j.text if fmt is None else _jump_line(j, fmt) for j in r.jumps] or ["no jump found"]
    fmt = fmt or (lambda w: f"ω = {w:.6g}")
    if r.band is not None:
        lines.append(f"hysteresis band: {fmt(r.band[0])} .. {fmt(r.band[1])}")
    lines += [f"mesh harmonic {k} meets the natural frequency at {fmt(v)}" for k, v in r.resonances]
    lines.append(f"{r.values.size} speeds up and down, {r.rk4_steps:,} RK4 steps: chain {r.chain_s:.2f} s "
                 f"({r.chain_s / max(r.rk4_steps, 1) * 1e9:.1f} ns/step), total {r.wall_s:.2f} s")
    return lines


def compute(args: argparse.Namespace) -> tuple[SpeedSweep, Physical | None, Path]:
    """The open-loop sweep of the verb's arguments, its gear pair (or None) and the output folder."""
    system, base = resolve_system(args)  # with --gear: the pair's parameters at its operating point
    ph = _physical(args, system)
    values = _check_range("--omega", args.omega or (0.5, 0.9), args.num) if ph is None else ph.pair.omega_at(ph.rpm)
    out = output_dir(args.out)
    progress = None if args.quiet else (lambda line: print(line, flush=True))
    r = speed_sweep(system, values, base=base, x0=args.x0, steps_per_period=args.steps_per_period,
                    n_first=args.transient, n_transient=args.settle, n_record=args.record,
                    jump_fraction=args.jump_fraction, causes=not args.no_causes, progress=progress,
                    static_force=base.get("fav"))  # the gear pair's, with or without tables
    for line in report(r, None if ph is None else ph.at):
        print(line)
    return r, ph, out


def write(args: argparse.Namespace, r: SpeedSweep, ph: Physical | None, out: Path, overlay: SpeedRun | None = None,
          label: str = "controlled", extra: dict | None = None) -> list[Path]:
    """speed_sweep.png, the table (the runs of ``r`` and ``overlay``, one row per run and speed) and
    speed_sweep.json (the marks, with ``extra``) in ``out``."""
    summary = dict(r.summary(), **(extra or {}))
    runs = (r.up, r.down) + ((overlay,) if overlay is not None else ())
    figures = args.figures
    if ph is None:
        png = plot_speed_sweep(r, out / "speed_sweep.png", SpeedAxes(), overlay=overlay,
                               overlay_label=label) if figures else None
        table = write_table(out / "speed_sweep", sweep_columns(r.param, runs), args.format)
    else:
        gp = ph.pair
        title = (f"{gp.name}: run-up / run-down {ph.rpm[0]:g}-{ph.rpm[-1]:g} rpm at {ph.torque_Nm:g} N m "
                 f"(static force {gp.static_force_N(ph.torque_Nm):.4g} N, f_n = {gp.natural_frequency_hz:.1f} Hz)")
        png = plot_speed_sweep(r, out / "speed_sweep.png", ph.axes(), title=title, overlay=overlay,
                               overlay_label=label) if figures else None
        table = write_table(out / "speed_sweep", physical_columns(r.param, runs, ph), args.format)
        hz = lambda w: float(gp.mesh_frequency_hz(gp.rpm_at(w)))  # noqa: E731
        summary.update(gear=gp.describe(), torque_Nm=ph.torque_Nm, backlash_um=ph.backlash_um,
                       rpm=[float(ph.rpm[0]), float(ph.rpm[-1])],
                       band_rpm=None if r.band is None else [float(gp.rpm_at(w)) for w in r.band],
                       resonances_rpm=[dict(k=k, rpm=float(gp.rpm_at(w)), mesh_frequency_Hz=hz(w))
                                       for k, w in r.resonances],
                       jumps_rpm=[dict(direction=j.direction, before=float(gp.rpm_at(j.before)),
                                       after=float(gp.rpm_at(j.after)), cause=j.cause,
                                       cause_rpm=float(gp.rpm_at(j.cause_value)) if j.cause else None)
                                  for j in r.jumps])
    write_json(out / "speed_sweep.json", summary)
    files = [f for f in (png, table, out / "speed_sweep.json") if f is not None]
    print("wrote " + ", ".join(str(f) for f in files))
    return files


def run(args: argparse.Namespace) -> int:
    r, ph, out = compute(args)
    write(args, r, ph, out)
    return 0
