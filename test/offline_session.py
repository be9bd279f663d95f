"""Test helper: an offline closed-loop run written as a recorded ROS session (MCAP, real CDR messages).

Not production code: the report, evaluate and session tests use it to get a
recording whose every number is known (it comes from
:func:`gear_adrc.closed_loop.simulate`).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Iterable

from gear_adrc.closed_loop import ClosedLoopResult
from gear_sim import contract as C

#: the topics written, in the order of their channels (and of the messages of one sample)
ROLES = ("clock", "displacement", "plant_state", "control", "observer_state", "plant_diagnostics")
#: the labels of the plant's diagnostics rows written every ``diagnostics_every`` samples
DIAGNOSTICS_LABEL = "samples,rate_hz,late_samples"


def write_offline_session(result: ClosedLoopResult, path: str | os.PathLike, *, rate_hz: float = 100.0,
                          latency_s: float = 2e-4, start_ns: int = 1_700_000_000_000_000_000,
                          diagnostics_every: int = 100, drop: dict[str, set[int]] | None = None,
                          state_every: int = 1) -> Path:
    """Write an offline closed-loop run as the ROS loop's topics into an MCAP file (real CDR messages).

    Per sample k, in this order, with source times ``start + k/rate_hz``
    (control: ``+ latency_s``) and receive times 50 µs later: ``/clock``
    (t_k), ``/gear/displacement`` (y_k), ``/gear/plant_state`` (t_k, x1, x2, x3
    and the v applied over [t_k, t_k + h)), ``/gear/control`` (v_k),
    ``/gear/observer_state`` (t_k and the estimates after the update with
    y_k, v_k); every ``diagnostics_every`` samples a ``/gear/plant/diagnostics``
    row.  Sequence numbers count from 1 per topic.  Useful to compare an
    offline run with a ROS session through the same report.  ``drop``: role -> the samples k
    whose message of that role is left out (its sequence number is used all the same, as for
    a message the recorder missed).  ``state_every`` N > 1: as the nodes with ``state_publish_every`` N,
    plant_state only for the samples k % N == 0, written after y_{k+1}, and observer_state only where
    (k + 1) % N == 0.
    """
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    from gear_sim.storage.writer import McapSessionWriter
    from gear_sim.ros.messages import labelled_array

    def arr(label: str, values: Iterable[float]) -> bytes:
        vals = [float(x) for x in values]
        m = labelled_array(label, len(vals))
        m.data = vals
        return serialize_message(m)

    w = McapSessionWriter(path)
    ids = {role: w.add_channel(C.BY_ROLE[role].resolve(), C.BY_ROLE[role].type) for role in ROLES}
    seq = {name: 0 for name in ids}
    dt_ns = int(round(1e9 / rate_hz))
    lat_ns = int(round(latency_s * 1e9))

    drop = drop or {}
    sample = [0]

    def put(name: str, data: bytes, pub: int) -> None:
        seq[name] += 1
        if sample[0] not in drop.get(name, ()):
            w.write(ids[name], data, pub + 50_000, pub, seq[name])

    def state(k: int, pub: int) -> None:
        sample[0] = k
        put("plant_state", arr(C.PLANT_STATE.label, (float(result.t[k]), result.x1[k], result.x2[k], result.x3[k],
                                                     result.v[k])), pub)

    try:
        for k in range(len(result.t)):
            sample[0] = k
            base = start_ns + k * dt_ns
            tk = float(result.t[k])
            c = Clock()
            sec = int(math.floor(tk))
            c.clock.sec, c.clock.nanosec = sec, int(round((tk - sec) * 1e9))
            put("clock", serialize_message(c), base)
            put("displacement", serialize_message(Float64(data=float(result.y[k]))), base + 1000)
            if state_every == 1:
                state(k, base + 2000)
            elif k >= 1 and (k - 1) % state_every == 0:  # the row of sample k - 1 goes out after y_k
                state(k - 1, base + 2000)
                sample[0] = k
            put("control", serialize_message(Float64(data=float(result.v_cmd[k]))), base + 1000 + lat_ns)
            if state_every == 1 or (k + 1) % state_every == 0:
                put("observer_state", arr(C.OBSERVER_STATE.label, (tk, result.z1[k], result.z2[k], result.z3[k],
                                                                   result.v_cmd[k])), base + 2000 + lat_ns)
            if diagnostics_every and k % diagnostics_every == diagnostics_every - 1:
                put("plant_diagnostics", arr(DIAGNOSTICS_LABEL, (k + 1, rate_hz, 0.0)), base + 3000)
        last = len(result.t) - 1
        if state_every > 1 and last % state_every == 0:  # the last sample's row, after its y (no y_{k+1})
            state(last, start_ns + last * dt_ns + 4000)
    except BaseException:
        w.abort()
        raise
    return w.close()
