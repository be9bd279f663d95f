"""Metrics of a closed-loop run after a settling time, as a result object (table / JSON).

All statistics are over the samples with t_k >= ``settle_time``:

* u: mean, RMS, RMS about the mean (vibration), min, max, peak-to-peak;
* mesh: fraction of samples with u > 1 (teeth in mesh, drive side), the
  number of tooth separations (u crossing 1 downwards) and of back-side
  impacts (u entering u < -1);
* control effort: RMS and max |v|;
* estimation: max and RMS of |ẑ_i - x_i|, i = 1, 2, 3, with ẑ aligned to
  the time it estimates (see :meth:`ClosedLoopResult.estimates`); x3 errors
  also relative to max |x3| (for the 'plain' observer "x3" is the whole
  right-hand side it estimates, :meth:`ClosedLoopResult.extended_state`);
* against a baseline run (the same run without control): ratios of
  peak-to-peak and vibration RMS (controlled / uncontrolled) and the
  reductions 1 - ratio.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

import numpy as np

from gear_adrc.closed_loop import ClosedLoopResult, _json_safe, band_of, simulate_pair
from gear_adrc.compiled import window_of_trace
from gear_adrc.window import STATISTICS
from gear_sim.params import GearParams

if TYPE_CHECKING:
    from gear_adrc.config import ControllerConfig


@dataclass
class EstimationStats:
    """The estimation over a window: max and RMS of ẑ_i - x_i, i = 1, 2, 3 (ẑ aligned to the time it
    estimates), max |x3| of what z3 estimates, and the RMS of the control."""

    err_max: tuple[float, float, float]
    err_rms: tuple[float, float, float]
    x3_max_abs: float
    v_rms: float

    @property
    def x3_err_max_rel(self) -> float:
        """max |ẑ3 - x3| / max |x3| over the window."""
        return self.err_max[2] / self.x3_max_abs if self.x3_max_abs > 0 else math.inf


@dataclass
class RunMetrics(EstimationStats):
    """Statistics of one run over t >= settle_time (dimensionless units), the estimation's included."""

    omega: float
    band: int
    observer: str
    settle_time: float
    duration: float
    control_on_time: float
    n_window: int
    u_mean: float
    u_rms: float
    u_rms_vib: float
    u_min: float
    u_max: float
    u_ptp: float
    mesh_fraction: float
    separations: int
    backside_impacts: int
    backside_fraction: float
    v_max_abs: float
    # against the uncontrolled run (None without a baseline)
    baseline_u_ptp: float | None = None
    baseline_u_rms_vib: float | None = None
    baseline_mesh_fraction: float | None = None
    baseline_separations: int | None = None
    baseline_backside_impacts: int | None = None
    ptp_ratio: float | None = None
    rms_vib_ratio: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ptp_reduction(self) -> float | None:
        """1 - ptp_ratio: 0.9 means the peak-to-peak of u is 90 % smaller than without control."""
        return None if self.ptp_ratio is None else 1.0 - self.ptp_ratio

    @property
    def rms_vib_reduction(self) -> float | None:
        return None if self.rms_vib_ratio is None else 1.0 - self.rms_vib_ratio

    @property
    def always_in_mesh(self) -> bool:
        return self.mesh_fraction == 1.0

    def compare_with(self, baseline: "RunMetrics") -> None:
        """Fill the ``baseline_*`` fields and the ratios from the metrics of the uncontrolled run."""
        self.baseline_u_ptp = baseline.u_ptp
        self.baseline_u_rms_vib = baseline.u_rms_vib
        self.baseline_mesh_fraction = baseline.mesh_fraction
        self.baseline_separations = baseline.separations
        self.baseline_backside_impacts = baseline.backside_impacts
        self.ptp_ratio = self.u_ptp / baseline.u_ptp if baseline.u_ptp > 0 else math.inf
        self.rms_vib_ratio = self.u_rms_vib / baseline.u_rms_vib if baseline.u_rms_vib > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """The fields (the estimation's after the control effort, as the CSV columns read) and the ratios."""
        d = asdict(self)
        keys = [k for k in d if k not in ("err_max", "err_rms", "x3_max_abs", "v_rms")]
        at = keys.index("v_max_abs")
        keys[at:at + 1] = ["v_rms", "v_max_abs", "err_max", "err_rms", "x3_max_abs"]
        d = {k: d[k] for k in keys}
        d["err_max"] = list(self.err_max)
        d["err_rms"] = list(self.err_rms)
        d["ptp_reduction"] = self.ptp_reduction
        d["rms_vib_reduction"] = self.rms_vib_reduction
        d["x3_err_max_rel"] = self.x3_err_max_rel
        return _json_safe(d)


