"""Which plant sample k each recorded message belongs to.

The plant publishes one displacement per sample and one plant_state per sample
(with ``state_publish_every`` N, per N-th sample), the controller one control
per measurement it processes and one observer_state with it (or per N-th);
publisher sequence numbers, the t columns and the source time stamps tie
them together (see :func:`displacement_samples`, :func:`controller_rows`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from gear_loop.report.recording import RecordedSession, TopicData


def sample_numbers(t: np.ndarray, h: float) -> np.ndarray:
    return np.rint(t / h).astype(np.int64)


def row_spacing(k: np.ndarray) -> int:
    """N of a topic published for every N-th sample (``state_publish_every``): the greatest common divisor
    of the steps between its sample numbers ``k`` (1 for fewer than two distinct samples)."""
    d = np.diff(np.unique(k))
    return int(np.gcd.reduce(d)) if len(d) else 1


def displacement_samples(ps_seq: np.ndarray, ps_pub_ns: np.ndarray, k_ps: np.ndarray, disp: TopicData,
                         every: int = 1) -> np.ndarray:
    """Sample numbers of the displacements (-1 each when they cannot be told) from the plant's sequence
    numbers.

    ``ps_seq``, ``ps_pub_ns``, ``k_ps``: the plant_state messages' sequence numbers, source times and
    sample numbers, published every ``every`` samples.  Every sample: plant_state and displacement
    count one message a sample, so the offset of sequence number to sample is the same: the median of
    the plant_state messages'.  Every N-th: the state row of sample k goes out after y_{k+1} and
    before y_{k+2}, so the last displacement published before it (source time stamps, one process's
    clock) is y_{k+1}; the offset is the median over those pairs.
    """
    unknown = np.full(len(disp), -1, dtype=np.int64)
    if every == 1:
        if len(ps_seq) == 0 or not np.any(ps_seq) or not np.any(disp.seq):
            return unknown
        return disp.seq - int(np.median(ps_seq - k_ps))
    if not (len(ps_pub_ns) and np.any(ps_pub_ns) and np.any(disp.pub_ns) and np.any(disp.seq)):
        return unknown
    seq_next = last_published_before(ps_pub_ns, disp.pub_ns, disp.seq)
    ok = seq_next > 0
    if not np.any(ok):
        return unknown
    return disp.seq - int(np.median(seq_next[ok] - (k_ps[ok] + 1)))


def last_published_before(pub_ns: np.ndarray, ref_pub_ns: np.ndarray, ref_k: np.ndarray) -> np.ndarray:
    """For each time in ``pub_ns``: the sample number of the last reference message published at or
    before it (-1 if none).  ``ref_pub_ns`` / ``ref_k``: the plant's displacements."""
    order = np.argsort(ref_pub_ns, kind="stable")
    rp, rk = ref_pub_ns[order], ref_k[order]
    idx = np.searchsorted(rp, pub_ns, side="right") - 1
    out = np.full(len(pub_ns), -1, dtype=np.int64)
    ok = idx >= 0
    out[ok] = rk[idx[ok]]
    return out


