"""Session reports: a recorded loop session (MCAP) -> per-sample arrays, metrics, figures, Markdown.

Plain functions, no ROS node (decoding the CDR messages uses rclpy's
serialization and the std_msgs / rosgraph_msgs Python classes):

:func:`load_session`
    every loop topic of one MCAP file into arrays (receive time, source time,
    publisher sequence number and values per message), plus the session's
    scenario (see :func:`find_scenario`).
:func:`assemble_samples`
    one row per plant sample k: t_k, the truth x1, x2, x3 and the control v
    applied over [t_k, t_k + h) (from ``/gear/plant_state``), the measured y_k
    (``/gear/displacement``), the estimates z after the observer's update with
    y_k (``/gear/observer_state``) and the control v_k the controller
    published (``/gear/control``), in the row layout of
    :class:`gear_adrc.closed_loop.ClosedLoopResult` so that
    :func:`gear_adrc.metrics.compute_metrics` applies unchanged.
:func:`session_metrics`
    the metrics of the uncontrolled segment (before the control switched on)
    and the controlled segment of the same session, each over its metrics
    window, and the reductions controlled / uncontrolled.
:func:`poincare_section`, :func:`loop_latency`
    the stroboscopic section u(nT), T = 2π/ω, and the loop latency per sample.
:func:`make_report`
    all of it, figures (PNG) with their numbers (NPZ/CSV/JSON) and a short
    Markdown summary in one folder.

Units: simulation time and u are dimensionless (SPEC §1); wall-clock times
are seconds (latency) or ns since the Unix epoch (MCAP times).

Sample alignment (SPEC §3, docs/adrc.md): the observer update is one explicit
Euler step, so the estimates published after processing y_k refer to
t_{k+1}; the metrics compare them with the truth at t_{k+1}
(:meth:`ClosedLoopResult.estimates`).

Loop latency: for every control message v_k, the source time of v_k minus the
source time of the displacement y_k it answers (both are wall-clock stamps
taken by the middleware on the same machine: plant publishes y_k -> DDS ->
controller -> v_k published).  The difference of the recorder's receive
times (MCAP log times) of the two messages is reported beside it.
"""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np

from gear_adrc.closed_loop import ClosedLoopResult, _json_safe, band_of
from gear_adrc.config import PARAMETERS as CONTROLLER_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_adrc.metrics import RunMetrics, compute_metrics, format_table
from gear_sim import contract as C
from gear_sim.params import GearParams, ParameterError

#: role -> default topic name (SPEC §4); relative names resolve against ``namespace``
LOOP_TOPICS: dict[str, str] = {t.role: t.name for t in C.TOPICS}

#: name of the scenario file the session command writes beside the MCAP file
SCENARIO_FILE = "scenario.yaml"
#: name of an MCAP metadata record / attachment holding the scenario, if the recorder wrote one
SCENARIO_RECORD = "gear_session"

INF = float("inf")


class ReportError(RuntimeError):
    """The recording cannot give what was asked (the message names what is missing)."""


# =========================================================================== loading
@dataclass
class TopicData:
    """All messages of one topic, in log-time order.

    Attributes
    ----------
    topic, type_name : the recorded topic and ``pkg/msg/Type``.
    log_ns : int64 (n,), receive times at the recorder, ns since the Unix epoch.
    pub_ns : int64 (n,), source times (publisher side), ns since the Unix epoch.
    seq : int64 (n,), publisher sequence numbers (0 when the middleware gave none).
    values : float64 (n, m); Float64 -> m = 1, Clock -> seconds (m = 1),
        Float64MultiArray -> its data (rows shorter than the longest are NaN-padded).
    labels : the column names (from the array's first layout dimension label, comma-separated).
    """

    topic: str
    type_name: str
    log_ns: np.ndarray
    pub_ns: np.ndarray
    seq: np.ndarray
    values: np.ndarray
    labels: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.log_ns)

    def column(self, label: str) -> np.ndarray:
        """The column called ``label``, shape (n,); KeyError naming the labels if absent."""
        try:
            return self.values[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"{self.topic} has no column {label!r}; columns: {list(self.labels)}") from None


@dataclass
class RecordedSession:
    """One recording: its summary, the arrays of every topic and the scenario it was run with."""

    path: Path
    summary: Any
    topics: dict[str, TopicData]
    scenario: dict[str, Any]
    scenario_source: Optional[str]
    namespace: str = ""

    def topic_name(self, role: str) -> str:
        """The full topic name of a loop role (key of :data:`LOOP_TOPICS`)."""
        name = LOOP_TOPICS[role]
        if name.startswith("/"):
            return name
        ns = self.namespace.strip("/")
        return f"/{ns}/{name}" if ns else f"/{name}"

    def get(self, role: str) -> Optional[TopicData]:
        """The data of a loop role, None if the topic was not recorded (or holds no message)."""
        d = self.topics.get(self.topic_name(role))
        return d if d is not None and len(d) else None

    def require(self, role: str) -> TopicData:
        d = self.get(role)
        if d is None:
            raise ReportError(f"{self.path}: no messages on {self.topic_name(role)} (recorded topics: "
                              f"{', '.join(sorted(self.topics)) or 'none'})")
        return d


def _decode_values(type_name: str, msg: Any) -> tuple[list[float], Optional[str]]:
    if type_name == "std_msgs/msg/Float64":
        return [float(msg.data)], None
    if type_name == "rosgraph_msgs/msg/Clock":
        return [msg.clock.sec + msg.clock.nanosec * 1e-9], None
    if type_name == "std_msgs/msg/Float64MultiArray":
        label = msg.layout.dim[0].label if len(msg.layout.dim) else None
        return [float(x) for x in msg.data], label
    raise ReportError(f"type {type_name} is not a loop type")


_LOOP_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float64MultiArray", "rosgraph_msgs/msg/Clock")


def load_session(path: str | os.PathLike, *, namespace: str = "", scenario: Optional[Mapping[str, Any]] = None,
                 scenario_path: Optional[str | os.PathLike] = None) -> RecordedSession:
    """Read every loop topic of a finished recording into :class:`TopicData` arrays.

    Parameters
    ----------
    path : the ``.mcap`` file (a ``.part`` left by a killed recorder must first go
        through ``gear-sim recover``).
    namespace : the namespace the loop ran in (``""``: the default ``/gear/...`` names).
    scenario : the scenario mapping, if known; else looked up with :func:`find_scenario`.
    scenario_path : a scenario YAML to use instead of the lookup.

    Raises
    ------
    ReportError : the file is missing, unreadable or has no summary.
    """
    from gear_sim.recording.reader import BagReadError, decode, iter_messages, read_summary

    p = Path(path)
    try:
        summary = read_summary(p)
    except BagReadError as exc:
        raise ReportError(str(exc)) from None
    except Exception as exc:  # e.g. struct.error from a file that is not MCAP at all
        raise ReportError(f"{p}: not a readable MCAP file ({type(exc).__name__}: {exc})") from None
    wanted = [t for t, s in summary.topics.items() if s.type_name in _LOOP_TYPES]
    rows: dict[str, dict[str, list]] = {t: {"log": [], "pub": [], "seq": [], "val": [], "label": None}
                                        for t in wanted}
    try:
        # file order (the order the recorder wrote them); sorted by log time per topic below
        for m in iter_messages(p, wanted, log_time_order=False):
            r = rows[m.topic]
            vals, label = _decode_values(m.type_name, decode(m))
            if r["label"] is None and label is not None:
                r["label"] = label
            r["log"].append(m.log_time_ns)
            r["pub"].append(m.publish_time_ns)
            r["seq"].append(m.sequence)
            r["val"].append(vals)
    except BagReadError as exc:
        raise ReportError(str(exc)) from None
    topics: dict[str, TopicData] = {}
    for t, r in rows.items():
        width = max((len(v) for v in r["val"]), default=1)
        values = np.full((len(r["val"]), width), np.nan)
        for i, v in enumerate(r["val"]):
            values[i, :len(v)] = v
        if r["label"]:
            labels = tuple(s.strip() for s in r["label"].split(","))
        else:
            labels = ("data",) if width == 1 else tuple(f"c{i}" for i in range(width))
        log_ns = np.asarray(r["log"], dtype=np.int64)
        order = np.argsort(log_ns, kind="stable")
        topics[t] = TopicData(t, summary.topics[t].type_name, log_ns[order],
                              np.asarray(r["pub"], dtype=np.int64)[order],
                              np.asarray(r["seq"], dtype=np.int64)[order], values[order], labels)
    if scenario is not None:
        scn, source = dict(scenario), "given"
    elif scenario_path is not None:
        scn, source = read_scenario_file(scenario_path), str(scenario_path)
    else:
        scn, source = find_scenario(p)
    return RecordedSession(p, summary, topics, scn, source, namespace)