def window_statistics(u: np.ndarray, v: np.ndarray, x3: np.ndarray, errors: Sequence[np.ndarray],
                      mask: np.ndarray) -> dict[str, float]:
    """:mod:`gear_adrc.window`'s statistics (by :data:`gear_adrc.window.STATISTICS` name) of the samples
    with ``mask``: u, the applied v, the extended state x3 and the three estimation errors, arrays of one length."""
    f64 = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    return dict(zip(STATISTICS, window_of_trace(f64(u), f64(v), f64(x3), *(f64(e) for e in errors),
                                                np.ascontiguousarray(mask))))


def compute_metrics(result: ClosedLoopResult, settle_time: float,
                    baseline: ClosedLoopResult | None = None) -> RunMetrics:
    """Metrics of ``result`` over t >= settle_time, with ratios against ``baseline`` if given.

    The statistics are :mod:`gear_adrc.window`'s, the batched kernel's (compiled, run over the trace).
    Raises ValueError if the window holds fewer than 2 samples or the baseline's
    time grid differs.
    """
    st = float(settle_time)
    if not math.isfinite(st) or st < 0:
        raise ValueError(f"settle_time must be finite and >= 0, got {settle_time!r}")
    w = result.t + 1e-9 * result.h >= st
    nw = int(np.count_nonzero(w))
    if nw < 2:
        raise ValueError(f"settle_time = {st:g} leaves {nw} sample(s) of a run lasting {result.t[-1]:g}; "
                         f"use a smaller settle_time or a longer run")
    s = window_statistics(result.x1, result.v, result.extended_state(), result.errors(), w)
    omega = result.plant_params.omega
    m = RunMetrics(
        omega=omega, band=band_of(omega), observer=result.config.observer,
        settle_time=st, duration=float(result.t[-1]), control_on_time=result.control_on_time, n_window=nw,
        u_mean=s["u_mean"], u_rms=s["u_rms"], u_rms_vib=s["u_rms_vib"], u_min=s["u_min"], u_max=s["u_max"],
        u_ptp=s["u_max"] - s["u_min"], mesh_fraction=s["mesh_fraction"], separations=int(s["separations"]),
        backside_impacts=int(s["backside_impacts"]), backside_fraction=s["backside_fraction"],
        v_rms=s["v_rms"], v_max_abs=s["v_max_abs"], err_max=(s["err_max_1"], s["err_max_2"], s["err_max_3"]),
        err_rms=(s["err_rms_1"], s["err_rms_2"], s["err_rms_3"]), x3_max_abs=s["x3_max_abs"],
    )
    if baseline is not None:
        if baseline.t.shape != result.t.shape or not np.allclose(baseline.t, result.t):
            raise ValueError("baseline run must have the same time grid as the controlled run")
        m.compare_with(compute_metrics(baseline, st))
    return m


