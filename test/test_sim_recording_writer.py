"""The MCAP format pieces: schemas, type hashes, QoS YAML, the writer, the reader (no ROS nodes).

Files written here are checked by independent readers: ``mcap``'s stream
reader with CRC validation (chunks, data section) plus a summary CRC computed
here, ``mcap``'s seeking reader, and ``rosbags`` (both ``rosbag2.Reader`` and
``highlevel.AnyReader``, which decode with the schema text stored in the file).
"""
from __future__ import annotations

import zlib
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer, Header, MessageIndex, Statistics
from mcap.stream_reader import StreamReader

from gear_sim.recording import schemas, typehash
from gear_sim.recording.interfaces import InterfaceNotFoundError, package_share_directory
from gear_sim.recording.qos import (INFINITE_NS, QosRecord, offer_for_replay, parse_offered_qos,
                                    request_for_offers, to_yaml)
from gear_sim.recording.reader import BagReadError, decode, iter_messages, read_summary
from gear_sim.recording.writer import McapSessionWriter, RecordingError

SEP = "=" * 80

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


def _msg_file(type_name: str) -> str:
    pkg, ns, name = type_name.split("/")
    return (package_share_directory(pkg) / ns / f"{name}.msg").read_text()


# --------------------------------------------------------------------------- schemas
def test_float64multiarray_schema_is_rosbag2_concatenation_of_installed_files():
    s = schemas.build_schema("std_msgs/msg/Float64MultiArray")
    expected = (_msg_file("std_msgs/msg/Float64MultiArray")
                + "\n" + SEP + "\nMSG: std_msgs/MultiArrayLayout\n" + _msg_file("std_msgs/msg/MultiArrayLayout")
                + "\n" + SEP + "\nMSG: std_msgs/MultiArrayDimension\n" + _msg_file("std_msgs/msg/MultiArrayDimension"))
    assert s.encoding == "ros2msg"
    assert s.name == "std_msgs/msg/Float64MultiArray"
    assert s.text == expected


def test_clock_schema_names_dependency_as_written_in_the_file():
    s = schemas.build_schema("rosgraph_msgs/msg/Clock")
    head, dep = s.text.split("\n" + SEP + "\n")
    assert head == _msg_file("rosgraph_msgs/msg/Clock")
    assert dep == "MSG: builtin_interfaces/Time\n" + _msg_file("builtin_interfaces/msg/Time")


def test_float64_schema_has_no_dependency():
    s = schemas.build_schema("std_msgs/msg/Float64")
    assert s.text == _msg_file("std_msgs/msg/Float64")
    assert SEP not in s.text


def test_msg_dependencies_follow_rosbag2_rules():
    text = ("# Header comment with Type words\n"
            "float64 x  # a comment naming OtherType\n"
            "Inner[] list\n"
            "other_pkg/Thing[3] fixed\n"
            "  Inner again\n"
            "string<=5 bounded\n"
            "int32 CONSTANT=3\n")
    deps = schemas.msg_dependencies(text, "my_pkg")
    # bare names get the file's package; each once, sorted (a std::set); primitives,
    # bounded strings and words in comments are not dependencies
    assert deps == ["my_pkg/Inner", "other_pkg/Thing"]


@pytest.fixture
def fake_prefix(tmp_path, monkeypatch):
    """An install prefix with test interface packages, searched first."""
    def add(pkg: str, rel: str, text: str) -> None:
        p = tmp_path / "share" / pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    schemas.build_schema.cache_clear()
    yield add
    schemas.build_schema.cache_clear()


def test_dependency_chain_matches_rosbag2_unit_test(fake_prefix):
    # rosbag2_storage_mcap's test_message_definition_cache 'can_find_msg_deps'
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/ComplexMsg.msg", "rosbag2_storage_mcap_testdata/BasicMsg b\n")
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/BasicMsg.msg", "float32 c\n")
    s = schemas.build_schema("rosbag2_storage_mcap_testdata/ComplexMsg")
    assert s.text == (f"rosbag2_storage_mcap_testdata/BasicMsg b\n\n{SEP}\n"
                      "MSG: rosbag2_storage_mcap_testdata/BasicMsg\nfloat32 c\n")