def nondecreasing_fit(d: np.ndarray) -> np.ndarray:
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
    -1: unknown), how they were found, the plant samples the controller never processed, and the
    spacing of the observer_state rows (:func:`row_spacing`; 1 without them)."""

    k_obs: Optional[np.ndarray]
    k_ctl: Optional[np.ndarray]
    method: str
    unseen: np.ndarray  # sample numbers
    every: int = 1


def controller_rows(session: RecordedSession, h: float, k_disp: Optional[np.ndarray]) -> ControllerRows:
    """Match the controller's messages to plant samples.

    The observer_state t column is the controller's own clock.  This package's controller
    follows the plant's sample index (the displacement's sequence number): a measurement it
    never got is a jump in its t column, which is then exact and used as it is.  A controller
    that counts the measurements it got instead (older recordings) lags when it missed
    measurements (a reader that falls more than the loop topics' history behind loses samples),
    and its t column shows no jump.  How many it missed is the plant's last displacement sequence
    number minus the controller's last observer_state sequence number (each counts one message per
    sample / per processed measurement from 1).  Only for such a clock (measurements missed, no
    jump) are the rows corrected: an observer_state belongs to the last displacement published before it (source time
    stamps), so the lag (stamp-based minus t-based sample number) is a non-decreasing
    step function from 0 to the number missed; its least-squares non-decreasing fit,
    rounded and bounded, is added to the t-based numbers.  (A controller that merely
    fell behind for a while and caught up again missed nothing: its t column is exact.)
    A control belongs to the observer_state with the same publisher sequence number
    (both are published once per processed measurement).

    With ``state_publish_every`` N (observer_state every N-th sample, :func:`row_spacing`), the t
    column is exact as ever; a skipped sample shows as a step of more than N, and only the skipped
    samples on that grid count as unseen.  A control belongs to the sample of the observer_state
    published next after it (the same callback sends the control, then the state), and the controls
    between two such anchors to the samples between them, counted on, where the anchors are as many
    samples apart as controls (no measurement skipped between them); otherwise they stay unknown (-1).
    """
    obs, ctl = session.get("observer_state"), session.get("control")
    disp = session.get("displacement")
    k_obs = None
    every = 1
    method = "t column"
    unseen = np.zeros(0, dtype=np.int64)
    stamps = disp is not None and k_disp is not None and np.any(disp.pub_ns) and np.all(k_disp >= 0)
    if obs is not None:
        k_t = sample_numbers(session.columns("observer_state", "t")[0], h)
        k_obs = k_t
        every = row_spacing(k_t)
        missed = 0
        order = np.argsort(obs.seq, kind="stable")  # the controller's updates in its own order
        follows_plant = every > 1 or bool(np.any((np.diff(obs.seq[order]) == 1) & (np.diff(k_t[order]) > 1)))
        if stamps and not follows_plant and np.any(obs.seq) and np.any(disp.seq):
            # the displacement numbered like the controller's first update is the first it processed
            first_k = int(k_t[np.argmin(obs.seq)]) - int(obs.seq.min()) + 1
            plant_last = int(disp.seq.max()) - int(np.median(disp.seq - k_disp)) - first_k  # samples since
            missed = max(0, plant_last + 1 - int(obs.seq.max()))
        if missed and np.any(obs.pub_ns):
            k_ts = last_published_before(obs.pub_ns, disp.pub_ns, k_disp)
            d = np.where(k_ts >= 0, k_ts - k_t, 0)[order]
            lag_sorted = np.clip(np.rint(nondecreasing_fit(d)), 0, missed).astype(np.int64)
            lag = np.empty_like(lag_sorted)
            lag[order] = lag_sorted
            if np.any(lag != 0):
                k_obs = k_t + lag
                method = (f"t column corrected by the time stamps (the controller missed {missed} "
                          f"measurement(s); its clock lagged the plant's)")
        # samples the controller skipped: between two of its consecutive updates (sequence +1)
        sq, kk = obs.seq[order], k_obs[order]
        step = (np.diff(sq) == 1) & (np.diff(kk) > every)
        if np.any(step):
            unseen = np.concatenate([np.arange(a + every, b, every) for a, b in zip(kk[:-1][step], kk[1:][step])])
    k_ctl = None
    if ctl is not None:
        if every > 1:
            k_ctl = _controls_between_anchors(obs, k_obs, ctl)
        elif obs is not None and np.any(obs.seq) and np.any(ctl.seq):
            by_seq = dict(zip(obs.seq.tolist(), k_obs.tolist()))
            k_ctl = np.array([by_seq.get(q, -1) for q in ctl.seq.tolist()], dtype=np.int64)
            miss = k_ctl < 0
            if np.any(miss):  # observer_state of that step lost by the recorder: the median offset
                off = int(np.median(obs.seq - k_obs))
                k_ctl[miss] = ctl.seq[miss] - off
        elif stamps and np.any(ctl.pub_ns):
            k_ctl = last_published_before(ctl.pub_ns, disp.pub_ns, k_disp)
            method = "time stamps"
    return ControllerRows(k_obs, k_ctl, method, unseen, every)


def _controls_between_anchors(obs: TopicData, k_obs: np.ndarray, ctl: TopicData) -> np.ndarray:
    """Sample numbers of the controls when observer_state comes every N-th sample (see :func:`controller_rows`)."""
    out = np.full(len(ctl), -1, dtype=np.int64)
    if not (np.any(obs.pub_ns) and np.any(ctl.pub_ns) and np.any(ctl.seq)):
        return out
    anchor_seq = last_published_before(obs.pub_ns, ctl.pub_ns, ctl.seq)  # the control sent just before each state
    ok = anchor_seq > 0
    if not np.any(ok):
        return out
    a_seq, first = np.unique(anchor_seq[ok], return_index=True)
    a_k = k_obs[ok][first]
    i = np.clip(np.searchsorted(a_seq, ctl.seq, side="right") - 1, 0, len(a_seq) - 1)  # the anchor at or before
    k = a_k[i] + (ctl.seq - a_seq[i])
    # counted on only where the next anchor agrees (no measurement skipped in between)
    nxt = np.minimum(i + 1, len(a_seq) - 1)
    agrees = (nxt == i) | (a_k[nxt] - a_k[i] == a_seq[nxt] - a_seq[i]) | (ctl.seq == a_seq[i])
    out[agrees] = k[agrees]
    return out
