"""Recording files for the recording tests: a session of known messages written with the writer,
and an independent structure check of a written file (not a test module).

``write_session`` writes three topics with known values (``_samples``) and the QoS a
Jazzy rosbag2 writes for a publisher seen through the graph (``GRAPH_QOS``, whose YAML
is ``ROSBAG2_QOS_TEXT``, the example in ``gear_sim.qos``'s docstring). ``check_file_crcs``
reads a file back with ``mcap``'s stream reader with CRC validation (chunks, data section)
plus a summary CRC computed here.
``check_bag_folder`` opens a recording's folder as a rosbag2 bag with rosbags and checks
its ``metadata.yaml`` against the file.
"""
from __future__ import annotations

import zlib
from pathlib import Path

from mcap.records import Chunk, DataEnd, Footer, Header, MessageIndex, Statistics
from mcap.stream_reader import StreamReader

from gear_sim import qos
from gear_sim.qos import INFINITE_NS, QosRecord, to_yaml
from gear_sim.storage.writer import McapSessionWriter


def _documented_qos_text() -> str:
    """The example block of ``gear_sim.qos``'s docstring: what a Jazzy rosbag2 writes for a publisher
    seen through the graph (metadata version 9), so the test holds the documented text to the writer."""
    doc = qos.__doc__.split("::\n\n", 1)[1]
    block = []
    for line in doc.splitlines():
        if not line.startswith("    "):
            break
        block.append(line[4:])
    return "\n".join(block)


#: what a Jazzy rosbag2 writes for a publisher seen through the graph (metadata version 9)
ROSBAG2_QOS_TEXT = _documented_qos_text()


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


#: rosbag2's key order (rosbag2_storage/yaml.hpp, convert<BagMetadata>::encode)
ROSBAG2_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                "topics_with_message_count", "compression_format", "compression_mode",
                "relative_file_paths", "files", "custom_data", "ros_distro"]


def check_bag_folder(folder, mcap_name: str, per_topic: dict[str, int], types: dict[str, str],
                      first_ns: int, last_ns: int, ros_distro: str | None = None) -> dict:
    """rosbags opens the folder (not the file) and reads every message; metadata.yaml says
    what the recording holds, in rosbag2's version 9 layout. Returns the parsed metadata."""
    import os

    import yaml
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    from gear_sim.storage import typehash
    from rosbags.rosbag2.metadata import parse_qos

    doc = yaml.safe_load((folder / "metadata.yaml").read_text())
    info = doc["rosbag2_bagfile_information"]
    assert list(doc) == ["rosbag2_bagfile_information"] and list(info) == ROSBAG2_KEYS
    n = sum(per_topic.values())
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == n
    assert info["starting_time"] == {"nanoseconds_since_epoch": first_ns}
    assert info["duration"] == {"nanoseconds": last_ns - first_ns}
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == [mcap_name]
    assert info["files"] == [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": first_ns},
                              "duration": {"nanoseconds": last_ns - first_ns}, "message_count": n}]
    distro = os.environ.get("ROS_DISTRO", "") if ros_distro is None else ros_distro
    assert info["custom_data"] is None and info["ros_distro"] == distro
    with open(folder / mcap_name, "rb") as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {k: t["message_count"] for k, t in topics.items()} == per_topic
    for name, t in topics.items():
        md = t["topic_metadata"]
        assert list(md) == ["name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"]
        assert md["type"] == types[name] and md["serialization_format"] == "cdr"
        # version 9: a YAML sequence holding the same profiles as the channel's metadata string
        assert isinstance(md["offered_qos_profiles"], list)
        assert md["offered_qos_profiles"] == yaml.safe_load(channels[name].metadata["offered_qos_profiles"])
        assert md["type_description_hash"] == channels[name].metadata["topic_type_hash"]
        assert md["type_description_hash"] == typehash.type_hash(types[name])

    with Reader(folder) as r:
        assert r.message_count == n and r.start_time == first_ns and r.end_time == last_ns + 1
        conns = {c.topic: c for c in r.connections}
        assert {k: c.msgcount for k, c in conns.items()} == per_topic
        assert {k: c.msgtype for k, c in conns.items()} == types
        for name, c in conns.items():
            assert c.ext.offered_qos_profiles == parse_qos(channels[name].metadata["offered_qos_profiles"])
        got: dict[str, int] = {}
        for conn, _, _ in r.messages():
            got[conn.topic] = got.get(conn.topic, 0) + 1
    assert got == {k: v for k, v in per_topic.items() if v}
    return info


SESSION_TYPES = {"/gear/displacement": "std_msgs/msg/Float64", "/gear/plant_state": "std_msgs/msg/Float64MultiArray",
                 "/clock": "rosgraph_msgs/msg/Clock"}