def test_shared_dependency_written_once_depth_first(fake_prefix):
    fake_prefix("p", "msg/Root.msg", "Zed z\nAlpha a\n")
    fake_prefix("p", "msg/Alpha.msg", "Leaf l\n")
    fake_prefix("p", "msg/Zed.msg", "Leaf l\nint8 k\n")
    fake_prefix("p", "msg/Leaf.msg", "uint8 v\n")
    s = schemas.build_schema("p/msg/Root")
    # sorted deps of Root: p/Alpha, p/Zed; Alpha pulls p/Leaf first; Zed finds Leaf already seen
    assert s.text == (f"Zed z\nAlpha a\n\n{SEP}\nMSG: p/Alpha\nLeaf l\n\n{SEP}\nMSG: p/Leaf\nuint8 v\n"
                      f"\n{SEP}\nMSG: p/Zed\nLeaf l\nint8 k\n")


def test_idl_fallback_matches_rosbag2_unit_test(fake_prefix):
    # rosbag2's 'can_find_idl_deps': no .msg files, only .idl
    complex_idl = ('#include "rosbag2_storage_mcap_testdata/msg/BasicIdl.idl"\n\n'
                   "module rosbag2_storage_mcap_testdata {\n  module msg {\n    struct ComplexIdl {\n"
                   "      rosbag2_storage_mcap_testdata::msg::BasicIdl a;\n    };\n  };\n};\n")
    basic_idl = ("module rosbag2_storage_mcap_testdata {\n  module msg {\n    struct BasicIdl {\n"
                 "        float x;\n    };\n  };\n};\n")
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/ComplexIdl.idl", complex_idl)
    fake_prefix("rosbag2_storage_mcap_testdata", "msg/BasicIdl.idl", basic_idl)
    s = schemas.build_schema("rosbag2_storage_mcap_testdata/msg/ComplexIdl")
    assert s.encoding == "ros2idl"
    assert s.text == (f"{SEP}\nIDL: rosbag2_storage_mcap_testdata/msg/ComplexIdl\n{complex_idl}"
                      f"\n{SEP}\nIDL: rosbag2_storage_mcap_testdata/msg/BasicIdl\n{basic_idl}")


def test_missing_type_is_a_clear_error(fake_prefix):
    with pytest.raises(InterfaceNotFoundError, match="not_a_pkg"):
        schemas.build_schema("not_a_pkg/msg/Nothing")
    with pytest.raises(InterfaceNotFoundError, match="form"):
        schemas.build_schema("no slashes")


# --------------------------------------------------------------------------- type hashes
def test_type_hashes_are_rihs01_and_distinct():
    names = ["std_msgs/msg/Float64", "std_msgs/msg/Float64MultiArray", "rosgraph_msgs/msg/Clock"]
    hashes = [typehash.type_hash(n) for n in names]
    assert all(typehash.RIHS01_PATTERN.match(h) for h in hashes)
    assert len(set(hashes)) == 3
    assert typehash.type_hash("std_msgs/Float64") == hashes[0]
    assert typehash.type_hash_or_empty("not_a_pkg/msg/X") == ""


# --------------------------------------------------------------------------- QoS
def test_qos_yaml_is_rosbag2_text():
    assert to_yaml([GRAPH_QOS]) == ROSBAG2_QOS_TEXT
    assert to_yaml([]) == "[]"
    two = to_yaml([GRAPH_QOS, GRAPH_QOS])
    assert two == ROSBAG2_QOS_TEXT + "\n" + ROSBAG2_QOS_TEXT


def test_qos_parse_round_trip_and_version8_integers():
    assert parse_offered_qos(ROSBAG2_QOS_TEXT) == [GRAPH_QOS]
    v8 = ROSBAG2_QOS_TEXT.replace("history: unknown", "history: 3").replace("reliability: reliable", "reliability: 1") \
        .replace("durability: volatile", "durability: 2").replace("liveliness: automatic", "liveliness: 1")
    assert parse_offered_qos(v8) == [GRAPH_QOS]
    assert parse_offered_qos("[]") == []
    with pytest.raises(ValueError, match="lacks"):
        parse_offered_qos("- history: unknown\n  depth: 0")