# =========================================================================== scenario
def read_scenario_file(path: str | os.PathLike) -> dict[str, Any]:
    """A scenario YAML as a dict (ReportError naming the file when it is not a mapping)."""
    import yaml

    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ReportError(f"cannot read scenario {p}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ReportError(f"scenario {p} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ReportError(f"scenario {p} must be a mapping, got {type(doc).__name__}")
    return doc


def find_scenario(mcap_path: str | os.PathLike) -> tuple[dict[str, Any], Optional[str]]:
    """The scenario a session was run with, and where it was found.

    Looked up in this order: an MCAP attachment named ``scenario.yaml`` or a
    metadata record named ``gear_session`` (key ``scenario_yaml``) in the file;
    ``<stem>.scenario.yaml`` beside the file; ``scenario.yaml`` in the same
    folder (what ``gear-sim session`` writes).  Returns ``({}, None)`` when
    there is none.
    """
    import yaml
    from mcap.reader import make_reader

    p = Path(mcap_path)
    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            for att in reader.iter_attachments():
                if att.name == SCENARIO_FILE:
                    doc = yaml.safe_load(att.data.decode("utf-8"))
                    if isinstance(doc, dict):
                        return doc, f"{p} (attachment {SCENARIO_FILE})"
            f.seek(0)
            reader = make_reader(f)
            for md in reader.iter_metadata():
                if md.name == SCENARIO_RECORD and "scenario_yaml" in md.metadata:
                    doc = yaml.safe_load(md.metadata["scenario_yaml"])
                    if isinstance(doc, dict):
                        return doc, f"{p} (metadata {SCENARIO_RECORD})"
    except Exception:  # no summary / no such records: fall back to the files beside it
        pass
    for cand in (p.with_name(p.stem + ".scenario.yaml"), p.with_name(SCENARIO_FILE)):
        if cand.is_file():
            return read_scenario_file(cand), str(cand)
    return {}, None


_GEAR_KEYS = ("xi", "k1", "fe", "fav", "omega")
_CONTROLLER_KEYS = {s.name for s in CONTROLLER_PARAMETERS}


def scenario_plant_params(scenario: Mapping[str, Any], omega: Optional[float] = None) -> GearParams:
    """The plant's :class:`GearParams` from a scenario's ``plant`` section (``omega`` overrides).

    Raises ReportError when ω is neither in the scenario nor given.
    """
    plant = dict(scenario.get("plant") or {})
    values = {k: plant[k] for k in _GEAR_KEYS if k in plant}
    if omega is not None:
        values["omega"] = float(omega)
    if "omega" not in values:
        raise ReportError("the mesh frequency omega is not in the recording's scenario; give it with --omega")
    try:
        return GearParams(**{k: float(v) for k, v in values.items()})
    except (ParameterError, TypeError, ValueError) as exc:
        raise ReportError(f"scenario plant parameters: {exc}") from None


def scenario_controller_config(scenario: Mapping[str, Any]) -> ControllerConfig:
    """The recorded controller's :class:`ControllerConfig` from the scenario's ``controller`` section.

    Keys that are not controller parameters (node settings such as topic names)
    are ignored; a missing section gives the defaults (the paper's gains).
    """
    ctl = dict(scenario.get("controller") or {})
    values = {k: v for k, v in ctl.items() if k in _CONTROLLER_KEYS}
    try:
        return ControllerConfig.from_mapping(values)
    except ConfigError as exc:
        raise ReportError(f"scenario controller parameters: {exc}") from None


def scenario_h(scenario: Mapping[str, Any]) -> Optional[float]:
    """The sample time h of the scenario (plant's, else controller's), None if absent."""
    for sec in ("plant", "controller"):
        v = (scenario.get(sec) or {}).get("h")
        if v is not None:
            return float(v)
    return None


# =========================================================================== per-sample rows
@dataclass
class SessionSamples:
    """One row per plant sample k (arrays of shape (n,), NaN where a message is missing).

    Attributes
    ----------
    h : sample time (dimensionless).
    k : int64 sample numbers round(t_k / h).
    t, x1, x2, x3 : sample time and truth at t_k.
    v : the control applied over [t_k, t_k + h).
    y : the measured displacement y_k.
    v_cmd : the control v_k the controller published for sample k.
    z1, z2, z3 : the estimates after the observer's update with y_k (they refer to t_{k+1}).
    control_on_time : first t_k with the control law on (inf: never), from the scenario or
        the first non-zero v_cmd.
    control_on_source : where ``control_on_time`` came from.
    gaps : number of missing plant samples between the first and the last.
    matched : messages matched to a sample, per topic.
    controller_match : how the controller's messages were matched (see :func:`controller_rows`).
    unseen : rows whose measurement the controller never processed.
    """

    h: float
    k: np.ndarray
    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    v: np.ndarray
    y: np.ndarray
    v_cmd: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    control_on_time: float
    control_on_source: str
    gaps: int
    matched: dict[str, int] = field(default_factory=dict)
    #: how the controller's messages were matched to samples (see :func:`controller_rows`)
    controller_match: str = "t column"
    #: rows whose measurement the controller never processed (it missed them), shape (n,)
    unseen: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __len__(self) -> int:
        return len(self.t)

    def result(self, mask: np.ndarray, plant_params: GearParams, config: ControllerConfig,
               control_on_time: Optional[float] = None) -> ClosedLoopResult:
        """The rows in ``mask`` that have the plant's truth, as a :class:`ClosedLoopResult`
        (for :func:`compute_metrics`).

        Rows without truth (a lost ``plant_state``) are left out; an estimate whose
        target sample t_{k+1} is missing is set to NaN, so that the one-row shift of
        :meth:`ClosedLoopResult.estimates` never pairs an estimate with the wrong sample.
        """
        have = np.isfinite(self.x1)
        target_missing = np.ones(len(have), bool)
        target_missing[:-1] = ~have[1:]
        rows = mask & have
        sl = {c: getattr(self, c)[rows].copy() for c in ("t", "y", "x1", "x2", "x3", "v", "v_cmd")}
        for c in ("z1", "z2", "z3"):
            z = getattr(self, c).copy()
            z[target_missing] = np.nan
            sl[c] = z[rows]
        on = self.control_on_time if control_on_time is None else control_on_time
        return ClosedLoopResult(plant_params=plant_params, config=config, control_on_time=on,
                                meta={"source": "session"}, **sl)

    def save_npz(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        np.savez_compressed(path, h=self.h, control_on_time=self.control_on_time, unseen=self.unseen,
                            **{c: getattr(self, c) for c in SAMPLE_COLUMNS})
        return path


SAMPLE_COLUMNS = ("k", "t", "x1", "x2", "x3", "v", "y", "v_cmd", "z1", "z2", "z3")


def _sample_numbers(t: np.ndarray, h: float) -> np.ndarray:
    return np.rint(t / h).astype(np.int64)


def _match_by_sequence(seq_a: np.ndarray, k_a: np.ndarray, seq_b: np.ndarray) -> tuple[np.ndarray, int]:
    """Sample numbers of messages b from their sequence numbers, given messages a of the same
    publisher-side cadence with known sample numbers: k_b = seq_b - median(seq_a - k_a)."""
    if len(seq_a) == 0 or not np.any(seq_a) or not np.any(seq_b):
        return np.full(len(seq_b), -1, dtype=np.int64), 0
    offset = int(np.median(seq_a - k_a))
    return seq_b - offset, offset


def _scatter(n: int, index: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.full(n, np.nan)
    ok = (index >= 0) & (index < n)
    out[index[ok]] = values[ok]
    return out


def _last_published_before(pub_ns: np.ndarray, ref_pub_ns: np.ndarray, ref_k: np.ndarray) -> np.ndarray:
    """For each time in ``pub_ns``: the sample number of the last reference message published at or
    before it (-1 if none).  ``ref_pub_ns`` / ``ref_k``: the plant's displacements."""
    order = np.argsort(ref_pub_ns, kind="stable")
    rp, rk = ref_pub_ns[order], ref_k[order]
    idx = np.searchsorted(rp, pub_ns, side="right") - 1
    out = np.full(len(pub_ns), -1, dtype=np.int64)
    ok = idx >= 0
    out[ok] = rk[idx[ok]]
    return out


def _nondecreasing_fit(d: np.ndarray) -> np.ndarray:
    """Least-squares non-decreasing fit of a series (pool-adjacent-violators), shape as ``d``."""
    sums: list[float] = []
    counts: list[int] = []
    for x in d.tolist():
        sums.append(float(x))
        counts.append(1)
        while len(sums) > 1 and sums[-2] * counts[-1] > sums[-1] * counts[-2]:
            s2, c2 = sums.pop(), counts.pop()
            sums[-1] += s2
            counts[-1] += c2
    return np.repeat(np.array(sums) / np.array(counts), counts)


@dataclass
class ControllerRows:
    """Sample numbers of the controller's messages (``k_obs`` per observer_state, ``k_ctl`` per control;
    -1: unknown), how they were found, and the plant samples the controller never processed."""

    k_obs: Optional[np.ndarray]
    k_ctl: Optional[np.ndarray]
    method: str
    unseen: np.ndarray  # sample numbers


def controller_rows(session: RecordedSession, h: float, k_disp: Optional[np.ndarray]) -> ControllerRows:
    """Match the controller's messages to plant samples.

    The observer_state t column is the controller's own clock (its sample count times h).
    It equals the plant's sample time unless the controller missed measurements (a
    reader that falls more than the loop topics' history behind loses samples): its clock
    then lags.  How many it missed is the plant's last displacement sequence number minus
    the controller's last observer_state sequence number (each counts one message per
    sample / per processed measurement from 1).  Only then are the rows corrected: an
    observer_state belongs to the last displacement published before it (source time
    stamps), so the lag (stamp-based minus t-based sample number) is a non-decreasing
    step function from 0 to the number missed; its least-squares non-decreasing fit,
    rounded and bounded, is added to the t-based numbers.  (A controller that merely
    fell behind for a while and caught up again missed nothing: its t column is exact.)
    A control belongs to the observer_state with the same publisher sequence number
    (both are published once per processed measurement).
    """
    obs, ctl = session.get("observer_state"), session.get("control")
    disp = session.get("displacement")
    k_obs = None
    method = "t column"
    unseen = np.zeros(0, dtype=np.int64)
    stamps = disp is not None and k_disp is not None and np.any(disp.pub_ns) and np.all(k_disp >= 0)
    if obs is not None:
        try:
            k_t = _sample_numbers(obs.column("t"), h)
        except KeyError as exc:
            raise ReportError(str(exc)) from None
        k_obs = k_t
        missed = 0
        if stamps and np.any(obs.seq) and np.any(disp.seq):
            # the displacement numbered like the controller's first update is the first it processed
            first_k = int(k_t[np.argmin(obs.seq)]) - int(obs.seq.min()) + 1
            plant_last = int(disp.seq.max()) - int(np.median(disp.seq - k_disp)) - first_k  # samples since
            missed = max(0, plant_last + 1 - int(obs.seq.max()))
        if missed and np.any(obs.pub_ns):
            k_ts = _last_published_before(obs.pub_ns, disp.pub_ns, k_disp)
            order = np.argsort(obs.seq, kind="stable")
            d = np.where(k_ts >= 0, k_ts - k_t, 0)[order]
            lag_sorted = np.clip(np.rint(_nondecreasing_fit(d)), 0, missed).astype(np.int64)
            lag = np.empty_like(lag_sorted)
            lag[order] = lag_sorted
            if np.any(lag != 0):
                k_obs = k_t + lag
                method = (f"t column corrected by the time stamps (the controller missed {missed} "
                          f"measurement(s); its clock lagged the plant's)")
        # samples the controller skipped: between two of its consecutive updates (sequence +1)
        order = np.argsort(obs.seq, kind="stable")
        sq, kk = obs.seq[order], k_obs[order]
        step = (np.diff(sq) == 1) & (np.diff(kk) > 1)
        if np.any(step):
            unseen = np.concatenate([np.arange(a + 1, b) for a, b in zip(kk[:-1][step], kk[1:][step])])
    k_ctl = None
    if ctl is not None:
        if obs is not None and np.any(obs.seq) and np.any(ctl.seq):
            by_seq = dict(zip(obs.seq.tolist(), k_obs.tolist()))
            k_ctl = np.array([by_seq.get(q, -1) for q in ctl.seq.tolist()], dtype=np.int64)
            miss = k_ctl < 0
            if np.any(miss):  # observer_state of that step lost by the recorder: the median offset
                off = int(np.median(obs.seq - k_obs))
                k_ctl[miss] = ctl.seq[miss] - off
        elif stamps and np.any(ctl.pub_ns):
            k_ctl = _last_published_before(ctl.pub_ns, disp.pub_ns, k_disp)
            method = "time stamps"
    return ControllerRows(k_obs, k_ctl, method, unseen)


def assemble_samples(session: RecordedSession, *, h: Optional[float] = None,
                     control_on_time: Optional[float] = None) -> SessionSamples:
    """The per-sample rows of a session (see :class:`SessionSamples`).

    ``/gear/plant_state`` gives the time grid (its t column; h from the
    scenario, else the median spacing).  The displacement y_k is matched to
    sample k through the plant's publisher sequence numbers (the plant
    publishes one displacement and one plant_state per sample), checked
    against x1 when there is no measurement noise; the estimates through the
    t column of ``/gear/observer_state`` (the sample the controller
    processed); the published control through the controller's sequence
    numbers (one control and one observer_state per sample).

    Raises ReportError if there is no plant_state.
    """
    ps = session.require("plant_state")
    try:
        t_raw = ps.column("t")
        cols = [ps.column(c) for c in ("x1", "x2", "x3", "v")]
    except KeyError as exc:
        raise ReportError(str(exc)) from None
    if h is None:
        h = scenario_h(session.scenario)
    if h is None:
        d = np.diff(np.unique(t_raw))
        if not len(d):
            raise ReportError(f"{session.path}: a single plant sample; cannot work out the sample time h")
        h = float(np.median(d))
    k_raw = _sample_numbers(t_raw, h)
    # one row per sample number (a re-sent sample keeps its first copy)
    k_unique, first = np.unique(k_raw, return_index=True)
    k0, k1 = int(k_unique[0]), int(k_unique[-1])
    n = k1 - k0 + 1
    idx_ps = k_unique - k0
    rows = {name: _scatter(n, idx_ps, c[first]) for name, c in zip(("x1", "x2", "x3", "v"), cols)}
    k = np.arange(k0, k1 + 1, dtype=np.int64)
    t = k * h
    gaps = n - len(k_unique)
    matched = {"plant_state": len(k_unique)}

    y = np.full(n, np.nan)
    disp = session.get("displacement")
    k_disp = None
    if disp is not None:
        k_disp, _ = _match_by_sequence(ps.seq[first], k_unique, disp.seq)
        if np.all(k_disp < 0):  # no sequence numbers: assume one per sample from the first plant sample
            k_disp = k0 + np.arange(len(disp), dtype=np.int64)
        y = _scatter(n, k_disp - k0, disp.values[:, 0])
        matched["displacement"] = int(np.count_nonzero(np.isfinite(y)))

    z = [np.full(n, np.nan) for _ in range(3)]
    v_cmd = np.full(n, np.nan)
    rows_c = controller_rows(session, h, k_disp)
    obs, ctl = session.get("observer_state"), session.get("control")
    if obs is not None:
        try:
            zc = [obs.column(c) for c in ("z1", "z2", "z3")]
            vc = obs.column("v")
        except KeyError as exc:
            raise ReportError(str(exc)) from None
        z = [_scatter(n, rows_c.k_obs - k0, c) for c in zc]
        v_cmd = _scatter(n, rows_c.k_obs - k0, vc)
        matched["observer_state"] = int(np.count_nonzero(np.isfinite(z[0])))
    if ctl is not None and rows_c.k_ctl is not None:
        v_from_ctl = _scatter(n, rows_c.k_ctl - k0, ctl.values[:, 0])
        have = np.isfinite(v_from_ctl)
        v_cmd[have] = v_from_ctl[have]
        matched["control"] = int(np.count_nonzero(have))
    unseen = np.zeros(n, bool)
    u_idx = rows_c.unseen - k0
    unseen[u_idx[(u_idx >= 0) & (u_idx < n)]] = True

    if control_on_time is not None:
        on, src = float(control_on_time), "given"
    elif "control_on_time" in session.scenario:
        val = session.scenario["control_on_time"]
        on = INF if val is None or str(val).lower() in ("never", "inf") else float(val)
        src = "scenario"
    else:
        cfg = (session.scenario.get("controller") or {})
        if "enabled" in cfg or "enable_time" in cfg:
            on = float(cfg.get("enable_time", 0.0)) if cfg.get("enabled", True) else INF
            src = "scenario controller.enable_time"
        else:
            nz = np.flatnonzero(np.isfinite(v_cmd) & (v_cmd != 0.0))
            on, src = (float(t[nz[0]]), "first non-zero control") if len(nz) else (INF, "no control seen")
    return SessionSamples(h=float(h), k=k, t=t, y=y, v_cmd=v_cmd, z1=z[0], z2=z[1], z3=z[2],
                          control_on_time=on, control_on_source=src, gaps=gaps, matched=matched,
                          controller_match=rows_c.method, unseen=unseen, **rows)


# =========================================================================== metrics
@dataclass
class SegmentWindow:
    """One segment of a session and the window its metrics are taken over (time units)."""

    name: str
    start: float
    stop: float
    window_start: float

    @property
    def length(self) -> float:
        return self.stop - self.start


@dataclass
class SessionMetrics:
    """Metrics of the two segments of a session.

    ``controlled`` carries the reductions against ``uncontrolled`` in its
    ``baseline_*`` / ``ptp_ratio`` / ``rms_vib_ratio`` fields (None when the
    session has only one segment).
    """

    uncontrolled: Optional[RunMetrics]
    controlled: Optional[RunMetrics]
    windows: dict[str, SegmentWindow]
    plant_params: GearParams
    config: ControllerConfig

    def runs(self) -> list[RunMetrics]:
        return [m for m in (self.uncontrolled, self.controlled) if m is not None]

    def to_dict(self) -> dict[str, Any]:
        return _json_safe({
            "uncontrolled": None if self.uncontrolled is None else self.uncontrolled.to_dict(),
            "controlled": None if self.controlled is None else self.controlled.to_dict(),
            "windows": {k: vars(w) for k, w in self.windows.items()},
            "plant": self.plant_params.to_dict(),
            "controller": self.config.to_dict(),
        })


def segment_windows(samples: SessionSamples, settle: Optional[float] = None) -> dict[str, SegmentWindow]:
    """The uncontrolled segment [t_0, t_on) and the controlled one [t_on, t_end] with their windows.

    ``settle``: time units skipped at the start of each segment before its metrics
    window; default: half of the segment.  A segment shorter than 2 samples is left out.
    Raises ReportError if ``settle`` leaves a segment empty.
    """
    t0, t1 = float(samples.t[0]), float(samples.t[-1])
    on = samples.control_on_time
    out: dict[str, SegmentWindow] = {}
    eps = 1e-9 * samples.h
    segs = []
    if on > t0 + eps:
        segs.append(("uncontrolled", t0, min(on - samples.h, t1)))
    if on <= t1 + eps:
        segs.append(("controlled", max(on, t0), t1))
    for name, a, b in segs:
        if b - a < samples.h - eps:
            continue
        if settle is None:
            w0 = a + 0.5 * (b - a)
        else:
            w0 = a + float(settle)
            if w0 > b - samples.h + eps:
                raise ReportError(f"--settle {settle:g} leaves nothing of the {name} segment "
                                  f"(t = {a:g} .. {b:g}, {b - a:g} time units)")
        out[name] = SegmentWindow(name, a, b, samples.t[np.searchsorted(samples.t, w0 - eps)])
    return out


def session_metrics(samples: SessionSamples, plant_params: GearParams, config: ControllerConfig, *,
                    settle: Optional[float] = None) -> SessionMetrics:
    """:func:`gear_adrc.metrics.compute_metrics` of each segment over its window, with the reductions.

    The reductions are those of :class:`RunMetrics`: ``ptp_ratio`` =
    peak-to-peak of u (controlled window) / peak-to-peak of u (uncontrolled
    window), likewise for the RMS of u about its mean.
    """
    windows = segment_windows(samples, settle)
    ms: dict[str, RunMetrics] = {}
    for name, w in windows.items():
        mask = (samples.t >= w.start - 1e-9 * samples.h) & (samples.t <= w.stop + 1e-9 * samples.h)
        on = INF if name == "uncontrolled" else samples.control_on_time
        r = samples.result(mask, plant_params, config, control_on_time=on)
        ms[name] = compute_metrics(r, w.window_start)
    c, u = ms.get("controlled"), ms.get("uncontrolled")
    if c is not None and u is not None:
        c.baseline_u_ptp = u.u_ptp
        c.baseline_u_rms_vib = u.u_rms_vib
        c.baseline_mesh_fraction = u.mesh_fraction
        c.baseline_separations = u.separations
        c.baseline_backside_impacts = u.backside_impacts
        c.ptp_ratio = c.u_ptp / u.u_ptp if u.u_ptp > 0 else INF
        c.rms_vib_ratio = c.u_rms_vib / u.u_rms_vib if u.u_rms_vib > 0 else INF
    return SessionMetrics(u, c, windows, plant_params, config)


def format_session_table(m: SessionMetrics) -> str:
    """The metrics table of :func:`gear_adrc.metrics.format_table`, one row per segment."""
    table = format_table(m.runs()).splitlines()
    names = [n for n in ("uncontrolled", "controlled") if getattr(m, n) is not None]
    width = max(len(n) for n in ("segment", *names))
    out = ["segment".ljust(width) + "  " + table[0], "-" * width + "  " + table[1]]
    for n, line in zip(names, table[2:]):
        out.append(n.ljust(width) + "  " + line)
    return "\n".join(out)


# =========================================================================== Poincaré
@dataclass
class PoincareSection:
    """Stroboscopic samples u(nT), u'(nT), T = 2π/ω, by cubic Hermite interpolation on the sample grid."""

    n: np.ndarray
    t: np.ndarray
    u: np.ndarray
    du: np.ndarray
    omega: float


def poincare_section(t: np.ndarray, u: np.ndarray, du: np.ndarray, omega: float, *, start: float = -INF,
                     stop: float = INF, h: Optional[float] = None) -> PoincareSection:
    """u and u' at t = nT, T = 2π/ω, for start <= nT <= stop.

    Parameters
    ----------
    t : sample times, increasing, shape (n,).
    u, du : u and u' at those times, shape (n,).  u' makes the interpolation cubic
        Hermite (error O(h^4)); NaN rows are skipped.
    omega : the mesh frequency (> 0).
    h : sample time; an interval longer than 1.5 h (a gap) gives no section point.

    Returns
    -------
    PoincareSection with arrays of shape (m,).
    """
    if not omega > 0:
        raise ValueError(f"omega must be > 0, got {omega!r}")
    period = 2.0 * math.pi / omega
    ok = np.isfinite(u) & np.isfinite(du)
    t, u, du = t[ok], u[ok], du[ok]
    empty = PoincareSection(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0), float(omega))
    if len(t) < 2:
        return empty
    lo, hi = max(start, t[0]), min(stop, t[-1])
    n = np.arange(math.ceil(lo / period - 1e-12), math.floor(hi / period + 1e-12) + 1, dtype=np.int64)
    tn = n * period
    i = np.clip(np.searchsorted(t, tn, side="right") - 1, 0, len(t) - 2)
    dt = t[i + 1] - t[i]
    if h is not None:
        keep = dt <= 1.5 * h
        n, tn, i, dt = n[keep], tn[keep], i[keep], dt[keep]
    s = (tn - t[i]) / dt
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    un = h00 * u[i] + h10 * dt * du[i] + h01 * u[i + 1] + h11 * dt * du[i + 1]
    # derivative of the Hermite cubic
    d00 = (6 * s**2 - 6 * s) / dt
    d10 = 3 * s**2 - 4 * s + 1
    d01 = (-6 * s**2 + 6 * s) / dt
    d11 = 3 * s**2 - 2 * s
    dun = d00 * u[i] + d10 * du[i] + d01 * u[i + 1] + d11 * du[i + 1]
    return PoincareSection(n, tn, un, dun, float(omega))


# =========================================================================== latency
@dataclass
class LatencyStats:
    """Loop latency per control message, s (see the module docstring for the definition).

    Attributes
    ----------
    k : sample numbers of the controls matched to their displacement, shape (m,).
    source_s : control source time - displacement source time.
    receive_s : the same with the recorder's receive times (MCAP log times).
    diagnostics : the last row of /gear/plant/diagnostics (label -> value), if recorded.
    controller_diagnostics : likewise for /gear/controller/diagnostics.
    """

    k: np.ndarray
    source_s: np.ndarray
    receive_s: np.ndarray
    diagnostics: dict[str, float]
    controller_diagnostics: dict[str, float]

    def stats(self, which: str = "source") -> dict[str, float]:
        a = self.source_s if which == "source" else self.receive_s
        a = a[np.isfinite(a)]
        if not len(a):
            return {"count": 0}
        return {"count": int(len(a)), "mean_s": float(a.mean()), "p50_s": float(np.percentile(a, 50)),
                "p95_s": float(np.percentile(a, 95)), "p99_s": float(np.percentile(a, 99)),
                "max_s": float(a.max()), "min_s": float(a.min())}


def _last_row(d: Optional[TopicData]) -> dict[str, float]:
    if d is None:
        return {}
    row = d.values[-1]
    return {lab: float(v) for lab, v in zip(d.labels, row) if np.isfinite(v)}


def loop_latency(session: RecordedSession, samples: SessionSamples) -> LatencyStats:
    """Latency of every control message that can be matched to its displacement.

    The control of sample k is identified through ``/gear/observer_state``
    (its t column, same publisher as the control) or, without it, through
    the controller's sequence numbers; the displacement of sample k through
    the plant's sequence numbers (see :func:`assemble_samples`).
    """
    diag = _last_row(session.get("plant_diagnostics"))
    cdiag = _last_row(session.get("controller_diagnostics"))
    empty = LatencyStats(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), diag, cdiag)
    disp, ctl, ps = session.get("displacement"), session.get("control"), session.get("plant_state")
    if disp is None or ctl is None or ps is None:
        return empty
    h = samples.h
    k_ps = _sample_numbers(ps.column("t"), h)
    k_disp, _ = _match_by_sequence(ps.seq, k_ps, disp.seq)
    k_ctl = controller_rows(session, h, k_disp if not np.all(k_disp < 0) else None).k_ctl
    if k_ctl is None:
        return empty
    if np.all(k_disp < 0) or np.all(k_ctl < 0):
        return empty
    # first displacement of each sample number
    kd, first = np.unique(k_disp, return_index=True)
    pos = np.searchsorted(kd, k_ctl)
    pos = np.clip(pos, 0, len(kd) - 1)
    ok = kd[pos] == k_ctl
    j = first[pos[ok]]
    src = (ctl.pub_ns[ok] - disp.pub_ns[j]) * 1e-9
    rcv = (ctl.log_ns[ok] - disp.log_ns[j]) * 1e-9
    return LatencyStats(k_ctl[ok], src, rcv, diag, cdiag)


# =========================================================================== figures
def _mesh_lines(ax: Any, u_min: float) -> None:
    ax.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    if u_min < -0.5:
        ax.axhline(-1.0, color="tab:red", lw=0.6, ls=":")


_UC, _C, _TRUE, _EST = "0.45", "tab:blue", "k", "tab:orange"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _seg_mask(samples: SessionSamples, w: SegmentWindow, *, window_only: bool) -> np.ndarray:
    a = w.window_start if window_only else w.start
    eps = 1e-9 * samples.h
    return (samples.t >= a - eps) & (samples.t <= w.stop + eps)


def plot_time_history(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
                      title: str = "") -> Path:
    """u(t) and the applied v(t) over the whole session; switch-on and metrics windows marked."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5.6), sharex=True)
    for name, w in windows.items():
        m = _seg_mask(samples, w, window_only=False)
        col = _UC if name == "uncontrolled" else _C
        a1.plot(samples.t[m], samples.x1[m], color=col, lw=0.7, label=f"u, {name}")
        a2.plot(samples.t[m], samples.v[m], color=col, lw=0.7)
        for ax in (a1, a2):
            ax.axvspan(w.window_start, w.stop, color=col, alpha=0.07, lw=0)
    if math.isfinite(samples.control_on_time):
        for ax in (a1, a2):
            ax.axvline(samples.control_on_time, color="tab:green", lw=1.0, ls="-.")
        a1.text(samples.control_on_time, 1.0, " control on", transform=a1.get_xaxis_transform(),
                va="top", fontsize=8, color="tab:green")
    _mesh_lines(a1, float(np.nanmin(samples.x1)))
    a1.set_ylabel("u (true)")
    a2.set_ylabel("v applied")
    a2.set_xlabel("t (dimensionless)")
    a1.legend(loc="upper right", fontsize=8)
    for ax in (a1, a2):
        ax.grid(alpha=0.25, lw=0.5)
    a1.set_title(title or "time history (shaded: metrics windows)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_phase(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
               sections: Mapping[str, PoincareSection] | None = None) -> Path:
    """Phase diagram (u, u') of each segment's metrics window, Poincaré points on top."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    for name, w in windows.items():
        m = _seg_mask(samples, w, window_only=True)
        col = _UC if name == "uncontrolled" else _C
        ax.plot(samples.x1[m], samples.x2[m], color=col, lw=0.6, label=name)
        if sections and name in sections and len(sections[name].u):
            s = sections[name]
            ax.plot(s.u, s.du, "o", ms=3.5, color="tab:red" if name == "uncontrolled" else "tab:purple",
                    label=f"u(nT), {name}")
    ax.axvline(1.0, color="tab:red", lw=0.6, ls="--")
    if np.nanmin(samples.x1) < -0.5:
        ax.axvline(-1.0, color="tab:red", lw=0.6, ls=":")
    ax.set_xlabel("u")
    ax.set_ylabel("u'")
    ax.set_title("phase diagram over the metrics windows", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.25, lw=0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_poincare(sections: Mapping[str, PoincareSection], path: str | os.PathLike) -> Path:
    """Poincaré section: (u(nT), u'(nT)) per segment and u(nT) against n."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    for name, s in sections.items():
        col = _UC if name == "uncontrolled" else _C
        a1.plot(s.u, s.du, "o", ms=3.5, color=col, label=f"{name} ({len(s.u)} points)")
        a2.plot(s.n, s.u, "o", ms=3.0, color=col, label=name)
    omega = next(iter(sections.values())).omega if sections else float("nan")
    a1.set_xlabel("u(nT)")
    a1.set_ylabel("u'(nT)")
    a1.set_title(f"Poincaré section, T = 2π/ω, ω = {omega:g}", fontsize=10)
    a2.set_xlabel("n (periods)")
    a2.set_ylabel("u(nT)")
    a2.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    a2.set_title("stroboscopic samples over time", fontsize=10)
    for ax in (a1, a2):
        ax.grid(alpha=0.25, lw=0.5)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_segments(samples: SessionSamples, windows: Mapping[str, SegmentWindow], metrics: SessionMetrics,
                  path: str | os.PathLike, span: float = 40.0) -> Path:
    """Uncontrolled against controlled: the last ``span`` time units of each segment on one time axis."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.6), sharex=True)
    for name, w in windows.items():
        a = max(w.window_start, w.stop - span)
        m = (samples.t >= a - 1e-9) & (samples.t <= w.stop + 1e-9)
        col = _UC if name == "uncontrolled" else _C
        mm = getattr(metrics, name)
        label = f"{name}: t = {a:.0f}..{w.stop:.0f}"
        if mm is not None:
            label += f", ptp {mm.u_ptp:.3g}, mesh {100 * mm.mesh_fraction:.0f} %"
        a1.plot(samples.t[m] - a, samples.x1[m], color=col, lw=1.0, label=label)
        a2.plot(samples.t[m] - a, samples.v[m], color=col, lw=0.8)
    _mesh_lines(a1, float(np.nanmin(samples.x1)))
    c = metrics.controlled
    if c is not None and c.ptp_reduction is not None:
        a1.set_title(f"uncontrolled against controlled: peak-to-peak {100 * c.ptp_reduction:.1f} % smaller, "
                     f"RMS about the mean {100 * c.rms_vib_reduction:.1f} % smaller", fontsize=10)
    else:
        a1.set_title("segments of the session", fontsize=10)
    a1.set_ylabel("u")
    a2.set_ylabel("v applied")
    a2.set_xlabel("time since the start of the shown span")
    a1.legend(fontsize=8, loc="upper right")
    for ax in (a1, a2):
        ax.grid(alpha=0.25, lw=0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def aligned_estimates(samples: SessionSamples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Estimates shifted to the time they refer to: row k = estimate of x(t_k) made from y_{k-1}."""
    out = []
    for z in (samples.z1, samples.z2, samples.z3):
        a = np.full_like(z, np.nan)
        a[1:] = z[:-1]
        out.append(a)
    return out[0], out[1], out[2]


def plot_observer(samples: SessionSamples, windows: Mapping[str, SegmentWindow], path: str | os.PathLike,
                  span: float = 20.0, extended: Optional[np.ndarray] = None) -> Path:
    """Estimates z1, z2, z3 (aligned to the time they refer to) against the truth x1, x2, x3.

    One column per segment, its last ``span`` time units; ``extended`` replaces x3 as the
    truth of z3 (for the 'plain' observer: the whole right-hand side).
    """
    plt = _plt()
    names = list(windows)
    fig, axes = plt.subplots(3, max(len(names), 1), figsize=(5.0 * max(len(names), 1), 7.2), squeeze=False)
    est = aligned_estimates(samples)
    truth = (samples.x1, samples.x2, samples.x3 if extended is None else extended)
    labels = (("x1 = u", "z1"), ("x2 = u'", "z2"), ("x3", "z3"))
    for j, name in enumerate(names):
        w = windows[name]
        a = max(w.start, w.stop - span)
        m = (samples.t >= a - 1e-9) & (samples.t <= w.stop + 1e-9)
        for i in range(3):
            ax = axes[i, j]
            ax.plot(samples.t[m], truth[i][m], color=_TRUE, lw=1.5, label=f"true {labels[i][0]}")
            ax.plot(samples.t[m], est[i][m], color=_EST, lw=0.9, ls="--", label=f"estimate {labels[i][1]}")
            e = est[i][m] - truth[i][m]
            if np.any(np.isfinite(e)):
                ax.text(0.02, 0.04, f"max |{labels[i][1]} - x{i + 1}| = {np.nanmax(np.abs(e)):.2g}",
                        transform=ax.transAxes, fontsize=7.5,
                        bbox=dict(facecolor="white", alpha=0.8, lw=0, pad=1.5))
            if i == 0:
                ax.set_title(f"{name} segment", fontsize=10)
                ax.legend(fontsize=7, loc="upper right")
            if j == 0:
                ax.set_ylabel(labels[i][0])
            ax.grid(alpha=0.25, lw=0.5)
        axes[2, j].set_xlabel("t (dimensionless)")
    fig.suptitle("observer estimates against the plant's truth (recorded)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_latency(lat: LatencyStats, path: str | os.PathLike) -> Path:
    """Histograms of the loop latency, microseconds: from the source times (left; the loop's own
    latency) and from the recorder's receive times (right; includes the recorder's queueing)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    panels = ((lat.source_s, "tab:blue", "source times: y_k published -> v_k published"),
              (lat.receive_s, "tab:orange", "recorder receive times of y_k and v_k"))
    for ax, (arr, col, name) in zip(axes, panels):
        a = arr[np.isfinite(arr)] * 1e6
        if len(a):
            hi = max(float(np.percentile(a, 99.5)), 1.0)
            lo = min(0.0, float(a.min()))
            ax.hist(np.clip(a, lo, hi), bins=80, range=(lo, hi), color=col, alpha=0.8)
            for q, ls in ((50, "-"), (99, "--")):
                ax.axvline(np.percentile(a, q), color="k", lw=0.8, ls=ls)
            ax.set_title(f"{name}\nmedian {np.median(a):.0f} µs (—), p99 {np.percentile(a, 99):.0f} µs (- -), "
                         f"max {a.max():.0f} µs", fontsize=9)
        else:
            ax.set_title(f"{name}: no matched samples", fontsize=9)
        ax.set_xlabel("µs (values above the 99.5th percentile in the last bin)")
        ax.grid(alpha=0.25, lw=0.5)
    axes[0].set_ylabel("samples")
    fig.suptitle(f"loop latency per sample ({len(lat.k)} controls matched to their measurement)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


# =========================================================================== the report
@dataclass
class Report:
    """What :func:`make_report` computed and wrote."""

    session: RecordedSession
    samples: SessionSamples
    metrics: SessionMetrics
    sections: dict[str, PoincareSection]
    latency: LatencyStats
    files: dict[str, Path]

    @property
    def expected_samples(self) -> Optional[int]:
        """The plant samples the session ran (its ``max_samples``), None if the scenario does not say."""
        v = (self.session.scenario.get("plant") or {}).get("max_samples")
        return int(v) if isinstance(v, (int, float)) and v > 0 else None

    def count_text(self) -> str:
        """'N of M plant samples recorded (K missing)', or 'N samples, K missing' without a known M."""
        s = self.samples
        recorded = len(s) - s.gaps
        exp = self.expected_samples
        if exp is not None:
            return f"{recorded} of {exp} plant samples recorded ({max(exp - recorded, 0)} missing)"
        return f"{len(s)} samples, {s.gaps} missing"

    def summary_lines(self) -> list[str]:
        """The lines printed by ``gear-sim report``: settings, the metrics table, key figures."""
        s, m, lat = self.samples, self.metrics, self.latency
        p = m.plant_params
        c = m.config
        on = "never" if math.isinf(s.control_on_time) else f"{s.control_on_time:g}"
        missed = int(np.count_nonzero(s.unseen))
        lines = [f"session {self.session.path}: {self.count_text()} (h = {s.h:g}, t = {s.t[0]:g} .. {s.t[-1]:g}); "
                 f"omega = {p.omega:g} (band {band_of(p.omega)}); control on at t = {on} "
                 f"({s.control_on_source})"
                 + (f"; the controller missed {missed} measurement(s)" if missed else ""),
                 f"controller: observer {c.observer}, beta = {c.gains[0]:g}/{c.gains[1]:g}/{c.gains[2]:g}; "
                 + ", ".join(f"{n} window t >= {w.window_start:g}" for n, w in m.windows.items()),
                 format_session_table(m)]
        cm = m.controlled
        if cm is not None and cm.ptp_reduction is not None:
            lines.append(f"reduction (controlled vs uncontrolled segment): peak-to-peak {100 * cm.ptp_reduction:.1f} %, "
                         f"RMS about the mean {100 * cm.rms_vib_reduction:.1f} %; in mesh "
                         f"{100 * cm.baseline_mesh_fraction:.1f} % -> {100 * cm.mesh_fraction:.1f} %")
        st = lat.stats("source")
        if st.get("count"):
            rt = lat.stats("receive")
            lines.append(f"loop latency (y_k published -> v_k published, {st['count']} samples): median "
                         f"{st['p50_s'] * 1e6:.0f} us, p99 {st['p99_s'] * 1e6:.0f} us, max {st['max_s'] * 1e6:.0f} us; "
                         f"at the recorder: median {rt['p50_s'] * 1e6:.0f} us")
        d = lat.diagnostics
        if d:
            parts = []
            if "rate_hz_achieved" in d:
                parts.append(f"{d['rate_hz_achieved']:.0f} samples/s")
            if "rtt_p50_us" in d:
                parts.append(f"round trip p50 {d['rtt_p50_us']:.0f} us, p99 {d.get('rtt_p99_us', float('nan')):.0f} us")
            for key, label in (("deadline_misses", "deadline misses"), ("failsafe_samples", "fail-safe samples"),
                               ("controls_clamped", "clamped controls"), ("lost_answers", "lost answers")):
                if key in d:
                    parts.append(f"{label} {d[key]:.0f}")
            lines.append("plant's loop statistics (last /gear/plant/diagnostics): " + ", ".join(parts))
        return lines


def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{x:.10g}" if isinstance(x, (float, np.floating)) else x for x in row])
    return path


def _fmt_pct(x: Optional[float]) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def write_markdown(report: Report, path: str | os.PathLike) -> Path:
    """A short Markdown summary: the session, the metrics of both segments, latency, the figures."""
    s, m, lat = report.samples, report.metrics, report.latency
    scn = report.session.scenario
    p = m.plant_params
    lines = [f"# Session report: {report.session.path.name}", ""]
    lines.append(f"- scenario: {scn.get('scenario', '-')} ({report.session.scenario_source or 'no scenario record'})")
    if scn.get("mode"):
        realtime = scn.get("mode") == "realtime" and isinstance(scn.get("rate_hz"), (int, float))
        lines.append(f"- mode: {scn.get('mode')}" + (f", {scn['rate_hz']:g} samples per second" if realtime else ""))
    lines.append(f"- plant: omega = {p.omega:g} (band {band_of(p.omega)}), xi = {p.xi:g}, k1 = {p.k1:g}, "
                 f"fe = {p.fe:g}, fav = {p.fav:g}")
    c = m.config
    lines.append(f"- controller: observer `{c.observer}`, h = {c.h:g}, beta = {c.gains[0]:g} / {c.gains[1]:g} / "
                 f"{c.gains[2]:g}")
    on = "never" if math.isinf(s.control_on_time) else f"t = {s.control_on_time:g}"
    lines.append(f"- {report.count_text()}, t = {s.t[0]:g} .. {s.t[-1]:g}; control on at {on} "
                 f"({s.control_on_source})")
    lines.append("- messages matched per sample: " + ", ".join(f"{k} {v}" for k, v in s.matched.items())
                 + f"; controller messages matched by the {s.controller_match}")
    if np.any(s.unseen):
        lines.append(f"- the controller never received {int(np.count_nonzero(s.unseen))} measurement(s) "
                     f"(it fell behind the loop topic's history)")
    lines += ["", "## Metrics", "",
              "| | " + " | ".join(n for n in m.windows) + " |",
              "|---|" + "---|" * len(m.windows)]

    def row(label: str, fn: Callable[[RunMetrics], str]) -> str:
        return f"| {label} | " + " | ".join(fn(getattr(m, n)) for n in m.windows) + " |"

    lines += [
        row("metrics window", lambda r: f"t = {r.settle_time:g} .. {r.duration:g} ({r.n_window} samples)"),
        row("u mean", lambda r: f"{r.u_mean:.4f}"),
        row("u min / max", lambda r: f"{r.u_min:.4f} / {r.u_max:.4f}"),
        row("u peak-to-peak", lambda r: f"{r.u_ptp:.4f}"),
        row("u RMS (about the mean)", lambda r: f"{r.u_rms:.4f} ({r.u_rms_vib:.5f})"),
        row("time in mesh (u > 1)", lambda r: f"{100 * r.mesh_fraction:.1f} %"),
        row("tooth separations", lambda r: f"{r.separations}"),
        row("back-side impacts", lambda r: f"{r.backside_impacts}"),
        row("v RMS / max", lambda r: f"{r.v_rms:.4f} / {r.v_max_abs:.4f}"),
        row("max \\|z1-x1\\|, \\|z2-x2\\|, \\|z3-x3\\|",
            lambda r: ", ".join(f"{e:.2e}" for e in r.err_max)),
        row("RMS \\|z_i-x_i\\|", lambda r: ", ".join(f"{e:.2e}" for e in r.err_rms)),
    ]
    cm = m.controlled
    if cm is not None and cm.ptp_reduction is not None:
        lines += ["", f"Controlled against uncontrolled segment: peak-to-peak {_fmt_pct(cm.ptp_reduction)} smaller, "
                      f"RMS about the mean {_fmt_pct(cm.rms_vib_reduction)} smaller."]
    st = lat.stats("source")
    lines += ["", "## Loop latency", ""]
    if st.get("count"):
        rt = lat.stats("receive")
        lines += [f"Per sample, the source time of v_k minus that of y_k (plant publishes y_k -> DDS -> "
                  f"controller -> v_k published), {st['count']} samples: median {st['p50_s'] * 1e6:.0f} µs, "
                  f"p95 {st['p95_s'] * 1e6:.0f} µs, p99 {st['p99_s'] * 1e6:.0f} µs, max {st['max_s'] * 1e6:.0f} µs. "
                  f"The same from the recorder's receive times: median {rt['p50_s'] * 1e6:.0f} µs, "
                  f"p99 {rt['p99_s'] * 1e6:.0f} µs."]
    else:
        lines.append("No control message could be matched to its displacement.")
    if lat.diagnostics:
        lines += ["", "Last plant diagnostics (/gear/plant/diagnostics): "
                  + ", ".join(f"{k} = {v:g}" for k, v in lat.diagnostics.items())]
    if lat.controller_diagnostics:
        lines += ["", "Last controller diagnostics: "
                  + ", ".join(f"{k} = {v:g}" for k, v in lat.controller_diagnostics.items())]
    lines += ["", "## Figures", ""]
    for key, f in report.files.items():
        if f.suffix == ".png":
            lines.append(f"- {key}: ![{key}]({f.name})")
    lines += ["", "Numbers beside the figures: " + ", ".join(f"`{f.name}`" for f in report.files.values()
                                                           if f.suffix != ".png") + "."]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def make_report(mcap_path: str | os.PathLike, out_dir: str | os.PathLike, *, omega: Optional[float] = None,
                settle: Optional[float] = None, control_on_time: Optional[float] = None, namespace: str = "",
                scenario_path: Optional[str | os.PathLike] = None, span: float = 40.0,
                log: Callable[[str], None] = lambda s: None) -> Report:
    """Load a session, compute its metrics, write figures, numbers and ``report.md`` into ``out_dir``.

    Parameters
    ----------
    mcap_path : the recorded session.
    out_dir : an existing, writable folder.
    omega : mesh frequency (default: the scenario's).
    settle : time units skipped at the start of each segment (default: half of it).
    control_on_time : time the control switched on (default: the scenario's, else the first non-zero control).
    namespace : the loop's namespace.
    scenario_path : a scenario YAML instead of the one found beside / in the recording.
    span : time units shown in the zoomed figures.
    log : where progress lines go.

    Files written: ``time_history.png``, ``phase.png``, ``poincare.png``,
    ``segments.png``, ``observer.png``, ``latency.png``; ``samples.npz`` (every
    per-sample array), ``metrics.json``, ``metrics.csv``, ``poincare.csv``,
    ``latency.csv``; ``report.md``.
    """
    out = Path(out_dir)
    log(f"reading {mcap_path}")
    session = load_session(mcap_path, namespace=namespace, scenario_path=scenario_path)
    plant = scenario_plant_params(session.scenario, omega)
    config = scenario_controller_config(session.scenario)
    samples = assemble_samples(session, control_on_time=control_on_time)
    if len(samples) < 4:
        raise ReportError(f"{session.path}: only {len(samples)} plant sample(s) recorded")
    log(f"{len(samples)} samples; computing metrics")
    metrics = session_metrics(samples, plant, config, settle=settle)
    if not metrics.windows:
        raise ReportError(f"{session.path}: no segment of 2 samples or more")
    sections = {name: poincare_section(samples.t, samples.x1, samples.x2, plant.omega,
                                       start=w.window_start, stop=w.stop, h=samples.h)
                for name, w in metrics.windows.items()}
    lat = loop_latency(session, samples)
    files: dict[str, Path] = {}
    log("writing figures")
    title = (f"session {session.path.name}: ω = {plant.omega:g} (band {band_of(plant.omega)}), observer "
             f"{config.observer}")
    files["time history"] = plot_time_history(samples, metrics.windows, out / "time_history.png", title)
    files["phase diagram"] = plot_phase(samples, metrics.windows, out / "phase.png", sections)
    files["Poincaré section"] = plot_poincare(sections, out / "poincare.png")
    files["uncontrolled against controlled"] = plot_segments(samples, metrics.windows, metrics,
                                                             out / "segments.png", span=span)
    extended = None
    if config.observer == "plain":
        extended = samples.result(np.ones(len(samples), bool), plant, config).extended_state()
    files["observer estimates against truth"] = plot_observer(samples, metrics.windows, out / "observer.png",
                                                              span=min(span, 20.0), extended=extended)
    files["loop latency"] = plot_latency(lat, out / "latency.png")
    files["samples"] = samples.save_npz(out / "samples.npz")
    doc = metrics.to_dict()
    doc["session"] = str(session.path)
    doc["scenario"] = session.scenario
    doc["scenario_source"] = session.scenario_source
    doc["samples"] = {"n": len(samples), "h": samples.h, "gaps": samples.gaps, "matched": samples.matched,
                      "controller_match": samples.controller_match,
                      "controller_missed": int(np.count_nonzero(samples.unseen)),
                      "control_on_time": samples.control_on_time, "control_on_source": samples.control_on_source}
    doc["latency"] = {"definition": "source time of v_k minus source time of y_k (s); receive: the same with "
                                    "the recorder's receive times",
                      "source": lat.stats("source"), "receive": lat.stats("receive"),
                      "plant_diagnostics": lat.diagnostics, "controller_diagnostics": lat.controller_diagnostics}
    files["metrics (JSON)"] = out / "metrics.json"
    files["metrics (JSON)"].write_text(json.dumps(_json_safe(doc), indent=2, default=str) + "\n")
    from gear_adrc.metrics import save_csv
    runs = metrics.runs()
    files["metrics (CSV)"] = save_csv(runs, out / "metrics.csv")
    pc_rows = [(name, s) for name, s in sections.items()]
    files["Poincaré points"] = _write_csv(
        out / "poincare.csv", ("segment", "n", "t", "u", "du"),
        (np.concatenate([[name] * len(s.n) for name, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.n for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.t for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.u for _, s in pc_rows]) if pc_rows else [],
         np.concatenate([s.du for _, s in pc_rows]) if pc_rows else []))
    files["latency per sample"] = _write_csv(out / "latency.csv", ("k", "source_s", "receive_s"),
                                             (lat.k, lat.source_s, lat.receive_s))
    rep = Report(session, samples, metrics, sections, lat, files)
    rep.files["summary"] = write_markdown(rep, out / "report.md")
    return rep


# =========================================================================== offline sessions
def write_offline_session(result: ClosedLoopResult, path: str | os.PathLike, *, rate_hz: float = 100.0,
                          latency_s: float = 2e-4, start_ns: int = 1_700_000_000_000_000_000,
                          diagnostics_every: int = 100) -> Path:
    """Write an offline closed-loop run as the ROS loop's topics into an MCAP file (real CDR messages).

    Per sample k, in this order, with source times ``start + k/rate_hz``
    (control: ``+ latency_s``) and receive times 50 µs later: ``/clock``
    (t_k), ``/gear/displacement`` (y_k), ``/gear/plant_state`` (t_k, x1, x2, x3
    and the v applied over [t_k, t_k + h)), ``/gear/control`` (v_k),
    ``/gear/observer_state`` (t_k and the estimates after the update with
    y_k, v_k); every ``diagnostics_every`` samples a ``/gear/plant/diagnostics``
    row.  Sequence numbers count from 1 per topic.  Useful to compare an
    offline run with a ROS session through the same report.
    """
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    from gear_sim.recording.writer import McapSessionWriter

    def arr(label: str, values: Iterable[float]) -> bytes:
        m = Float64MultiArray()
        vals = [float(x) for x in values]
        m.layout.dim = [MultiArrayDimension(label=label, size=len(vals), stride=len(vals))]
        m.data = vals
        return serialize_message(m)

    w = McapSessionWriter(path)
    ids = {name: w.add_channel(topic, typ) for name, topic, typ in (
        ("clock", "/clock", "rosgraph_msgs/msg/Clock"),
        ("displacement", "/gear/displacement", "std_msgs/msg/Float64"),
        ("plant_state", "/gear/plant_state", "std_msgs/msg/Float64MultiArray"),
        ("control", "/gear/control", "std_msgs/msg/Float64"),
        ("observer_state", "/gear/observer_state", "std_msgs/msg/Float64MultiArray"),
        ("plant_diagnostics", "/gear/plant/diagnostics", "std_msgs/msg/Float64MultiArray"))}
    seq = {name: 0 for name in ids}
    dt_ns = int(round(1e9 / rate_hz))
    lat_ns = int(round(latency_s * 1e9))

    def put(name: str, data: bytes, pub: int) -> None:
        seq[name] += 1
        w.write(ids[name], data, pub + 50_000, pub, seq[name])

    try:
        for k in range(len(result.t)):
            base = start_ns + k * dt_ns
            tk = float(result.t[k])
            c = Clock()
            sec = int(math.floor(tk))
            c.clock.sec, c.clock.nanosec = sec, int(round((tk - sec) * 1e9))
            put("clock", serialize_message(c), base)
            put("displacement", serialize_message(Float64(data=float(result.y[k]))), base + 1000)
            put("plant_state", arr("t,x1,x2,x3,v", (tk, result.x1[k], result.x2[k], result.x3[k], result.v[k])),
                base + 2000)
            put("control", serialize_message(Float64(data=float(result.v_cmd[k]))), base + 1000 + lat_ns)
            put("observer_state", arr("t,z1,z2,z3,v", (tk, result.z1[k], result.z2[k], result.z3[k],
                                                        result.v_cmd[k])), base + 2000 + lat_ns)
            if diagnostics_every and k % diagnostics_every == diagnostics_every - 1:
                put("plant_diagnostics", arr("samples,rate_hz,late_samples", (k + 1, rate_hz, 0.0)), base + 3000)
    except BaseException:
        w.abort()
        raise
    return w.close()
