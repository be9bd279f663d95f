"""Run-up / run-down speed sweep, as a test rig does it: the state carries from one speed to the next
(docs/dynamics.md, "Run-up / run-down speed sweeps", says what each quantity is).

:func:`speed_sweep` runs the forcing frequency up through the values and back down, one trajectory
per direction (:mod:`gear_sim.analysis.speed_kernel`), and classifies the section points at each
speed.  Jumps are steps of ``dte_ptp`` larger than ``jump_fraction`` of its range; the cause of each
is the first fold or period doubling (else grazing) met by continuing the orbit before it
(:func:`gear_sim.analysis.orbits.continue_orbit`) in the sweep's direction.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.classify import MotionClass, classify_motion
from gear_sim.analysis.speed_kernel import STATS, speed_chain_kernel
from gear_sim.params import ParameterError, check_int

#: the two directions, in the order they run
DIRECTIONS = ("up", "down")
#: the per-speed quantities of a run (a :class:`SpeedRun` field each)
QUANTITIES = ("dte_mean", "dte_rms", "dte_ptp", "dynamic_factor", "out_of_contact", "back_side",
              "back_impacts")


@dataclass
class SpeedRun:
    """One direction of the sweep, in ascending speed order (whatever order it ran in).

    values (S,); points (S, n_record, 2): the section points; the :data:`QUANTITIES` (S,) each;
    force_max, force_mean (S,): the force's largest |value| and mean; classes: S motion classes.
    """

    direction: str
    values: np.ndarray
    points: np.ndarray
    dte_mean: np.ndarray
    dte_rms: np.ndarray
    dte_ptp: np.ndarray
    dynamic_factor: np.ndarray
    out_of_contact: np.ndarray
    back_side: np.ndarray
    back_impacts: np.ndarray
    force_max: np.ndarray
    force_mean: np.ndarray
    classes: list[MotionClass]

    @property
    def labels(self) -> list[str]:
        return [c.label for c in self.classes]


@dataclass
class Jump:
    """A jump of one direction: between speeds ``before`` and ``after`` (sweep order), ``index``
    the ascending index of ``before``; the response's change, the motions on either side, and the
    bifurcation that ends the branch left (``cause``: fold, period doubling, grazing, or '' with
    ``note`` saying why none was found)."""

    direction: str
    index: int
    before: float
    after: float
    ptp_before: float
    ptp_after: float
    motion_before: str
    motion_after: str
    cause: str = ""
    cause_value: float = float("nan")
    detail: str = ""
    note: str = ""

    @property
    def text(self) -> str:
        arrow = "->" if self.direction == "up" else "<-"
        at = (f"{self.cause} at {self.cause_value:.6g} {self.detail}".rstrip() if self.cause
              else f"cause not found: {self.note}")
        return (f"jump {self.direction}: {self.before:.6g} {arrow} {self.after:.6g}, DTE p-p "
                f"{self.ptp_before:.4g} -> {self.ptp_after:.4g} ({self.motion_before} -> {self.motion_after}); {at}")


@dataclass
class SpeedSweep:
    """The result of :func:`speed_sweep`.

    values (S,) ascending; up, down : the two runs; jumps : every jump found; band : the
    hysteresis band (lo, hi) between the jump speeds of the two directions, or None;
    natural_frequency and resonances [(k, ω_n / k)] within the sweep; rk4_steps, wall_s (all of it),
    chain_s (the two runs' integration); extra : e.g. the kernel's load time.
    """

    system: str
    param: str
    values: np.ndarray
    base: dict
    up: SpeedRun
    down: SpeedRun
    jumps: list[Jump]
    band: tuple[float, float] | None
    natural_frequency: float
    resonances: list[tuple[int, float]]
    steps_per_period: int
    n_first: int
    n_transient: int
    n_record: int
    rk4_steps: int
    wall_s: float
    chain_s: float = 0.0
    extra: dict = field(default_factory=dict)

    def rows(self) -> list[dict]:
        """One row per direction and speed (ascending speed in each direction)."""
        out = []
        for r in (self.up, self.down):
            for i, v in enumerate(r.values):
                c = r.classes[i]
                row = {"direction": r.direction, self.param: float(v)}
                row.update({q: float(getattr(r, q)[i]) for q in QUANTITIES})
                row.update(force_max=float(r.force_max[i]), force_mean=float(r.force_mean[i]),
                           motion=c.kind, period=c.period, regime=c.regime)
                out.append(row)
        return out

    def summary(self) -> dict:
        """The marks: jumps, band, resonances, and how the sweep ran (for JSON)."""
        return dict(system=self.system, param=self.param, base=self.base, start=float(self.values[0]),
                    stop=float(self.values[-1]), num=int(self.values.size), steps_per_period=self.steps_per_period,
                    n_first=self.n_first, n_transient=self.n_transient, n_record=self.n_record,
                    natural_frequency=self.natural_frequency,
                    resonances=[dict(k=k, value=v) for k, v in self.resonances],
                    band=None if self.band is None else list(self.band),
                    jumps=[{k: v for k, v in asdict(j).items() if k != "index"} for j in self.jumps],
                    rk4_steps=self.rk4_steps, wall_s=self.wall_s, chain_s=self.chain_s,
                    ns_per_step=self.chain_s / max(self.rk4_steps, 1) * 1e9, **self.extra)


def _run(system: Any, direction: str, values: np.ndarray, points: np.ndarray, st: np.ndarray,
         static: np.ndarray | None) -> SpeedRun:
    if direction == "down":  # store in ascending order
        points, st = points[::-1], st[::-1]
    s = {name: st[:, k].copy() for k, name in enumerate(STATS)}
    f_static = s["force_mean"] if static is None else static
    with np.errstate(divide="ignore", invalid="ignore"):
        kv = s["force_max"] / f_static
    ext = np.column_stack([s["x1_min"], s["x1_max"], s["x2_min"], s["x2_max"]])
    classes = [classify_motion(points[i], None, ext[i], system.regime) for i in range(values.size)]
    return SpeedRun(direction, values, np.ascontiguousarray(points), s["x1_mean"], s["x1_rms"],
                    s["x1_max"] - s["x1_min"], kv, s["out_fraction"], s["back_fraction"], s["back_entries"],
                    s["force_max"], s["force_mean"], classes)


def find_jumps(run: SpeedRun, jump_fraction: float, span: float) -> list[Jump]:
    """The steps of ``run`` whose change of DTE peak-to-peak exceeds ``jump_fraction * span``."""
    d = np.abs(np.diff(run.dte_ptp))
    idx = np.flatnonzero(d > jump_fraction * span)
    out = []
    for i in idx:
        a, b = (i, i + 1) if run.direction == "up" else (i + 1, i)
        out.append(Jump(run.direction, int(a), float(run.values[a]), float(run.values[b]), float(run.dte_ptp[a]),
                        float(run.dte_ptp[b]), run.classes[a].label, run.classes[b].label))
    return out


def jump_cause(system: Any, param: str, base: np.ndarray, run: SpeedRun, jump: Jump, step: float, *,
               steps_per_period: int = 400) -> Jump:
    """Fill ``jump.cause``: continue the orbit at ``jump.before`` towards ``jump.after`` and take the first
    fold or period doubling met within a step of the jump, else the first grazing (else the note says
    what was found)."""
    from gear_sim.analysis.orbits import ContinuationSettings, continue_orbit, find_orbit
    from gear_sim.analysis.shooting import ShootingError, ShootingSettings
    c = run.classes[jump.index]
    if c.kind != "periodic":
        jump.note = f"the motion before the jump is {c.label}, not periodic"
        return jump
    p = base.copy()
    p[system.param_names.index(param)] = jump.before
    sign = 1 if jump.after > jump.before else -1
    shooting = ShootingSettings(steps_per_period=steps_per_period)
    try:
        orbit = find_orbit(system, p, run.points[jump.index, -1], period=c.period, settings=shooting)
    except ShootingError as exc:
        jump.note = f"no periodic orbit by shooting at {jump.before:.6g}: {exc}"
        return jump
    reach = abs(jump.after - jump.before) + step
    bounds = (jump.before - sign * 2 * step, jump.before + sign * reach)
    settings = ContinuationSettings(ds=step / 4, ds_min=1e-7, ds_max=step / 2, max_points=400)
    try:
        branch = continue_orbit(system, param, orbit, bounds, settings=settings, directions=(sign,))
    except ShootingError as exc:
        jump.note = f"continuation failed: {exc}"
        return jump
    # a loss of stability ends the branch; a grazing alone only where there is none (a grazing met
    # before the fold, e.g. the teeth starting to separate, leaves the orbit stable)
    met = [b for b in branch.bifurcations if b.kind in ("fold", "period doubling")] or \
        [b for b in branch.bifurcations if b.kind == "grazing"]
    if not met:
        jump.note = (f"no fold, period doubling or grazing within {reach:.3g} of {jump.before:.6g} "
                     f"({branch.stops.get(sign, '')})")
        return jump
    first = met[0]
    jump.cause, jump.cause_value, jump.detail = first.kind, float(first.value), first.detail
    return jump


def natural_frequency_of(system: Any, p: np.ndarray, x1: float) -> float:
    """The small-oscillation frequency sqrt(-∂a/∂x1) at (x1, 0) with zero forcing channels (for the gear pair
    in mesh: 1, the scaling of docs/model.md); NaN if the slope there is not a restoring one."""
    j = system.jacobian(float(x1), 0.0, 0.0, 0.0, 0.0, tuple(map(float, p)))
    return math.sqrt(-j[2]) if j[2] < 0 else float("nan")


def speed_sweep(system: Any, values: Sequence[float], *, param: str | None = None,
                base: Mapping[str, float] | Any = None, x0: Sequence[float] | None = None,
                steps_per_period: int = 400, n_first: int = 300, n_transient: int = 100, n_record: int = 50,
                jump_fraction: float = 0.2, causes: bool = True, natural_frequency: float | None = None,
                harmonics: int = 3, static_force: float | None = None,
                progress: Callable[[str], None] | None = None) -> SpeedSweep:
    """Run-up through ``values`` (ascending) of ``param`` (default the forcing frequency), then run-down.

    x0 : the state at the first speed (default the system's ``default_x0``).
    n_first : forcing periods settled at the first speed of the run-up.
    n_transient, n_record : forcing periods settled, then recorded, at each speed.
    jump_fraction : a step is a jump if DTE peak-to-peak changes by more than this fraction of its range.
    causes : find the bifurcation behind each jump by continuation.
    natural_frequency : ω_n; default the small-oscillation frequency at the first speed's mean x1.
    static_force : the force the dynamic factor divides by; default the mean restoring force per speed.
    """
    t_all = time.monotonic()
    param = param or system.frequency_param
    system.param_index(param)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)) or not np.all(np.diff(v) > 0):
        raise ParameterError("values must be at least 2 finite numbers in ascending order")
    for name, n, low in (("steps_per_period", steps_per_period, 4), ("n_first", n_first, 0),
                         ("n_transient", n_transient, 0), ("n_record", n_record, 2)):
        check_int(name, n, low)
    if not 0 < jump_fraction < 1:
        raise ParameterError(f"jump_fraction must be in (0, 1), got {jump_fraction!r}")
    P = system.param_grid(param, v, base)
    x = np.array(system.default_x0 if x0 is None else x0, dtype=np.float64)
    if x.shape != (2,) or not np.all(np.isfinite(x)):
        raise ParameterError(f"x0 must be two finite numbers, got {x0!r}")
    sw = sorted(system.switching)
    lo, hi = (sw[0], sw[-1]) if sw else (math.inf, -math.inf)
    kernel = speed_chain_kernel(system)
    static = None if static_force is None else np.full(v.size, float(static_force))
    runs = {}
    t0 = time.monotonic()
    kernel(P[:1], x, 4, 0, 0, 2, float(lo), float(hi))  # compile or load, outside the chain's time
    t0, load_s = time.monotonic(), time.monotonic() - t0
    for direction, rows in (("up", P), ("down", np.ascontiguousarray(P[::-1]))):
        first = n_first if direction == "up" else n_transient
        pts, st, x = kernel(rows, x, int(steps_per_period), int(first), int(n_transient), int(n_record), float(lo),
                            float(hi))
        runs[direction] = _run(system, direction, v, pts, st, static)
    chain_s = time.monotonic() - t0
    if progress:
        progress(f"run-up and run-down over {v.size} speeds in {chain_s:.2f} s")
    both = np.concatenate([runs["up"].dte_ptp, runs["down"].dte_ptp])
    span = float(np.nanmax(both) - np.nanmin(both)) if np.all(np.isfinite(both)) else float("nan")
    jumps = [j for d in DIRECTIONS for j in find_jumps(runs[d], jump_fraction, span)] if span > 0 else []
    step = float(np.max(np.diff(v)))
    if causes:
        for j in jumps:
            if progress:
                progress(f"continuing the orbit before the {j.direction} jump at {j.before:.6g}")
            jump_cause(system, param, P[0], runs[j.direction], j, step, steps_per_period=steps_per_period)
    ups = [j.before for j in jumps if j.direction == "up"]
    downs = [j.before for j in jumps if j.direction == "down"]
    band = (min(ups[0], downs[-1]), max(ups[0], downs[-1])) if ups and downs else None
    wn = natural_frequency if natural_frequency is not None else \
        natural_frequency_of(system, P[0], float(runs["up"].dte_mean[0]))
    res = [(k, wn / k) for k in range(1, harmonics + 1) if math.isfinite(wn) and v[0] <= wn / k <= v[-1]]
    steps = (2 * v.size * (n_transient + n_record) + n_first - n_transient) * steps_per_period
    return SpeedSweep(system.name, param, v, dict(zip(system.param_names, map(float, P[0]))), runs["up"],
                      runs["down"], jumps, band, float(wn), res, int(steps_per_period), int(n_first),
                      int(n_transient), int(n_record), int(steps),
                      time.monotonic() - t_all, chain_s, dict(kernel_load_s=load_s))
