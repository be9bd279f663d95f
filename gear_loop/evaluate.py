"""Offline re-evaluation of an observer on a recorded session (no ROS in the numerical part).

:func:`evaluate` re-runs the recorded gains and a re-tuned configuration over the recorded
measurement stream (:mod:`gear_loop.rerun`) and compares their estimates with the recorded
controller's and the recorded truth: an open-loop re-evaluation, the plant motion is the
recorded one (docs/session.md).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from gear_adrc.closed_loop import _json_safe, delayed
from gear_adrc.config import ControllerConfig
from gear_loop.report.figures import save_figure
from gear_sim.figure import pyplot
from gear_loop.report.metrics import segment_windows
from gear_loop.report.recording import load_session
from gear_loop.report.samples import SessionSamples, assemble_samples
from gear_loop.rerun import ErrorStats, ObserverRun, as_result, error_stats, fill_measurements, rerun_observer
from gear_loop.scenario import scenario_controller_config, scenario_plant_params
from gear_sim import contract as C
from gear_sim.params import GearParams

FEEDS = ("applied", "commanded")


class EvaluationError(RuntimeError):
    """The recording cannot support the evaluation (the message says what is missing)."""


@dataclass
class Evaluation:
    """The recorded controller, its re-run with the same gains and a re-tuned one, on one session."""

    t: np.ndarray
    x: tuple[np.ndarray, np.ndarray, np.ndarray]
    runs: list[ObserverRun]
    errors: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    stats: dict[str, list[ErrorStats]]
    feed: str
    plant_params: GearParams
    meta: dict[str, Any] = field(default_factory=dict)
    #: rows whose measurement and truth were both missing from the recording, interpolated (noise-free
    #: sessions; a missing measurement with its truth recorded is y = x1 exactly)
    reconstructed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    @property
    def exact_until(self) -> float:
        """Time of the first interpolated measurement (inf: none): before it the re-runs saw exactly
        what the recorded controller saw."""
        idx = np.flatnonzero(self.reconstructed)
        return float(self.t[idx[0]]) if len(idx) else math.inf

    @property
    def reproduction_max_abs(self) -> tuple[float, float, float]:
        """max |z_recorded - z_re-run| (recorded gains) over the rows that have both."""
        return self.reproduction_before(math.inf)

    def reproduction_before(self, t_stop: float) -> tuple[float, float, float]:
        """max |z_recorded - z_re-run| (recorded gains) over rows with t < t_stop."""
        rec, same = self.runs[0], self.runs[1]
        m = np.isfinite(rec.z1) & np.isfinite(same.z1) & (self.t < t_stop)
        return tuple(float(np.max(np.abs(getattr(rec, c)[m] - getattr(same, c)[m]))) if np.any(m) else math.nan
                     for c in ("z1", "z2", "z3"))

    def to_dict(self) -> dict[str, Any]:
        return _json_safe({
            "feed": self.feed,
            "plant": self.plant_params.to_dict(),
            "reproduction_max_abs_dz": list(self.reproduction_max_abs),
            "reconstructed_measurements": int(np.count_nonzero(self.reconstructed)),
            "exact_until": self.exact_until,
            "runs": [{"name": r.name, "config": r.config.to_dict(), "start_index": r.start_index,
                      "skipped": r.skipped, "diverged_at": r.diverged_at,
                      "windows": [dict(window=s.window, start=s.start, stop=s.stop, n=s.n,
                                       err_max=list(s.err_max), err_rms=list(s.err_rms),
                                       x3_max_abs=s.x3_max_abs, e3_rel=s.x3_err_max_rel, v_cmd_rms=s.v_rms)
                                  for s in self.stats[r.name]]}
                     for r in self.runs],
            **self.meta,
        })

    def format_table(self) -> str:
        """One row per (estimator, window): max and RMS of |ẑ_i - x_i|."""
        head = ("estimator", "observer", "beta1/beta2/beta3", "window", "samples", "e1_max", "e1_rms", "e2_max",
                "e2_rms", "e3_max", "e3_rms", "e3_rel", "v_rms")
        rows = [head]
        for r in self.runs:
            g = r.config.gains
            for s in self.stats[r.name]:
                rows.append((r.name, r.config.observer, f"{g[0]:g}/{g[1]:g}/{g[2]:g}", s.window, str(s.n),
                             *(f"{x:.2e}" for pair in zip(s.err_max, s.err_rms) for x in pair),
                             f"{100 * s.x3_err_max_rel:.1f}%", f"{s.v_rms:.3f}"))
        widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
        lines = ["  ".join(c.ljust(widths[i]) if i < 4 else c.rjust(widths[i]) for i, c in enumerate(row))
                 for row in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)

    def save_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        arrays = {"t": self.t, "x1": self.x[0], "x2": self.x[1], "x3": self.x[2]}
        for i, r in enumerate(self.runs):
            for c in ("z1", "z2", "z3", "v_cmd"):
                arrays[f"run{i}_{c}"] = getattr(r, c)
        np.savez_compressed(path, names=np.array([r.name for r in self.runs]), **arrays)
        return path


def evaluate(samples: SessionSamples, recorded_config: ControllerConfig, candidate: ControllerConfig,
             plant_params: GearParams, windows: Mapping[str, tuple[float, float]], *, feed: str = "applied",
             fresh_start: bool = True, noise_free: bool = False, first_update: Optional[int] = None) -> Evaluation:
    """Compare the recorded estimates, a re-run with the recorded gains and a re-run with ``candidate``
    ('re-tuned').

    Parameters
    ----------
    samples : the session's rows: y, the truth x1..x3, the applied v, the recorded controller's
        estimates z1..z3 after its update with y_k and the control v_cmd it published at sample k,
        and the rows whose measurement it never received (``unseen``: the re-runs skip them too, so
        that they see the stream it saw).
    recorded_config, candidate : configurations of the recorded controller and of the one to evaluate.
    plant_params : the plant (for the 'plain' observer's extended state).
    windows : name -> (start, stop) time windows for the statistics.
    feed : 'applied' (the plant's applied control, default) or 'commanded' (the recorded
        controller's own previous output, what it assumed).
    fresh_start : True if the recorded controller's first recorded update was its first
        (the re-runs then start the same way, z1 = y, z2 = z3 = 0); False if the recording
        starts after the controller did: the re-runs then start from the recorded estimates
        at the first recorded sample.
    noise_free : True if the measurement had no noise (y = x1): a missing displacement
        is then reconstructed from the truth (see :func:`fill_measurements`).
    first_update : the row of the recorded controller's first update (default: its first recorded
        estimate, else the first measurement); an observer_state recorded for every N-th sample
        only begins after it.

    Missing rows: a control missing from the applied v is replaced by the one the recorded
    controller published for that sample, and if that is lost too (for the re-tuned run) by
    the re-run of the recorded controller's output; a measurement that is still missing is skipped.

    Raises
    ------
    EvaluationError : no recorded estimates or measurements to start from.
    """
    if feed not in FEEDS:
        raise ValueError(f"feed must be one of {FEEDS}, got {feed!r}")
    t, y, x1, x2, x3 = samples.t, samples.y, samples.x1, samples.x2, samples.x3
    recorded_z, recorded_v = (samples.z1, samples.z2, samples.z3), samples.v_cmd
    reconstructed = np.zeros(len(t), bool)
    n_filled = 0
    if noise_free:
        n_filled = int(np.count_nonzero(~np.isfinite(y) & np.isfinite(x1)))
        y, reconstructed = fill_measurements(t, y, x1, x2)
    started = np.flatnonzero(np.isfinite(samples.z1))
    have_y = np.flatnonzero(np.isfinite(y))
    if not len(have_y):
        raise EvaluationError(f"the recording holds no measurement ({C.DISPLACEMENT.resolve()}) matched to a "
                              "plant sample")
    # start where the recorded controller started, so that 'same gains' reproduces it
    if first_update is not None:
        start = int(first_update)
    else:
        start = int(started[0]) if len(started) else int(have_y[0])
    if feed == "applied":
        v_feed = np.where(np.isfinite(samples.v), samples.v, recorded_v)
    else:
        v_feed = np.where(np.isfinite(recorded_v), recorded_v, samples.v)
    initial = None
    if not fresh_start and len(started) and start + 1 < len(t):
        initial = (*(float(z[start]) for z in recorded_z),
                   float(recorded_v[start]) if math.isfinite(recorded_v[start]) else 0.0)
    rec = ObserverRun("recorded controller", recorded_config, *recorded_z, recorded_v, start)
    unseen = samples.unseen if len(samples.unseen) == len(t) else None
    same = rerun_observer(y, v_feed, t, recorded_config, start_index=start, name="re-run, recorded gains",
                          initial=initial, skip=unseen)
    # a control lost from the recording altogether: what the recorded controller computed there,
    # as its re-run (which reproduces it) tells, is the best estimate of what was applied
    v_feed = np.where(np.isfinite(v_feed), v_feed, same.v_cmd)
    cand = rerun_observer(y, v_feed, t, candidate, start_index=start, name="re-tuned", initial=initial,
                          skip=unseen)
    runs = [rec, same, cand]
    errors: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    stats: dict[str, list[ErrorStats]] = {}
    for r in runs:
        res = as_result(r, t, x1, x2, x3, plant_params)
        e = errors[r.name] = res.errors()
        truth3 = res.extended_state()
        stats[r.name] = [error_stats(e, t, truth3, r.v_cmd, name, a, b) for name, (a, b) in windows.items()]
    return Evaluation(t, (x1, x2, x3), runs, errors, stats, feed, plant_params,
                      meta={"measurements_taken_from_x1": n_filled}, reconstructed=reconstructed)


def _block_max(t: np.ndarray, e: np.ndarray, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Block centres and the NaN-ignoring maximum of ``e`` over consecutive blocks of ``block`` rows."""
    n = len(e) // block * block
    if n == 0:
        return t[:0], e[:0]
    eb = e[:n].reshape(-1, block)
    ok = np.isfinite(eb).any(axis=1)
    out = np.full(len(eb), np.nan)
    out[ok] = np.nanmax(np.where(np.isfinite(eb[ok]), eb[ok], -np.inf), axis=1)
    out[out <= 0] = np.nan
    return t[:n].reshape(-1, block).mean(axis=1), out


def plot_evaluation(ev: Evaluation, path: str | Path, *, span: float = 20.0, title: str = "") -> Path:
    """Estimates of the recorded and the re-tuned observer against the truth (last ``span`` time
    units, left) and |ẑ_i - x_i| over the whole session (right, log scale)."""
    plt = pyplot()
    t = ev.t
    rec, cand = ev.runs[0], ev.runs[-1]
    fig, axes = plt.subplots(3, 2, figsize=(12, 7.6), squeeze=False,
                             gridspec_kw=dict(width_ratios=(1.0, 1.4)))
    t_end = float(t[-1])
    m = t >= t_end - span - 1e-9
    names = ("x1 = u", "x2 = u'", "x3")
    # one point per 1/200 of the session (at least one sample): the envelope of the error
    block = max(1, len(t) // 200)
    for i in range(3):
        ax = axes[i, 0]
        truth = ev.x[i]
        ax.plot(t[m], truth[m], color="k", lw=1.6, label="truth")
        for r, col, ls in ((rec, "tab:blue", "--"), (cand, "tab:orange", ":")):
            shifted = delayed(getattr(r, f"z{i + 1}"))
            ax.plot(t[m], shifted[m], color=col, lw=1.1, ls=ls, label=r.name)
        ax.set_ylabel(names[i])
        if i == 0:
            ax.legend(fontsize=7.5, loc="upper right")
            ax.set_title(f"estimates against the truth, last {span:g} time units", fontsize=9.5)
        ax2 = axes[i, 1]
        for r, col in ((rec, "tab:blue"), (cand, "tab:orange")):
            tb, eb = _block_max(t, np.abs(ev.errors[r.name][i]), block)
            ax2.semilogy(tb, eb, color=col, lw=1.0, drawstyle="steps-mid",
                         label=f"{r.name}: max {np.nanmax(eb):.2g}" if np.any(np.isfinite(eb)) else r.name)
        ax2.set_ylabel(f"|z{i + 1} - x{i + 1}|")
        ax2.grid(alpha=0.25, lw=0.5, which="both")
        ax2.legend(fontsize=7, loc="lower right")
        if i == 0:
            ax2.set_title(f"estimation error over the session (max over blocks of {block} samples)", fontsize=9.5)
    axes[2, 0].set_xlabel("t")
    axes[2, 1].set_xlabel("t")
    return save_figure(fig, path, title or f"offline re-evaluation on the recorded measurements (control fed: "
                       f"{ev.feed})", top=0.96)


def evaluate_recording(session_path: str | Path, changes: Mapping[str, Any], *, omega: Optional[float] = None,
                       feed: str = "applied", settle: Optional[float] = None, namespace: str = "",
                       scenario_path: Optional[str | Path] = None) -> Evaluation:
    """:func:`evaluate` on a recorded session: the recorded controller against ``recorded.replace(**changes)``.

    Parameters
    ----------
    session_path : the MCAP file.
    changes : controller parameters that differ from the recorded configuration
        (e.g. ``{"beta3": 7e4}`` or ``{"observer": "linear", "omega_o": 40}``).
    omega : mesh frequency, if the scenario does not say.
    feed : see :func:`evaluate`.
    settle : time units skipped at the start of each segment (see
        :func:`gear_loop.report.metrics.segment_windows`; default half of it).

    Windows of the statistics: ``all`` (every sample), and the metrics windows
    of the ``uncontrolled`` and ``controlled`` segments.

    Raises
    ------
    gear_loop.errors.ReportError, EvaluationError, ConfigError
    """
    session = load_session(session_path, namespace=namespace, scenario_path=scenario_path)
    plant = scenario_plant_params(session.scenario, omega)
    rec_cfg = scenario_controller_config(session.scenario)
    s = assemble_samples(session)
    # the switch-on of the session (what the recorded controller did), unless the changes say otherwise
    on = s.control_on_time
    rec_cfg = rec_cfg.replace(enabled=False) if math.isinf(on) else rec_cfg.replace(enabled=True, enable_time=on)
    cand = rec_cfg.replace(**dict(changes))
    obs = session.get("observer_state")
    if obs is None:
        raise EvaluationError(f"{session.path}: no {session.topic_name('observer_state')} recorded, "
                              "nothing to compare with")
    windows = {"all": (float(s.t[0]), float(s.t[-1]))}
    for name, w in segment_windows(s, settle).items():
        windows[name] = (w.window_start, w.stop)
    # the controller's publisher counts from 1: a first recorded sequence number above 1 means the
    # recording started after the controller's first update
    fresh = int(obs.seq[0]) <= 1
    first_update = None
    if fresh and s.estimate_every > 1:
        # observer_state every N-th sample: the controller's first update is that of its first control
        controls = np.flatnonzero(np.isfinite(s.v_cmd) & np.isfinite(s.y))
        first_update = int(controls[0]) if len(controls) else None
    noise = (session.scenario.get("plant") or {}).get("noise_std", 0.0)
    noise_free = noise in (0, 0.0, None)
    ev = evaluate(s, rec_cfg, cand, plant, windows, feed=feed, fresh_start=fresh, noise_free=noise_free,
                  first_update=first_update)
    ev.meta.update(fresh_start=fresh, noise_free=noise_free, session=str(session.path),
                   controller_missed=int(np.count_nonzero(s.unseen)), controller_match=s.controller_match,
                   scenario=session.scenario.get("scenario"),
                   scenario_source=session.scenario_source, mode=session.scenario.get("mode"),
                   changes=dict(changes), h=s.h, samples=len(s), gaps=s.gaps)
    return ev
