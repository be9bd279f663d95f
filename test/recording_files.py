"""Recording files for the recording tests: a session of known messages written with the writer,
and an independent structure check of a written file (not a test module).

``write_session`` writes three topics with known values (``_samples``) and the QoS a
Jazzy rosbag2 writes for a publisher seen through the graph (``GRAPH_QOS``, whose YAML
is ``ROSBAG2_QOS_TEXT``). ``check_file_crcs`` reads a file back with ``mcap``'s stream
reader with CRC validation (chunks, data section) plus a summary CRC computed here.
"""
from __future__ import annotations

import zlib
from pathlib import Path

from mcap.records import Chunk, DataEnd, Footer, Header, MessageIndex, Statistics
from mcap.stream_reader import StreamReader

from gear_sim.recording.qos import INFINITE_NS, QosRecord, to_yaml
from gear_sim.recording.writer import McapSessionWriter


#: what a Jazzy rosbag2 writes for a publisher seen through the graph (metadata version 9)
ROSBAG2_QOS_TEXT = """- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


GRAPH_QOS = QosRecord(history="unknown", depth=0, reliability="reliable", durability="volatile",
                      deadline_ns=INFINITE_NS, lifespan_ns=INFINITE_NS, liveliness="automatic",
                      liveliness_lease_duration_ns=INFINITE_NS)


def _serialize(value):
    from rclpy.serialization import serialize_message
    return serialize_message(value)


def _samples(n: int):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

    out = []
    for k in range(n):
        arr = Float64MultiArray(data=[k * 0.01, k * 1.5, -k * 0.25, 1.0 / (k + 1), 0.5])
        arr.layout.dim = [MultiArrayDimension(label="t,x1,x2,x3,v", size=5, stride=5)]
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(k * 10_000_000, 1_000_000_000)
        out.append((Float64(data=k * 0.125 - 3.0), arr, c))
    return out


def write_session(path: Path, n: int = 500, t0: int = 1_700_000_000_000_000_000, **kw) -> McapSessionWriter:
    w = McapSessionWriter(path, **kw)
    ids = [w.add_channel("/gear/displacement", "std_msgs/msg/Float64", offered_qos_profiles=to_yaml([GRAPH_QOS])),
           w.add_channel("/gear/plant_state", "std_msgs/msg/Float64MultiArray", offered_qos_profiles=to_yaml([GRAPH_QOS])),
           w.add_channel("/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=to_yaml([GRAPH_QOS]))]
    for k, msgs in enumerate(_samples(n)):
        for j, (cid, m) in enumerate(zip(ids, msgs)):
            w.write(cid, _serialize(m), t0 + k * 1_000_000 + j, t0 + k * 1_000_000 - 500 + j, k + 1)
    return w


def check_file_crcs(path: Path) -> dict:
    """Independent structure check: every record, chunk CRCs, data-section CRC, summary CRC."""
    data = path.read_bytes()
    counts = {"chunks": 0, "message_indexes": 0, "compression": set(), "header": None, "statistics": None}
    for rec in StreamReader(str(path), emit_chunks=True, validate_crcs=True).records:
        if isinstance(rec, Chunk):
            counts["chunks"] += 1
            counts["compression"].add(rec.compression)
            from mcap.stream_reader import breakup_chunk
            breakup_chunk(rec, validate_crc=True)  # raises on a CRC mismatch
            assert rec.uncompressed_crc != 0
        elif isinstance(rec, MessageIndex):
            counts["message_indexes"] += 1
        elif isinstance(rec, Header):
            counts["header"] = rec
        elif isinstance(rec, Statistics):
            counts["statistics"] = rec
        elif isinstance(rec, DataEnd):
            assert rec.data_section_crc != 0
        elif isinstance(rec, Footer):
            footer = rec
    # summary CRC: crc32 over the summary section and the footer's fields before the CRC
    assert footer.summary_start > 0 and footer.summary_crc != 0
    footer_at = len(data) - 8 - (1 + 8 + 8 + 8 + 4)
    crc = zlib.crc32(data[footer.summary_start:footer_at + 1 + 8 + 8 + 8])
    assert crc == footer.summary_crc
    return counts