#: (header, width, formatter) of the printed table
_TABLE = (
    ("omega", 5, lambda m: f"{m.omega:.2f}"),
    ("band", 4, lambda m: f"{m.band}"),
    ("u_mean", 7, lambda m: f"{m.u_mean:.4f}"),
    ("u_min", 7, lambda m: f"{m.u_min:.4f}"),
    ("ptp_c", 8, lambda m: f"{m.u_ptp:.4f}"),
    ("ptp_uc", 7, lambda m: "-" if m.baseline_u_ptp is None else f"{m.baseline_u_ptp:.4f}"),
    ("ptp_red", 7, lambda m: "-" if m.ptp_reduction is None else f"{100 * m.ptp_reduction:.1f}%"),
    ("rms_c", 8, lambda m: f"{m.u_rms_vib:.5f}"),
    ("rms_red", 7, lambda m: "-" if m.rms_vib_reduction is None else f"{100 * m.rms_vib_reduction:.1f}%"),
    ("mesh_c", 6, lambda m: f"{100 * m.mesh_fraction:.1f}%"),
    ("mesh_uc", 7, lambda m: "-" if m.baseline_mesh_fraction is None else f"{100 * m.baseline_mesh_fraction:.1f}%"),
    ("sep_c/uc", 8, lambda m: f"{m.separations}/" + ("-" if m.baseline_separations is None else f"{m.baseline_separations}")),
    ("back_c/uc", 9, lambda m: f"{m.backside_impacts}/" + ("-" if m.baseline_backside_impacts is None else f"{m.baseline_backside_impacts}")),
    ("v_rms", 6, lambda m: f"{m.v_rms:.3f}"),
    ("e1_max", 8, lambda m: f"{m.err_max[0]:.2e}"),
    ("e2_max", 8, lambda m: f"{m.err_max[1]:.2e}"),
    ("e3_max", 8, lambda m: f"{m.err_max[2]:.2e}"),
    ("e3_rel", 6, lambda m: f"{100 * m.x3_err_max_rel:.1f}%"),
)


def format_table(metrics: Iterable[RunMetrics]) -> str:
    """A fixed-width text table, one row per run ('_c' controlled, '_uc' uncontrolled)."""
    rows = [[h for h, _, _ in _TABLE]] + [[fmt(m) for _, _, fmt in _TABLE] for m in metrics]
    widths = [max(w, *(len(r[i]) for r in rows)) for i, (_, w, _) in enumerate(_TABLE)]
    lines = ["  ".join(c.rjust(widths[i]) for i, c in enumerate(r)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def save_json(metrics: Sequence[RunMetrics], path: str | Path, **extra: Any) -> Path:
    """Write ``{"runs": [...], **extra}`` as JSON; returns the path."""
    path = Path(path)
    doc = {"runs": [m.to_dict() for m in metrics], **_json_safe(extra)}
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def save_csv(metrics: Sequence[RunMetrics], path: str | Path) -> Path:
    """One row per run with the scalar fields (errors split per state)."""
    path = Path(path)
    dicts = [m.to_dict() for m in metrics]
    for d in dicts:
        for key in ("err_max", "err_rms"):
            vals = d.pop(key)
            for i, val in enumerate(vals, start=1):
                d[f"{key}_{i}"] = val
        d.pop("extra", None)
    keys = list(dicts[0]) if dicts else []
    lines = [",".join(keys)] + [",".join("" if d[k] is None else str(d[k]) for k in keys) for d in dicts]
    path.write_text("\n".join(lines) + "\n")
    return path


@dataclass
class BandRun:
    """A controlled run, its uncontrolled twin and the metrics, at one mesh frequency."""

    omega: float
    controlled: ClosedLoopResult
    baseline: ClosedLoopResult
    metrics: RunMetrics


def run_bands(omegas: Sequence[float], config: "ControllerConfig", n_samples: int, *, settle_time: float,
              plant_base: GearParams | None = None, progress: Any = None, **sim: Any) -> list[BandRun]:
    """Controlled and uncontrolled runs at each ω (the plant otherwise ``plant_base``), with metrics.

    ``sim`` goes to :func:`gear_adrc.closed_loop.simulate` (x0, substeps, noise, delay,
    actuator limit, control_on_time); the baseline is the same run with control off.
    ``progress.update(n)`` is called with the samples done.
    """
    base = plant_base if plant_base is not None else GearParams()
    out = []
    for om in omegas:
        params = base.with_(omega=float(om))
        c, b = simulate_pair(params, config, n_samples, progress=progress, **sim)
        out.append(BandRun(float(om), c, b, compute_metrics(c, settle_time, b)))
    return out