def test_qos_adaptation_as_rosbag2():
    best = QosRecord(reliability="best_effort")
    assert request_for_offers([GRAPH_QOS], 500).reliability == "reliable"
    assert request_for_offers([GRAPH_QOS], 500).depth == 500
    assert request_for_offers([GRAPH_QOS, best], 10).reliability == "best_effort"
    tl = QosRecord(durability="transient_local")
    assert request_for_offers([tl, tl], 10).durability == "transient_local"
    assert request_for_offers([tl, GRAPH_QOS], 10).durability == "volatile"
    replay = offer_for_replay([GRAPH_QOS, GRAPH_QOS])
    assert (replay.history, replay.depth, replay.reliability) == ("keep_last", 10, "reliable")
    assert offer_for_replay([GRAPH_QOS, best]) == QosRecord()


def test_rosbags_reads_our_qos_text():
    from rosbags.rosbag2.metadata import parse_qos

    (q,) = parse_qos(ROSBAG2_QOS_TEXT)
    assert q.reliability.name == "RELIABLE" and q.durability.name == "VOLATILE"
    assert q.deadline.sec == 9223372036 and q.deadline.nsec == 854775807


# --------------------------------------------------------------------------- writer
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


def test_written_file_is_valid_rosbag2_mcap(tmp_path):
    out = tmp_path / "s.mcap"
    w = write_session(out, n=500)
    assert w.part_path.exists() and not out.exists()
    assert w.close() == out
    assert out.exists() and not w.part_path.exists()

    info = check_file_crcs(out)
    assert info["header"].profile == "ros2"
    assert info["compression"] == {"zstd"}
    assert info["chunks"] >= 1 and info["message_indexes"] >= 3 * info["chunks"]
    assert info["statistics"].message_count == 1500

    with open(out, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary.statistics.message_count == 1500
    assert {summary.schemas[c.schema_id].encoding for c in summary.channels.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    for c in summary.channels.values():
        assert c.metadata["offered_qos_profiles"] == ROSBAG2_QOS_TEXT
        assert c.metadata["topic_type_hash"] == typehash.type_hash(summary.schemas[c.schema_id].name)
    assert all(ci.message_index_length > 0 for ci in summary.chunk_indexes)

    # our reader: counts, times, decoded values
    s = read_summary(out)
    assert s.message_count == 1500 and {t.message_count for t in s.topics.values()} == {500}
    samples = _samples(500)
    got = {"/gear/displacement": [], "/gear/plant_state": [], "/clock": []}
    for m in iter_messages(out):
        got[m.topic].append((m, decode(m)))
    for k, ((m0, d0), (m1, d1), (m2, d2)) in enumerate(zip(*got.values())):
        assert d0.data == samples[k][0].data
        assert list(d1.data) == list(samples[k][1].data) and d1.layout.dim[0].label == "t,x1,x2,x3,v"
        assert (d2.clock.sec, d2.clock.nanosec) == (samples[k][2].clock.sec, samples[k][2].clock.nanosec)
        assert m0.sequence == k + 1 and m0.publish_time_ns == m0.log_time_ns - 500


def test_rosbags_reads_the_file_with_our_schemas(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    out = tmp_path / "s.mcap"
    write_session(out, n=200).close()
    samples = _samples(200)
    with Reader(out) as r:
        conns = {c.topic: c for c in r.connections}
        assert {t: c.msgcount for t, c in conns.items()} == {"/gear/displacement": 200, "/gear/plant_state": 200, "/clock": 200}
        qos = conns["/gear/plant_state"].ext.offered_qos_profiles
        assert qos[0].reliability.name == "RELIABLE" and qos[0].history.name == "UNKNOWN"
        assert conns["/clock"].msgtype == "rosgraph_msgs/msg/Clock"
    with AnyReader([out]) as r:
        values = {"/gear/displacement": [], "/gear/plant_state": [], "/clock": []}
        for conn, ts, raw in r.messages():
            values[conn.topic].append(r.deserialize(raw, conn.msgtype))
    assert [m.data for m in values["/gear/displacement"]] == [s[0].data for s in samples]
    assert [list(m.data) for m in values["/gear/plant_state"]] == [list(s[1].data) for s in samples]
    assert [m.layout.dim[0].label for m in values["/gear/plant_state"]] == ["t,x1,x2,x3,v"] * 200
    assert [(m.clock.sec, m.clock.nanosec) for m in values["/clock"]] == \
        [(s[2].clock.sec, s[2].clock.nanosec) for s in samples]


def test_flush_puts_finished_chunks_on_disk(tmp_path):
    out = tmp_path / "f.mcap"
    w = write_session(out, n=50, flush_interval_s=0.05)
    size_before = w.part_path.stat().st_size
    w.flush()
    size_after = w.part_path.stat().st_size
    assert size_after > size_before + 50 * 20  # the open chunk went to the file
    w.flush_if_due()
    assert not w.flush_if_due()  # nothing due right after a flush
    w.close()


def test_existing_files_and_bad_folders_are_refused(tmp_path):
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep me")
    with pytest.raises(RecordingError, match="already exists"):
        McapSessionWriter(out)
    assert out.read_bytes() == b"keep me"
    (tmp_path / "y.mcap.part").write_bytes(b"")
    with pytest.raises(RecordingError, match="recover"):
        McapSessionWriter(tmp_path / "y.mcap")
    with pytest.raises(RecordingError, match="does not exist"):
        McapSessionWriter(tmp_path / "no" / "such" / "dir.mcap")
    afile = tmp_path / "plain"
    afile.write_text("")
    with pytest.raises(RecordingError, match="does not exist|Not a directory"):
        McapSessionWriter(afile / "z.mcap")
    with pytest.raises(ValueError, match="flush_interval_s"):
        McapSessionWriter(tmp_path / "ok.mcap", flush_interval_s=0)
    with pytest.raises(ValueError, match="compression"):
        McapSessionWriter(tmp_path / "ok.mcap", compression="lzma")


def test_write_failure_raises_and_never_renames(tmp_path, monkeypatch):
    """A stream that fails like a full disk (ENOSPC) on the first flush after the header."""
    import errno
    import io

    out = tmp_path / "full.mcap"
    w = write_session(out, n=20)
    real = w._stream

    class FullDisk(io.RawIOBase):
        def write(self, b):
            raise OSError(errno.ENOSPC, "No space left on device")

    w._stream = w._writer._Writer__stream = FullDisk()
    with pytest.raises(RecordingError, match=r"No space left on device \(ENOSPC\)"):
        w.flush()
    assert w.failed is not None
    with pytest.raises(RecordingError, match="No space left"):
        w.write(1, b"\x00\x01\x00\x00", 1, 1)
    with pytest.raises(RecordingError):
        w.close()
    real.close()
    assert not out.exists() and w.part_path.exists()


def test_reader_refuses_a_part_file_with_a_hint(tmp_path):
    out = tmp_path / "cut.mcap"
    w = write_session(out, n=100)
    w.flush()
    with pytest.raises(BagReadError, match="recover"):
        read_summary(w.part_path)
    w.close()


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_flipped_bit_in_the_statistics_record_is_refused_naming_the_summary(tmp_path):
    out = tmp_path / "s.mcap"
    write_session(out, n=300).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    data = out.read_bytes()
    footer_at = len(data) - 8 - (1 + 8 + 8 + 8 + 4)
    at = int.from_bytes(data[footer_at + 9:footer_at + 17], "little")  # summary_start
    while data[at] != 0x0B:  # walk the summary's records (opcode, uint64 length, body) to Statistics
        at += 9 + int.from_bytes(data[at + 1:at + 9], "little")
    _flip(out, at + 9)  # the lowest byte of its message_count
    with pytest.raises(BagReadError, match=r"summary section \(bytes \d+-\d+\) fails its CRC check.*gear-sim recover"):
        read_summary(out)
    with pytest.raises(BagReadError, match="fails its CRC check"):
        list(iter_messages(out))
    assert summary.statistics.message_count == 900


def test_a_flipped_byte_in_a_chunk_is_refused_naming_the_chunk(tmp_path):
    out = tmp_path / "s.mcap"
    write_session(out, n=3000).close()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    ci = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[0]
    _flip(out, ci.chunk_start_offset + ci.chunk_length - 10)  # inside the compressed records
    assert read_summary(out).message_count == 9000  # the summary itself is intact
    with pytest.raises(BagReadError, match=rf"damaged: the chunk at bytes {ci.chunk_start_offset}-"
                                           rf"{ci.chunk_start_offset + ci.chunk_length}.*gear-sim recover"):
        list(iter_messages(out))


def test_an_empty_file_says_so(tmp_path):
    out = tmp_path / "empty.mcap"
    out.write_bytes(b"")
    with pytest.raises(BagReadError, match=r"empty file \(0 bytes\)"):
        read_summary(out)
